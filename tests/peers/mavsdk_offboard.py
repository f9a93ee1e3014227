#!/usr/bin/env python3
"""MAVSDK 4.1's Offboard plugin flying the vehicle as a companion program does, then dying.

The companion (this script again, `--companion PORT`, a child process) connects as MAVSDK's
examples connect, arms (retrying while the vehicle has not settled), sets a first setpoint
(MAVSDK refuses to start without one), starts Offboard (DO_SET_MODE main mode OFFBOARD) and
flies, as `offboard_position_ned.py` and `offboard_velocity_*.py` do:
  1. up to 5 m and a 10 m square in position setpoints (PositionNedYaw, facing each leg);
  2. north at 2 m/s in NED velocity setpoints (VelocityNedYaw), then right at 1 m/s in body
     velocity setpoints (VelocityBodyYawspeed, MAV_FRAME_BODY_NED);
each corner and each leg checked against the vehicle's LOCAL_POSITION_NED. It then prints a
JSON line and keeps streaming until it is killed.

The parent watches the vehicle on its second ground-station link with pymavlink (HEARTBEAT's
PX4 custom mode and armed flag, at their arrival times), kills the companion with SIGKILL when
it reports -- a companion program that dies, its stream stopping mid-flight -- and checks what
PX4's rules ask: Offboard for COM_OF_LOSS_T (1 s), then Hold for COM_FAIL_ACT_T (5 s), then
Land, then disarmed on the ground.

usage: mavsdk_offboard.py PORT WATCH_PORT
PORT: MAVSDK's udpin port (the vehicle's `[gcs] link_0 = "udpout:127.0.0.1:PORT"`);
WATCH_PORT: the watcher's (`link_1`). One JSON line on stdout; exit 0 only if every check
passed ("errors" names each failure).
"""
import argparse
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))

from mavsdk_mission import arm_retrying, clean, connect_autopilot  # noqa: E402 -- the sibling peer's helpers

ALT_M = 5.0
SIDE_M = 10.0
REACH_M = 1.0
CONNECT_TIMEOUT = 30.0
ARM_TIMEOUT = 40.0
LEG_TIMEOUT = 25.0

# PX4 custom modes (main << 16 | sub << 24).
OFFBOARD = 6 << 16
HOLD = (4 << 16) | (3 << 24)
LAND = (4 << 16) | (6 << 24)


# --------------------------------------------------------------------- the companion


def companion(port):
    from mavsdk import log_subscribe
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import (Offboard, OffboardError, PositionNedYaw,
                                         VelocityBodyYawspeed, VelocityNedYaw)
    from mavsdk.plugins.telemetry import Telemetry

    log_subscribe(lambda *a: True)  # MAVSDK's log stays off stdout
    r = {"errors": []}
    err = r["errors"]
    drone, system = connect_autopilot(port, CONNECT_TIMEOUT)
    if system is None:
        err.append("no autopilot")
        return r
    telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
    lock = threading.Lock()
    state = {"ned": None, "vel": None, "mode": None}

    def on_ned(pv, _):
        with lock:
            state["ned"] = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
            state["vel"] = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)

    def on_mode(m, _):
        with lock:
            state["mode"] = m.name

    telemetry.subscribe_position_velocity_ned(on_ned)
    telemetry.subscribe_flight_mode(on_mode)

    def get(k):
        with lock:
            return state[k]

    refused = arm_retrying(action, ARM_TIMEOUT)
    if refused is not None:
        err.append(f"arm: {refused}")
        return r
    r["armed"] = True
    # MAVSDK's examples: a setpoint first, then start.
    try:
        offboard.start()
        err.append("offboard.start() without a setpoint succeeded")
    except OffboardError as e:
        r["start_without_setpoint"] = e.result.name
    offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    try:
        offboard.start()
        r["start"] = "SUCCESS"
    except OffboardError as e:
        err.append(f"offboard.start(): {e.result.name}")
        return r
    # The flight mode comes with the 1 Hz HEARTBEAT.
    deadline = time.monotonic() + 3.0
    while get("mode") != "OFFBOARD" and time.monotonic() < deadline:
        time.sleep(0.1)
    r["mode_after_start"] = get("mode")
    r["is_active"] = offboard.is_active()
    if r["mode_after_start"] != "OFFBOARD" or not r["is_active"]:
        err.append(f"after start: mode {r['mode_after_start']}, active {r['is_active']}")

    def reach(target, timeout=LEG_TIMEOUT):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            p = get("ned")
            if p is not None and math.dist(p, target) < REACH_M:
                return round(time.monotonic() - t0, 2)
            time.sleep(0.1)
        return None

    corners = [(0.0, 0.0, 0.0), (SIDE_M, 0.0, 0.0), (SIDE_M, SIDE_M, 90.0),
               (0.0, SIDE_M, 180.0), (0.0, 0.0, 270.0)]
    r["corners_s"] = []
    for n, e, yaw in corners:
        offboard.set_position_ned(PositionNedYaw(n, e, -ALT_M, yaw))
        took = reach((n, e, -ALT_M))
        r["corners_s"].append(took)
        if took is None:
            err.append(f"corner ({n}, {e}) at {ALT_M} m not reached: at {get('ned')}")
            return r
    def leg(key, send, axis, speed, tol, moved_at_least):
        """Flies 4 s at `speed` along NED `axis` (0 north, 1 east) as `send` asks, and checks
        the velocity and the distance moved."""
        start = get("ned")
        send()
        time.sleep(4.0)
        v, p = get("vel"), get("ned")
        moved = p[axis] - start[axis]
        r[key] = {"v": v, f"moved_{('north', 'east')[axis]}_m": round(moved, 2)}
        if not (abs(v[axis] - speed) < tol and abs(v[1 - axis]) < tol and moved > moved_at_least):
            err.append(f"{key} leg: velocity {v}, moved {moved:.1f} m")

    # North at 2 m/s, facing north; then right at 1 m/s in the body frame: east.
    leg("velocity_ned", lambda: offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0)),
        0, 2.0, 0.4, 5.0)
    leg("velocity_body",
        lambda: offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 1.0, 0.0, 0.0)),
        1, 1.0, 0.3, 2.0)
    offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    time.sleep(1.0)
    r["mode_before_death"] = get("mode")
    r["ready_to_die"] = True
    return r


