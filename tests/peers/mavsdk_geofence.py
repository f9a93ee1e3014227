#!/usr/bin/env python3
"""MAVSDK 4.1 (the C++ core, through its ctypes binding) setting up and flying a geofence and a
rally point as a ground station does.

1. The Geofence plugin uploads an inclusion square of +-50 m about home and an exclusion
   circle; its download must return them.
2. MissionRaw uploads a rally point 18 m north, 4 m east of home; its download must return it.
3. The Mission plugin uploads a mission with a waypoint 80 m north: outside the fence, the
   upload must fail, and the vehicle must say which item.
4. A mission inside the fence (10 m up, then 45 m north) is uploaded, the vehicle armed and the
   mission started. On the way north the Geofence plugin uploads a smaller square (+-25 m):
   the mission now leaves it. GF_ACTION's default (hold) must stop the vehicle inside it:
   HOLD, with a "Geofence breach" STATUSTEXT, never past 25 m north.
5. `goto_location` 60 m north, outside the fence, must be refused.
6. `return_to_launch`: the rally point is nearer than home (RTL_TYPE closest), so the vehicle
   must land there and disarm.

usage: mavsdk_geofence.py PORT -- PORT is MAVSDK's udpin port (the vehicle's `[gcs] link_0`).
One JSON line on stdout; exit 0 only if every check passed ("errors" names each failure).
"""
import json
import sys
import threading
import time

from mavsdk import log_subscribe
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.geofence import (Circle, FenceType, Geofence, GeofenceData, GeofenceError,
                                     Point, Polygon)
from mavsdk.plugins.mission import Mission, MissionError, MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.telemetry import Telemetry

from mavsdk_mission import (State, arm_retrying, clean, connect_autopilot, horizontal_m,
                            offset_to_latlon)

POSITION_TIMEOUT = 40.0
ALT_M = 10.0
RALLY = (18.0, 4.0)
BIG, SMALL = 50.0, 25.0
# How far past the small fence's edge a stop may overshoot [m] (the hold point is inside it).
OVERSHOOT_M = 0.5


def square(half):
    pts = [offset_to_latlon(n, e) for n, e in
           ((half, -half), (half, half), (-half, half), (-half, -half))]
    return Polygon([Point(lat, lon) for lat, lon in pts], FenceType.INCLUSION)


def waypoint(north, east):
    lat, lon = offset_to_latlon(north, east)
    return MissionItem(
        latitude_deg=lat, longitude_deg=lon, relative_altitude_m=ALT_M, speed_m_s=float("nan"),
        is_fly_through=False, gimbal_pitch_deg=float("nan"), gimbal_yaw_deg=float("nan"),
        camera_action=MissionItem.CameraAction.NONE, loiter_time_s=0.0,
        camera_photo_interval_s=1.0, acceptance_radius_m=1.0, yaw_deg=float("nan"),
        camera_photo_distance_m=float("nan"), vehicle_action=MissionItem.VehicleAction.NONE)


def north_east(p):
    """(north, east) of home [m] of a MAVSDK position."""
    lat0, lon0 = offset_to_latlon(0.0, 0.0)
    n = horizontal_m(lat0, lon0, p.latitude_deg, lon0) * (1 if p.latitude_deg >= lat0 else -1)
    e = horizontal_m(lat0, lon0, lat0, p.longitude_deg) * (1 if p.longitude_deg >= lon0 else -1)
    return n, e


