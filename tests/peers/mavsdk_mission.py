#!/usr/bin/env python3
"""MAVSDK 4.1 (the C++ core, through its ctypes binding) as a strict ground station for a mission.

It connects as a ground station, uploads a four-waypoint mission with the Mission plugin built
as MAVSDK's own examples build one: `speed_m_s` on every item (MAVSDK adds a DO_CHANGE_SPEED
after each waypoint), a two-second `loiter_time_s` on the second (NAV_DELAY), a photo on the
third (IMAGE_START_CAPTURE), and the last waypoint landing (vehicle action LAND, sent as
NAV_WAYPOINT + NAV_LAND). It reads
it back at once (MissionRaw and Mission downloads, compared item by item with what was
uploaded), arms (retrying while the vehicle refuses because it has not settled), starts the
mission, and follows the telemetry to the landing: maximum relative altitude, closest approach
to each waypoint, mission progress, `is_mission_finished()` and the disarm. After the landing it
tries the download once more (the stack under `rtflight fly --operator gcs` may already have
ended by then: that is reported, not failed). It prints one JSON line and exits 0 only if every
check passed (1 otherwise; every failure is named in "errors").

With `--plan FILE` it flies nothing: it imports FILE with MAVSDK's
`MissionRaw.import_qgroundcontrol_mission` and prints the items as JSON (command, frame,
param1-4, x, y, z, autocontinue) -- the oracle for rtflight's own .plan importer. The importer
needs a System, so unless a vehicle is heard on PORT within --plan-wait seconds, the script
makes one from a single synthetic HEARTBEAT fed through a `raw://` connection (system 1,
component 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC: what rtflight-gcs announces; only an
ArduPilot autopilot type would change MAVSDK's import). If a vehicle is heard, its mission is
downloaded too and compared item by item with MAVSDK's import ("equal_to_vehicle"; a difference
is an error): start the stack with `--mission FILE` to compare rtflight's importer with MAVSDK's.

With `--actions` it flies no mission but MAVSDK's Action plugin as a companion program
drives it: arm, `takeoff`, `goto_location` (DO_REPOSITION) to a point 20 m away,
`set_current_speed` (DO_CHANGE_SPEED) and a second `goto_location` flown at that speed,
`hold`, and `land` to the disarm; each call must succeed and each move be flown.

usage: mavsdk_mission.py PORT [--upload mission|raw] [--actions] [--verbose]
       mavsdk_mission.py [PORT] --plan FILE [--plan-wait S]

PORT is the UDP port MAVSDK listens on (udpin://127.0.0.1:PORT): the vehicle's `[gcs] link_N =
"udpout:127.0.0.1:PORT"`. NaN in the output JSON is written as null.
"""
import argparse
import json
import math
import os
import struct
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe, LogLevel
from mavsdk.plugins.action import Action, ActionError
from mavsdk.plugins.mission import Mission, MissionError, MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError
from mavsdk.plugins.param import Param, ParamError
from mavsdk.plugins.mission_raw import mission_raw as mission_raw_mod
from mavsdk.plugins.telemetry import Telemetry

HOME = (47.397742, 8.545594, 488.0)
ALT_REL = 10.0
ACCEPT_M = 1.0
# (north, east) offsets from home [m]; all within 40 m of home.
OFFSETS = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (6.0, 6.0)]
# The speed every item asks for [m/s] (MAVSDK's examples: 2-10 m/s); the default cruise
# speed (MPC_XY_CRUISE) is 5.
SPEED_M_S = 4.0
# Which item waits, and which takes a photo (0-based).
DELAY_ITEM, DELAY_S = 1, 2.0
PHOTO_ITEM = 2

CONNECT_TIMEOUT = 30.0
POSITION_TIMEOUT = 40.0
ARM_TIMEOUT = 30.0
FLIGHT_TIMEOUT = 180.0
# Closest approach that counts as "the waypoint was flown" [m, 3-D]: acceptance + margin.
REACH_TOL_M = ACCEPT_M + 1.5
# Where it lands vs. the last waypoint [m, horizontal].
LAND_TOL_M = 2.0
# No telemetry for this long during the flight: the vehicle is gone [s].
SILENCE_S = 3.0

EARTH_R = 6371000.0
# MAV_FRAME_GLOBAL_RELATIVE_ALT: what MAVSDK 4.1's Mission plugin puts in MISSION_ITEM_INT.
FRAME = 3


def f32(x):
    """x as the float32 the wire carries."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def clean(x):
    """JSON-safe: NaN/inf -> None, recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    return x


def offset_to_latlon(north, east):
    lat0 = math.radians(HOME[0])
    dlat = math.degrees(north / EARTH_R)
    dlon = math.degrees(east / (EARTH_R * math.cos(lat0)))
    return HOME[0] + dlat, HOME[1] + dlon