# --------------------------------------------------------------------- the watcher


class Watcher:
    """HEARTBEATs of the vehicle on the second link: (time, custom mode, armed)."""

    def __init__(self, port):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil
        self.mav = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=254)
        self.lock = threading.Lock()
        self.beats = []
        self.stop = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop:
            m = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is None or m.get_srcSystem() != 1:
                continue
            armed = bool(m.base_mode & self.mav.MAV_MODE_FLAG_SAFETY_ARMED)
            with self.lock:
                self.beats.append((time.monotonic(), m.custom_mode, armed))

    def since(self, t0):
        with self.lock:
            return [b for b in self.beats if b[0] >= t0]


def first(beats, pred):
    return next((b for b in beats if pred(b)), None)


def parent(port, watch_port):
    r = {"errors": []}
    err = r["errors"]
    watcher = Watcher(watch_port)
    child = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--companion", str(port)],
                             stdout=subprocess.PIPE, text=True)
    import select
    ready, _, _ = select.select([child.stdout], [], [], 180.0)
    line = child.stdout.readline() if ready else ""
    try:
        report = json.loads(line)
    except ValueError:
        report = {"errors": [f"companion said {line!r}"]}
    r["companion"] = report
    err.extend(f"companion: {e}" for e in report.get("errors", []))
    if not report.get("ready_to_die"):
        child.kill()
        child.wait()
        return r
    killed = time.monotonic()
    child.send_signal(signal.SIGKILL)
    child.wait()
    deadline = killed + 45.0
    while time.monotonic() < deadline:
        beats = watcher.since(killed)
        if first(beats, lambda b: not b[2]) is not None:
            break
        time.sleep(0.2)
    watcher.stop = True
    beats = watcher.since(killed)
    hold = first(beats, lambda b: b[1] == HOLD)
    land = first(beats, lambda b: b[1] == LAND)
    disarmed = first(beats, lambda b: not b[2])
    last_offboard = max((b[0] for b in beats if b[1] == OFFBOARD), default=None)
    r["after_kill_s"] = {
        "last_offboard": None if last_offboard is None else round(last_offboard - killed, 2),
        "hold": None if hold is None else round(hold[0] - killed, 2),
        "land": None if land is None else round(land[0] - killed, 2),
        "disarmed": None if disarmed is None else round(disarmed[0] - killed, 2),
    }
    a = r["after_kill_s"]
    # HEARTBEATs come at 1 Hz: each time is known to about a second.
    if a["hold"] is None or not 0.5 <= a["hold"] <= 3.0:
        err.append(f"Hold {a['hold']} s after the companion died (COM_OF_LOSS_T 1 s)")
    if a["land"] is None or a["hold"] is None or not 4.0 <= a["land"] - a["hold"] <= 7.0:
        err.append(f"Land {a['land']} s after it died, Hold at {a['hold']} (COM_FAIL_ACT_T 5 s)")
    if a["disarmed"] is None:
        err.append("not disarmed within 45 s of the companion's death")
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("port", type=int, nargs="?")
    ap.add_argument("watch_port", type=int, nargs="?")
    ap.add_argument("--companion", type=int, help="(internal) be the companion on this port")
    args = ap.parse_args()
    t0 = time.monotonic()
    if args.companion is not None:
        # Die with the parent (PR_SET_PDEATHSIG): a killed test leaves no companion behind.
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
        try:
            out = companion(args.companion)
        except Exception as e:  # noqa: BLE001 -- report, never a traceback instead of JSON
            out = {"errors": [f"{type(e).__name__}: {e}"]}
        print(json.dumps(clean(out), separators=(",", ":")), flush=True)
        # Keep streaming (MAVSDK's thread) until the parent kills this process.
        time.sleep(3600)
        os._exit(0)
    if args.port is None or args.watch_port is None:
        ap.error("PORT and WATCH_PORT are required")
    try:
        out = parent(args.port, args.watch_port)
    except Exception as e:  # noqa: BLE001
        out = {"errors": [f"{type(e).__name__}: {e}"]}
    out["elapsed_s"] = round(time.monotonic() - t0, 2)
    out["ok"] = not out["errors"]
    print(json.dumps(clean(out), separators=(",", ":")), flush=True)
    os._exit(0 if out["ok"] else 1)


if __name__ == "__main__":
    main()