def run(port):
    r = {"errors": []}
    err = r["errors"]
    drone, system = connect_autopilot(port)
    if system is None:
        err.append("no autopilot")
        return r
    telemetry, action = Telemetry(system), Action(system)
    mission, raw, geofence = Mission(system), MissionRaw(system), Geofence(system)
    st = State([])
    telemetry.subscribe_position(st.on_position)
    telemetry.subscribe_armed(st.on_armed)
    telemetry.subscribe_status_text(st.on_status_text)
    modes = []
    lock = threading.Lock()

    def on_mode(m, _):
        with lock:
            name = getattr(m, "name", str(m))
            if not modes or modes[-1] != name:
                modes.append(name)

    telemetry.subscribe_flight_mode(on_mode)

    def mode():
        with lock:
            return modes[-1] if modes else None

    def position():
        with st.lock:
            return st.position

    def texts():
        with st.lock:
            return list(st.status_texts)

    # 1. The fence, up and back.
    circle = Circle(Point(*offset_to_latlon(-30.0, -30.0)), 5.0, FenceType.EXCLUSION)
    try:
        geofence.upload_geofence(GeofenceData([square(BIG)], [circle]))
        r["fence_upload"] = "SUCCESS"
    except GeofenceError as e:
        err.append(f"upload_geofence: {e.result.name}")
        return r
    back = geofence.download_geofence()
    sent = [(p.latitude_deg, p.longitude_deg) for p in square(BIG).points]
    got = [(p.latitude_deg, p.longitude_deg) for poly in back.polygons for p in poly.points]
    r["fence_download"] = {"polygons": len(back.polygons), "circles": len(back.circles)}
    if len(got) != 4 or any(abs(a - b) > 2e-7 for s, g in zip(sent, got) for a, b in zip(s, g)):
        err.append(f"fence download {got} is not {sent}")
    if len(back.circles) != 1 or abs(back.circles[0].radius - 5.0) > 1e-3 \
            or back.circles[0].fence_type != FenceType.EXCLUSION:
        err.append(f"circle download {back.circles}")

    # 2. The rally point, up and back.
    lat, lon = offset_to_latlon(*RALLY)
    rally = RawItem(0, 6, 5100, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                    0.0, 2)
    try:
        raw.upload_rally_points([rally])
        r["rally_upload"] = "SUCCESS"
        points = raw.download_rallypoints()
        r["rally_download"] = len(points)
        if len(points) != 1 or (points[0].x, points[0].y) != (rally.x, rally.y):
            err.append("rally download differs")
    except MissionRawError as e:
        err.append(f"rally points: {e.result.name}")

    deadline = time.monotonic() + POSITION_TIMEOUT
    while position() is None and time.monotonic() < deadline:
        time.sleep(0.2)

    # 3. A mission leaving the fence is refused, the item named.
    try:
        mission.upload_mission(MissionPlan([waypoint(0.0, 0.0), waypoint(80.0, 0.0)]))
        err.append("a mission leaving the fence was accepted")
    except MissionError as e:
        r["outside_mission_upload"] = e.result.name
    time.sleep(0.5)
    r["outside_mission_text"] = [t for t in texts() if "Mission refused" in t]
    if not any("item 2 is outside the fence" in t for t in r["outside_mission_text"]):
        err.append(f"no STATUSTEXT names the item: {texts()}")

    # 4. A mission inside it, flown into a smaller fence.
    try:
        mission.upload_mission(MissionPlan([waypoint(0.0, 0.0), waypoint(45.0, 0.0)]))
    except MissionError as e:
        err.append(f"upload_mission: {e.result.name}")
        return r
    refused = arm_retrying(action)
    if refused is not None:
        err.append(f"arm: {refused}")
        return r
    try:
        mission.start_mission()
    except MissionError as e:
        err.append(f"start_mission: {e.result.name}")
        return r
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        p = position()
        if p is not None and north_east(p)[0] > 5.0:
            break
        time.sleep(0.1)
    else:
        err.append("never flew north")
        return r
    try:
        geofence.upload_geofence(GeofenceData([square(SMALL)], []))
        r["small_fence_upload"] = "SUCCESS"
    except GeofenceError as e:
        err.append(f"upload small fence: {e.result.name}")
        return r
    max_north = 0.0
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and mode() != "HOLD":
        p = position()
        if p is not None:
            max_north = max(max_north, north_east(p)[0])
        time.sleep(0.05)
    r["mode_after_breach"] = mode()
    if mode() != "HOLD":
        err.append(f"the breach did not hold: {modes}")
        return r
    # Settle in the hold, still watching how far north it went.
    end = time.monotonic() + 6.0
    while time.monotonic() < end:
        p = position()
        max_north = max(max_north, north_east(p)[0])
        time.sleep(0.05)
    r["max_north_m"] = round(max_north, 2)
    if max_north > SMALL + OVERSHOOT_M:
        err.append(f"flew {max_north:.1f} m north, past the fence at {SMALL} m")
    r["breach_text"] = [t for t in texts() if "Geofence" in t]
    if not any("Geofence breach: outside the fence" in t for t in r["breach_text"]):
        err.append(f"no breach STATUSTEXT: {texts()}")

    # 5. goto_location outside the fence is refused.
    p = position()
    home_amsl = p.absolute_altitude_m - p.relative_altitude_m
    far = offset_to_latlon(60.0, 0.0)
    try:
        action.goto_location(far[0], far[1], home_amsl + ALT_M, 0.0)
        err.append("goto_location outside the fence was accepted")
    except ActionError as e:
        r["goto_outside"] = e.result.name

    # 6. Return goes to the rally point and lands there.
    try:
        action.return_to_launch()
    except ActionError as e:
        err.append(f"return_to_launch: {e.result.name}")
        return r
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        with st.lock:
            if st.disarmed_after_arm:
                break
        time.sleep(0.2)
    with st.lock:
        r["disarmed"] = st.disarmed_after_arm
    n, e = north_east(position())
    r["landed_at_m"] = [round(n, 2), round(e, 2)]
    r["from_rally_m"] = round(((n - RALLY[0]) ** 2 + (e - RALLY[1]) ** 2) ** 0.5, 2)
    if not r["disarmed"]:
        err.append("did not land and disarm")
    if r["from_rally_m"] > 2.5:
        err.append(f"landed {r['from_rally_m']} m from the rally point")
    r["modes"] = modes
    return r


def main():
    log_subscribe(lambda *a: True)  # MAVSDK's log stays off stdout
    r = run(int(sys.argv[1]))
    print(json.dumps(clean(r)), flush=True)
    sys.exit(0 if not r["errors"] else 1)


if __name__ == "__main__":
    main()