def horizontal_m(lat1, lon1, lat2, lon2):
    """Equirectangular distance, fine at tens of metres."""
    x = math.radians(lon2 - lon1) * math.cos(math.radians((lat1 + lat2) / 2))
    y = math.radians(lat2 - lat1)
    return math.hypot(x, y) * EARTH_R


# --------------------------------------------------------------------------- the mission


def mission_items():
    """The four MissionItems, as the brief asks."""
    items = []
    for i, (n, e) in enumerate(OFFSETS):
        lat, lon = offset_to_latlon(n, e)
        last = i == len(OFFSETS) - 1
        items.append(
            MissionItem(
                latitude_deg=lat,
                longitude_deg=lon,
                relative_altitude_m=ALT_REL,
                speed_m_s=SPEED_M_S,  # adds DO_CHANGE_SPEED after the waypoint
                is_fly_through=False,
                gimbal_pitch_deg=float("nan"),  # finite would add gimbal items
                gimbal_yaw_deg=float("nan"),
                camera_action=(
                    MissionItem.CameraAction.TAKE_PHOTO if i == PHOTO_ITEM
                    else MissionItem.CameraAction.NONE
                ),
                loiter_time_s=DELAY_S if i == DELAY_ITEM else 0.0,  # > 0 adds NAV_DELAY
                camera_photo_interval_s=1.0,
                acceptance_radius_m=ACCEPT_M,
                yaw_deg=float("nan"),
                camera_photo_distance_m=float("nan"),
                vehicle_action=(
                    MissionItem.VehicleAction.LAND if last else MissionItem.VehicleAction.NONE
                ),
            )
        )
    return items


def raw_of(items):
    """The MISSION_ITEM_INTs MAVSDK 4.1's Mission plugin makes of `items` (mission_impl.cpp,
    convert_to_int_items: waypoint = NAV_WAYPOINT, param1 hold 0.5 s unless fly-through,
    param2 acceptance, param3 0, param4 yaw, degE7 x/y; LAND adds NAV_LAND at the same
    lat/lon, z 0, params NaN). 4.1 sends frame 3 (GLOBAL_RELATIVE_ALT, with degE7 x/y in
    MISSION_ITEM_INT), not 6 as older sources do: checked on the wire with a sniffer.
    A finite speed adds DO_CHANGE_SPEED (frame MISSION, ground speed, no throttle change), a
    loiter time NAV_DELAY (hour/minute/second -1), a photo IMAGE_START_CAPTURE (all cameras,
    one picture), in that order after the waypoint."""
    out = []
    nan = float("nan")
    bare = dict(frame=2, x=0, y=0, autocontinue=1)
    for it in items:
        x = int(round(it.latitude_deg * 1e7))
        y = int(round(it.longitude_deg * 1e7))
        out.append(
            dict(
                command=16,
                frame=FRAME,
                param1=0.0 if it.is_fly_through else 0.5,
                param2=f32(it.acceptance_radius_m),
                param3=0.0,
                param4=f32(it.yaw_deg),
                x=x,
                y=y,
                z=f32(it.relative_altitude_m),
                autocontinue=1,
            )
        )
        if math.isfinite(it.speed_m_s):
            out.append(dict(bare, command=178, param1=1.0, param2=f32(it.speed_m_s),
                            param3=-1.0, param4=0.0, z=nan))
        if math.isfinite(it.loiter_time_s) and it.loiter_time_s > 0:
            out.append(dict(bare, command=93, param1=f32(it.loiter_time_s), param2=-1.0,
                            param3=-1.0, param4=-1.0, z=0.0))
        if it.camera_action == MissionItem.CameraAction.TAKE_PHOTO:
            out.append(dict(bare, command=2000, param1=0.0, param2=0.0, param3=1.0,
                            param4=0.0, z=nan))
        if it.vehicle_action == MissionItem.VehicleAction.LAND:
            out.append(
                dict(command=21, frame=FRAME, param1=nan, param2=nan, param3=nan, param4=nan,
                     x=x, y=y, z=0.0, autocontinue=1)
            )
    for seq, d in enumerate(out):
        d["seq"] = seq
        d["current"] = 1 if seq == 0 else 0
        d["mission_type"] = 0
    return out


def raw_item_dict(r):
    return dict(
        seq=r.seq,
        command=r.command,
        frame=r.frame,
        param1=r.param1,
        param2=r.param2,
        param3=r.param3,
        param4=r.param4,
        x=r.x,
        y=r.y,
        z=r.z,
        autocontinue=r.autocontinue,
        current=r.current,
        mission_type=r.mission_type,
    )


def raw_item_of(d):
    return mission_raw_mod.MissionItem(
        seq=d["seq"], frame=d["frame"], command=d["command"], current=d["current"],
        autocontinue=d["autocontinue"], param1=d["param1"], param2=d["param2"],
        param3=d["param3"], param4=d["param4"], x=d["x"], y=d["y"], z=d["z"],
        mission_type=d["mission_type"],
    )


def same_float(a, b):
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return f32(a) == f32(b)


def compare_raw(uploaded, downloaded):
    """Item-by-item differences (command, frame, params, x, y, z, autocontinue, type)."""
    uploaded = [dict(u, mission_type=u.get("mission_type", 0)) for u in uploaded]
    diffs = []
    if len(uploaded) != len(downloaded):
        diffs.append(f"count: uploaded {len(uploaded)}, downloaded {len(downloaded)}")
    for i, (u, d) in enumerate(zip(uploaded, downloaded)):
        for k in ("command", "frame", "x", "y", "autocontinue", "mission_type"):
            if u[k] != d[k]:
                diffs.append(f"item {i} {k}: uploaded {u[k]}, downloaded {d[k]}")
        for k in ("param1", "param2", "param3", "param4", "z"):
            if not same_float(float(u[k]), float(d[k])):
                diffs.append(f"item {i} {k}: uploaded {u[k]!r}, downloaded {d[k]!r}")
        if d["seq"] != i:
            diffs.append(f"item {i} seq: downloaded {d['seq']}")
    return diffs


def compare_mission(uploaded, downloaded):
    """Mission-plugin level: what a Mission.download_mission() gives back."""
    diffs = []
    if len(uploaded) != len(downloaded):
        diffs.append(f"count: uploaded {len(uploaded)}, downloaded {len(downloaded)}")
    for i, (u, d) in enumerate(zip(uploaded, downloaded)):
        if round(u.latitude_deg * 1e7) != round(d.latitude_deg * 1e7):
            diffs.append(f"item {i} latitude: {u.latitude_deg} vs {d.latitude_deg}")
        if round(u.longitude_deg * 1e7) != round(d.longitude_deg * 1e7):
            diffs.append(f"item {i} longitude: {u.longitude_deg} vs {d.longitude_deg}")
        for k in ("relative_altitude_m", "acceptance_radius_m", "yaw_deg", "speed_m_s",
                  "gimbal_pitch_deg", "gimbal_yaw_deg"):
            if not same_float(getattr(u, k), getattr(d, k)):
                diffs.append(f"item {i} {k}: {getattr(u, k)!r} vs {getattr(d, k)!r}")
        for k in ("is_fly_through", "vehicle_action", "camera_action"):
            if getattr(u, k) != getattr(d, k):
                diffs.append(f"item {i} {k}: {getattr(u, k)!r} vs {getattr(d, k)!r}")
    return diffs


# --------------------------------------------------------------------------- logging


class Log:
    """MAVSDK's own log lines (kept for the report; stdout stays one JSON line)."""

    def __init__(self, verbose):
        self.t0 = time.monotonic()
        self.verbose = verbose
        self.lines = []
        self.lock = threading.Lock()

    def __call__(self, level, message, file, line):
        entry = f"{time.monotonic() - self.t0:7.2f} [{level.name}] {message}"
        with self.lock:
            self.lines.append((level, entry))
        if self.verbose:
            print(entry, file=sys.stderr, flush=True)
        return True  # keep MAVSDK from printing to stdout

    def note(self, text):
        self(LogLevel.INFO, "script: " + text, None, 0)

    def warnings(self, limit=60):
        with self.lock:
            w = [e for lvl, e in self.lines if lvl >= LogLevel.WARN]
        return w[-limit:]


# --------------------------------------------------------------------------- plan mode


def synthetic_heartbeat():
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as m

    enc = m.MAVLink(None, srcSystem=1, srcComponent=1)
    enc.robust_parsing = True
    msg = m.MAVLink_heartbeat_message(
        m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_GENERIC, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        0, m.MAV_STATE_STANDBY, 3)
    return msg.pack(enc)


def plan_mode(args, log):
    out = {"plan": args.plan, "errors": []}
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    system = None
    if args.port:
        drone.add_any_connection(f"udpin://127.0.0.1:{args.port}")
        system = drone.first_autopilot(args.plan_wait)
        if system is not None:
            out["system"] = "vehicle on udp port %d" % args.port
    if system is None:
        drone.add_any_connection("raw://")
        drone.subscribe_raw_bytes_to_be_sent(lambda _data: None)  # nobody to send to
        hb = synthetic_heartbeat()
        deadline = time.monotonic() + 5.0
        while system is None and time.monotonic() < deadline:
            drone.pass_received_raw_bytes(hb)
            system = drone.first_autopilot(0.2)
        out["system"] = "synthetic (raw://, sys 1 comp 1, QUADROTOR, GENERIC)"
    if system is None:
        out["errors"].append("no System to attach MissionRaw to")
        return out
    try:
        out["autopilot_type"] = system.autopilot_type().name
    except Exception:  # noqa: BLE001 -- diagnostic only
        pass
    try:
        data = MissionRaw(system).import_qgroundcontrol_mission(args.plan)
    except MissionRawError as e:
        out["errors"].append(f"import_qgroundcontrol_mission: {e.result.name}")
        return out
    keys = ("command", "frame", "param1", "param2", "param3", "param4", "x", "y", "z",
            "autocontinue")
    out["mission_items"] = [
        dict(seq=r.seq, **{k: getattr(r, k) for k in keys}, current=r.current,
             mission_type=r.mission_type)
        for r in data.mission_items
    ]
    out["geofence_items"] = len(data.geofence_items)
    out["rally_items"] = len(data.rally_items)
    if out["system"].startswith("vehicle"):
        # A vehicle started with `--mission FILE` returns what rtflight's importer made of
        # FILE: compare the two importers item by item.
        try:
            got = [raw_item_dict(x) for x in MissionRaw(system).download_mission()]
        except MissionRawError as e:
            out["errors"].append(f"MissionRaw.download_mission: {e.result.name}")
            return out
        out["vehicle_items"] = got
        diffs = compare_raw(out["mission_items"], got)
        out["equal_to_vehicle"] = not diffs
        if diffs:
            out["errors"].append("vehicle's mission differs from MAVSDK's import: "
                                 + "; ".join(diffs))
    return out


# --------------------------------------------------------------------------- flight mode


class State:
    """What the telemetry callbacks saw (MAVSDK calls them from its own thread)."""

    def __init__(self, waypoints):
        self.lock = threading.Lock()
        self.position = None
        self.positions = 0
        self.max_rel_alt = float("-inf")
        self.waypoints = waypoints  # [(lat, lon, rel_alt)]
        # Fastest ground speed on the way to each MAVSDK item (the progress's current).
        self.max_speed_to = [0.0] * len(waypoints)
        self.current = 0
        self.min_dist = [float("inf")] * len(waypoints)
        self.min_hdist = [float("inf")] * len(waypoints)
        self.tracking = False
        self.in_air = None
        self.was_in_air = False
        self.armed = None
        self.was_armed = False
        self.disarmed_after_arm = False
        self.landed_state = None
        self.progress = []  # (current, total) in order
        self.status_texts = []
        self.last_rx = time.monotonic()  # last telemetry of any kind
        self.touchdown = None  # when in_air went false after the flight (the last time)
        self.transitions = []  # (monotonic, what, value): in_air, armed, landed_state

    def on_position(self, p, _):
        with self.lock:
            self.position = p
            self.positions += 1
            self.last_rx = time.monotonic()
            if not self.tracking:
                return
            if math.isfinite(p.relative_altitude_m):
                self.max_rel_alt = max(self.max_rel_alt, p.relative_altitude_m)
            for i, (lat, lon, alt) in enumerate(self.waypoints):
                h = horizontal_m(p.latitude_deg, p.longitude_deg, lat, lon)
                d = math.hypot(h, p.relative_altitude_m - alt)
                self.min_hdist[i] = min(self.min_hdist[i], h)
                self.min_dist[i] = min(self.min_dist[i], d)

    def on_velocity(self, v, _):
        with self.lock:
            if self.tracking and 0 <= self.current < len(self.max_speed_to):
                i = self.current
                self.max_speed_to[i] = max(self.max_speed_to[i],
                                           math.hypot(v.north_m_s, v.east_m_s))

    def on_in_air(self, v, _):
        with self.lock:
            changed = self.in_air != bool(v)
            self.in_air = bool(v)
            self.last_rx = time.monotonic()
            if changed:
                self.transitions.append((time.monotonic(), "in_air", self.in_air))
            if v and self.tracking:
                self.was_in_air = True
            if changed and not v and self.was_in_air:
                self.touchdown = time.monotonic()  # the last one counts

    def on_armed(self, v, _):
        with self.lock:
            if self.armed != bool(v):
                self.transitions.append((time.monotonic(), "armed", bool(v)))
            self.armed = bool(v)
            self.last_rx = time.monotonic()
            if v:
                self.was_armed = True
            elif self.was_armed:
                self.disarmed_after_arm = True

    def on_landed(self, v, _):
        with self.lock:
            name = v.name if hasattr(v, "name") else str(v)
            if self.landed_state != name:
                self.transitions.append((time.monotonic(), "landed_state", name))
            self.landed_state = name

    def on_progress(self, p, _):
        with self.lock:
            if not self.progress or self.progress[-1] != (p.current, p.total):
                self.progress.append((p.current, p.total))
            self.current = p.current

    def on_status_text(self, s, _):
        with self.lock:
            self.status_texts.append(f"{getattr(s.type, 'name', s.type)}: {s.text}")


def fly(args, log):
    r = {
        "connected": False,
        "position_ok": False,
        "uploaded": 0,
        "download_equal": False,
        "mission_download_equal": False,
        "armed": False,
        "mission_started": False,
        "mission_finished": False,
        "landed_disarmed": False,
        "max_rel_alt_m": None,
        "waypoint_min_dist_m": [],
        "errors": [],
    }
    err = r["errors"]
    t_start = time.monotonic()

    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    url = f"udpin://127.0.0.1:{args.port}"
    res = drone.add_any_connection(url)
    if res.name != "SUCCESS":
        err.append(f"add_any_connection({url}): {res.name}")
        return r
    system = drone.first_autopilot(CONNECT_TIMEOUT)
    if system is None:
        err.append(f"no autopilot heard on {url} within {CONNECT_TIMEOUT:.0f} s")
        return r
    r["connected"] = True
    r["t_connected_s"] = round(time.monotonic() - t_start, 2)
    r["system_id"] = system.get_system_id()
    r["component_ids"] = system.component_ids()
    r["autopilot_type"] = system.autopilot_type().name
    r["vehicle_type"] = system.vehicle_type().name
    log.note(f"autopilot: system {r['system_id']}, components {r['component_ids']}")

    telemetry = Telemetry(system)
    action = Action(system)
    mission = Mission(system)
    mission_raw = MissionRaw(system)

    items = mission_items()
    waypoints = [(it.latitude_deg, it.longitude_deg, it.relative_altitude_m) for it in items]
    st = State(waypoints)
    telemetry.subscribe_position(st.on_position)
    telemetry.subscribe_in_air(st.on_in_air)
    telemetry.subscribe_velocity_ned(st.on_velocity)
    telemetry.subscribe_armed(st.on_armed)
    telemetry.subscribe_landed_state(st.on_landed)
    telemetry.subscribe_status_text(st.on_status_text)
    (mission_raw if args.upload == "raw" else mission).subscribe_mission_progress(st.on_progress)

    # A strict client asks for its rates (SET_MESSAGE_INTERVAL); a NACK is a fair answer,
    # silence (TIMEOUT) is not.
    rates = {}
    for name, fn in (("position", telemetry.set_rate_position),
                     ("in_air", telemetry.set_rate_in_air),
                     ("landed_state", telemetry.set_rate_landed_state)):
        try:
            fn(10.0 if name == "position" else 2.0)
            rates[name] = "SUCCESS"
        except Exception as e:  # noqa: BLE001 -- TelemetryError; report its result
            res_name = getattr(getattr(e, "result", None), "name", str(e))
            rates[name] = res_name
            if res_name in ("TIMEOUT", "NO_SYSTEM", "CONNECTION_ERROR", "UNKNOWN"):
                err.append(f"telemetry.set_rate_{name}: {res_name}")
    r["set_rate"] = rates

    # 1. Position: health (global + home) or a GLOBAL_POSITION_INT-based position.
    deadline = time.monotonic() + POSITION_TIMEOUT
    how = None
    health = None
    while time.monotonic() < deadline:
        health = telemetry.health()
        with st.lock:
            p = st.position
        if health.is_global_position_ok and health.is_home_position_ok:
            how = "health: global and home position ok"
            break
        if p is not None and math.isfinite(p.latitude_deg) and (
                p.latitude_deg != 0.0 or p.longitude_deg != 0.0):
            how = "position (GLOBAL_POSITION_INT)"
            # Give health a moment to follow, to report it.
            time.sleep(0.5)
            health = telemetry.health()
            break
        time.sleep(0.2)
    if health is not None:
        r["health"] = {k: getattr(health, k) for k in (
            "is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok",
            "is_magnetometer_calibration_ok", "is_local_position_ok",
            "is_global_position_ok", "is_home_position_ok", "is_armable")}
    if how is None:
        err.append(f"no global/home position within {POSITION_TIMEOUT:.0f} s "
                   "(health not ok and no GLOBAL_POSITION_INT)")
        return r
    r["position_ok"] = True
    r["position_via"] = how
    r["t_position_s"] = round(time.monotonic() - t_start, 2)
    with st.lock:
        p = st.position
    if p is not None:
        r["start_position"] = dict(lat=p.latitude_deg, lon=p.longitude_deg,
                                   abs_alt_m=p.absolute_altitude_m,
                                   rel_alt_m=p.relative_altitude_m)
        r["start_dist_from_sim_home_m"] = round(
            horizontal_m(p.latitude_deg, p.longitude_deg, HOME[0], HOME[1]), 2)
    try:
        h = telemetry.home()
        r["home"] = dict(lat=h.latitude_deg, lon=h.longitude_deg, abs_alt_m=h.absolute_altitude_m)
    except Exception as e:  # noqa: BLE001
        r["home"] = f"telemetry.home(): {e}"

    # 2. Upload.
    uploaded_raw = raw_of(items)
    try:
        if args.upload == "raw":
            mission_raw.upload_mission([raw_item_of(d) for d in uploaded_raw])
        else:
            mission.upload_mission(MissionPlan(items))
        r["uploaded"] = len(uploaded_raw)
        r["uploaded_with"] = "MissionRaw" if args.upload == "raw" else "Mission"
    except (MissionError, MissionRawError) as e:
        err.append(f"upload_mission: {e.result.name}")
    r["uploaded_items"] = uploaded_raw

    def download(tag):
        """MissionRaw download, compared; returns (items or None, diffs or error)."""
        try:
            got = [raw_item_dict(x) for x in mission_raw.download_mission()]
        except MissionRawError as e:
            return None, f"{tag} MissionRaw.download_mission: {e.result.name}"
        return got, compare_raw(uploaded_raw, got)

    # 4 (first pass, before the flight). The stack ends as soon as it has landed and
    # disarmed, so this is the download that must match; another follows the landing.
    if r["uploaded"]:
        got, diffs = download("pre-flight")
        if got is None:
            err.append(diffs)
        else:
            r["downloaded"] = got
            r["download_equal"] = not diffs
            if diffs:
                err.append("pre-flight download differs: " + "; ".join(diffs))
        if args.upload == "mission":
            try:
                plan = mission.download_mission()
                mdiffs = compare_mission(items, plan.mission_items)
                r["mission_download_equal"] = not mdiffs
                if mdiffs:
                    err.append("Mission.download_mission differs: " + "; ".join(mdiffs))
            except MissionError as e:
                err.append(f"Mission.download_mission: {e.result.name}")
        else:
            r["mission_download_equal"] = None
    if not r["uploaded"] or err:
        return r

    # 3. Arm (retry while the estimator settles) and start.
    arm_results = []
    deadline = time.monotonic() + ARM_TIMEOUT
    while True:
        try:
            action.arm()
            r["armed"] = True
            break
        except ActionError as e:
            name = e.result.name
            if not arm_results or arm_results[-1][0] != name:
                arm_results.append([name, 1])
            else:
                arm_results[-1][1] += 1
            if time.monotonic() >= deadline:
                err.append(f"arm(): refused for {ARM_TIMEOUT:.0f} s (last {name})")
                break
            time.sleep(1.0)
    r["arm_attempts"] = arm_results
    r["t_armed_s"] = round(time.monotonic() - t_start, 2)
    if not r["armed"]:
        return r

    with st.lock:
        st.tracking = True
    try:
        (mission_raw if args.upload == "raw" else mission).start_mission()
        r["mission_started"] = True
    except (MissionError, MissionRawError) as e:
        err.append(f"start_mission: {e.result.name}")
        return r
    t_mission = time.monotonic()

    # 3. Follow it to the landing.
    finisher = mission_raw if args.upload == "raw" else mission
    deadline = t_mission + FLIGHT_TIMEOUT
    finished_at = landed_at = None
    while time.monotonic() < deadline:
        try:
            if finisher.is_mission_finished() and finished_at is None:
                finished_at = time.monotonic()
        except (MissionError, MissionRawError) as e:
            err.append(f"is_mission_finished: {e.result.name}")
            break
        with st.lock:
            down = st.disarmed_after_arm and st.in_air is False and st.was_in_air
        if down and landed_at is None:
            landed_at = time.monotonic()
        if finished_at is not None and landed_at is not None:
            break
        if landed_at is not None and time.monotonic() - landed_at > 5.0:
            break  # landed, disarmed, and the finish never came
        with st.lock:
            silent_s = time.monotonic() - st.last_rx
        if silent_s > SILENCE_S:
            # The vehicle stopped talking: nothing more will come (rtflight fly ends the
            # stack once it has landed and disarmed), so say so now, not at the timeout.
            with st.lock:
                r["went_silent"] = dict(
                    after_start_s=round(time.monotonic() - silent_s - t_mission, 2),
                    after_touchdown_s=(round(time.monotonic() - silent_s - st.touchdown, 2)
                                       if st.touchdown is not None else None),
                    last_armed=st.armed, last_in_air=st.in_air,
                    last_landed_state=st.landed_state,
                    system_is_connected=system.is_connected())
            break
        time.sleep(0.1)
    r["mission_finished"] = finished_at is not None
    r["landed_disarmed"] = landed_at is not None
    if finished_at is not None:
        r["t_mission_finished_s"] = round(finished_at - t_mission, 2)
    if landed_at is not None:
        r["t_landed_disarmed_s"] = round(landed_at - t_mission, 2)
    r["t_flight_s"] = round(time.monotonic() - t_mission, 2)

    with st.lock:
        r["max_rel_alt_m"] = round(st.max_rel_alt, 2) if math.isfinite(st.max_rel_alt) else None
        r["waypoint_min_dist_m"] = [round(d, 2) if math.isfinite(d) else None
                                    for d in st.min_dist]
        # The leg to item 0 flies at the default: MAVSDK's speed item follows its waypoint.
        r["max_speed_to_item_m_s"] = [round(x, 2) for x in st.max_speed_to]
        r["speed_m_s"] = SPEED_M_S
        r["waypoint_min_hdist_m"] = [round(d, 2) if math.isfinite(d) else None
                                     for d in st.min_hdist]
        r["was_in_air"] = st.was_in_air
        r["armed_now"] = st.armed
        r["in_air_now"] = st.in_air
        r["landed_state"] = st.landed_state
        r["progress"] = st.progress
        r["positions_received"] = st.positions
        r["status_texts"] = st.status_texts[-30:]
        r["transitions"] = [[round(t - t_mission, 2), what, v] for t, what, v in st.transitions]
        last = st.position
    if last is not None:
        lat, lon, _ = waypoints[-1]
        r["land_dist_from_last_wp_m"] = round(
            horizontal_m(last.latitude_deg, last.longitude_deg, lat, lon), 2)
        r["final_rel_alt_m"] = round(last.relative_altitude_m, 2)

    if not r["mission_finished"]:
        err.append("is_mission_finished() never became true "
                   f"(progress seen: {r['progress']})")
    if not r["landed_disarmed"]:
        if "went_silent" in r:
            g = r["went_silent"]
            err.append(
                "no disarm seen: the vehicle went silent "
                f"{g['after_touchdown_s']} s after touchdown (in_air false, landed state "
                f"{g['last_landed_state']}) while its last HEARTBEAT still said "
                f"armed={g['last_armed']}")
        else:
            err.append(f"not landed and disarmed within {FLIGHT_TIMEOUT:.0f} s "
                       f"(was_in_air {r['was_in_air']}, armed {r['armed_now']}, "
                       f"in_air {r['in_air_now']})")
    if r["max_rel_alt_m"] is None or abs(r["max_rel_alt_m"] - ALT_REL) > 2.0:
        err.append(f"max relative altitude {r['max_rel_alt_m']} m, expected ~{ALT_REL} m")
    for i, d in enumerate(r["waypoint_min_dist_m"]):
        if d is None or d > REACH_TOL_M:
            err.append(f"waypoint {i}: closest approach {d} m > {REACH_TOL_M} m")
    if "land_dist_from_last_wp_m" in r and r["land_dist_from_last_wp_m"] > LAND_TOL_M:
        err.append(f"landed {r['land_dist_from_last_wp_m']} m from the last waypoint "
                   f"(> {LAND_TOL_M} m)")
    if r["progress"]:
        cur, tot = r["progress"][-1]
        if tot != len(items) or cur != tot:
            err.append(f"last mission progress {cur}/{tot}, expected {len(items)}/{len(items)}")

    # 4 (second pass, after the landing): only if the vehicle is still there.
    if system.is_connected():
        got, diffs = download("post-flight")
        if got is None:
            r["post_flight_download"] = diffs
            if system.is_connected():
                err.append(diffs)
        else:
            r["post_flight_download"] = "equal" if not diffs else "; ".join(diffs)
            if diffs:
                err.append("post-flight download differs: " + "; ".join(diffs))
    else:
        r["post_flight_download"] = "skipped: vehicle gone (the stack ended after landing)"
    return r


def connect_autopilot(port, timeout=CONNECT_TIMEOUT):
    """MAVSDK as a ground station on udpin://127.0.0.1:PORT, as its examples connect:
    (the Mavsdk instance, which must outlive the system, and the first autopilot or None)."""
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    drone.add_any_connection(f"udpin://127.0.0.1:{port}")
    return drone, drone.first_autopilot(timeout)


def arm_retrying(action, timeout=ARM_TIMEOUT):
    """Arms, retrying once a second while the vehicle refuses (its estimate settling): None
    once armed, else the name of the last refusal."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            action.arm()
            return None
        except ActionError as e:
            if time.monotonic() >= deadline:
                return e.result.name
            time.sleep(1.0)


def actions(args, log):
    r = {"errors": []}
    err = r["errors"]
    drone, system = connect_autopilot(args.port)
    if system is None:
        err.append("no autopilot")
        return r
    telemetry, action = Telemetry(system), Action(system)
    st = State([])
    telemetry.subscribe_position(st.on_position)
    telemetry.subscribe_armed(st.on_armed)
    telemetry.subscribe_in_air(st.on_in_air)
    speeds = []
    telemetry.subscribe_velocity_ned(lambda v, _: speeds.append(math.hypot(v.north_m_s, v.east_m_s)))

    def position():
        with st.lock:
            return st.position

    def call(name, fn, *a):
        try:
            fn(*a)
            r[name] = "SUCCESS"
            return True
        except ActionError as e:
            r[name] = e.result.name
            err.append(f"{name}: {e.result.name}")
            return False

    def fly_to(lat, lon, rel_alt, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            p = position()
            if p is not None and horizontal_m(p.latitude_deg, p.longitude_deg, lat, lon) < 1.5 \
                    and abs(p.relative_altitude_m - rel_alt) < 1.0:
                return True
            time.sleep(0.1)
        return False

    deadline = time.monotonic() + POSITION_TIMEOUT
    while position() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    refused = arm_retrying(action)
    if refused is not None:
        err.append(f"arm: {refused}")
        return r
    # MIS_TAKEOFF_ALT and MPC_XY_VEL_MAX over the parameter protocol, as MAVSDK sets them.
    # MAVSDK 4 has no Action.set_maximum_speed, and its set_takeoff_altitude only fills
    # NAV_TAKEOFF's param7, which PX4 reads as AMSL (below home: MIS_TAKEOFF_ALT). Its users
    # set PX4's parameters.
    for name, value in (("MIS_TAKEOFF_ALT", 6.0), ("MPC_XY_VEL_MAX", 3.0)):
        try:
            Param(system).set_param_float(name, value)
            r[f"set_{name}"] = "SUCCESS"
        except ParamError as e:
            r[f"set_{name}"] = e.result.name
            err.append(f"set_param_float({name}): {e.result.name}")
    if not call("takeoff", action.takeoff):
        return r
    time.sleep(10.0)
    r["takeoff_rel_alt_m"] = round(position().relative_altitude_m, 2)
    if abs(r["takeoff_rel_alt_m"] - 6.0) > 0.8:
        err.append(f"took off to {r['takeoff_rel_alt_m']} m, not MIS_TAKEOFF_ALT's 6")
    home_abs = position().absolute_altitude_m - position().relative_altitude_m
    a = offset_to_latlon(20.0, 0.0)
    del speeds[:]
    if call("goto_location", action.goto_location, a[0], a[1], home_abs + 8.0, 0.0):
        r["goto_flown"] = fly_to(a[0], a[1], 8.0, 40.0)
        r["goto_max_speed_m_s"] = round(max(speeds, default=0.0), 2)
        if not r["goto_flown"]:
            err.append("goto_location was not flown")
        if r["goto_max_speed_m_s"] > 3.6:
            err.append(f"flew {r['goto_max_speed_m_s']} m/s with MPC_XY_VEL_MAX 3")
    if call("set_current_speed", action.set_current_speed, 2.0):
        b = offset_to_latlon(20.0, 20.0)
        del speeds[:]
        # The reposition's own speed (param1) is not given: the speed change holds.
        if call("goto_location_2", action.goto_location, b[0], b[1], home_abs + 8.0, 90.0):
            r["goto_2_flown"] = fly_to(b[0], b[1], 8.0, 60.0)
            r["goto_2_max_speed_m_s"] = round(max(speeds, default=0.0), 2)
    if call("hold", action.hold):
        p0 = position()
        time.sleep(3.0)
        p1 = position()
        r["hold_drift_m"] = round(horizontal_m(p0.latitude_deg, p0.longitude_deg,
                                                p1.latitude_deg, p1.longitude_deg), 2)
        if r["hold_drift_m"] > 2.0:
            err.append(f"drifted {r['hold_drift_m']} m in hold")
    if call("land", action.land):
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            with st.lock:
                if st.disarmed_after_arm:
                    break
            time.sleep(0.2)
        with st.lock:
            r["landed_disarmed"] = st.disarmed_after_arm
        if not r["landed_disarmed"]:
            err.append("did not land and disarm")
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("port", type=int, nargs="?", default=None,
                    help="UDP port to listen on (the vehicle's [gcs] link udpout port)")
    ap.add_argument("--plan", help="import this QGC .plan with MAVSDK and print its items")
    ap.add_argument("--plan-wait", type=float, default=2.0,
                    help="--plan: seconds to wait for a vehicle on PORT before using a "
                         "synthetic one (default 2)")
    ap.add_argument("--upload", choices=("mission", "raw"), default="mission",
                    help="upload with the Mission plugin (default) or MissionRaw")
    ap.add_argument("--actions", action="store_true",
                    help="fly MAVSDK's Action plugin (takeoff, goto, speed, hold, land)")
    ap.add_argument("--verbose", action="store_true", help="MAVSDK's log on stderr")
    args = ap.parse_args()
    if args.plan is None and args.port is None:
        ap.error("PORT is required unless --plan is given")

    log = Log(args.verbose)
    log_subscribe(log)
    t0 = time.monotonic()
    try:
        if args.plan:
            out = plan_mode(args, log)
        elif args.actions:
            out = actions(args, log)
        else:
            out = fly(args, log)
    except Exception as e:  # noqa: BLE001 -- report, never a traceback instead of JSON
        out = {"errors": [f"{type(e).__name__}: {e}"]}
    out["elapsed_s"] = round(time.monotonic() - t0, 2)
    out["mavsdk_warnings"] = log.warnings()
    ok = not out["errors"]
    out["ok"] = ok
    print(json.dumps(clean(out), separators=(",", ":")), flush=True)
    # MAVSDK's threads and atexit teardown can take a while; the verdict is out.
    os._exit(0 if ok else 1)


if __name__ == "__main__":
    main()
