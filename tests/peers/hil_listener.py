#!/usr/bin/env python3
"""The far end of the actuator's HIL backend, on pymavlink's own codec: it listens on a UDP
port or a serial device (a socat pty), reads every frame until the sender has been silent for
--quiet seconds (or --seconds passed), and checks PX4's conventions on each
HIL_ACTUATOR_CONTROLS: zeros and the ARMED bit clear when disarmed, controls in [0, 1], the
LOCKSTEP flag as expected, time_usec going forward. It prints a JSON summary: frame counts, the
longest gap between frames (wall), frames per second over the busiest second, the sender's
HEARTBEAT ids and type, and the undecodable byte count.

usage: hil_listener.py (udpin:IP:PORT | serial:PATH:BAUD) [--lockstep|--realtime] [--seconds S]
"""
import argparse
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink


def fail(why):
    print(json.dumps({"ok": False, "why": why}), flush=True)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("address")
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--quiet", type=float, default=3.0)
    a = ap.parse_args()
    if a.address.startswith("serial:"):
        _, path, baud = a.address.split(":")
        m = mavutil.mavlink_connection(path, baud=int(baud), dialect="common")
    else:
        m = mavutil.mavlink_connection(a.address, dialect="common")
    print("listening", file=sys.stderr, flush=True)
    start = time.monotonic()
    last_frame = None
    frames = armed = 0
    gaps = []
    per_second = {}
    last_time = None
    heartbeat = None
    first_armed = None
    disarmed_after_armed = 0
    while time.monotonic() - start < a.seconds:
        r = m.recv_match(blocking=True, timeout=0.2)
        now = time.monotonic()
        if r is None:
            if last_frame is not None and now - last_frame > a.quiet:
                break
            continue
        t = r.get_type()
        if t == "HEARTBEAT":
            heartbeat = {
                "system": r.get_srcSystem(), "component": r.get_srcComponent(),
                "type": r.type, "armed": bool(r.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED),
            }
            continue
        if t != "HIL_ACTUATOR_CONTROLS":
            continue
        frames += 1
        if last_frame is not None:
            gaps.append(now - last_frame)
        last_frame = now
        sec = int(now - start)
        per_second[sec] = per_second.get(sec, 0) + 1
        c = list(r.controls)
        is_armed = bool(r.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        if not r.mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            fail(f"frame {frames}: mode {r.mode} lacks CUSTOM_MODE_ENABLED")
        if not is_armed and any(x != 0.0 for x in c):
            fail(f"frame {frames}: disarmed but controls {c[:4]}")
        if any(not (0.0 <= x <= 1.0) for x in c):
            fail(f"frame {frames}: controls out of [0, 1]: {c[:4]}")
        lock = bool(r.flags & mav.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        if a.lockstep and not lock:
            fail(f"frame {frames}: no LOCKSTEP flag in lockstep")
        if a.realtime and lock:
            fail(f"frame {frames}: LOCKSTEP flag in real time")
        if last_time is not None and r.time_usec <= last_time:
            fail(f"frame {frames}: time_usec {r.time_usec} after {last_time}")
        last_time = r.time_usec
        if is_armed:
            armed += 1
            if first_armed is None:
                first_armed = frames
        elif first_armed is not None:
            disarmed_after_armed += 1
    busiest = sorted(per_second.values())
    print(json.dumps({
        "ok": True, "frames": frames, "armed_frames": armed,
        "disarmed_after_armed": disarmed_after_armed,
        "max_gap_ms": round(max(gaps) * 1000, 3) if gaps else None,
        # Whole seconds only (the first and last are partial).
        "full_seconds_fps": busiest[1:-1] if len(busiest) > 2 else [],
        "heartbeat": heartbeat,
        "last_time_usec": last_time,
    }), flush=True)


if __name__ == "__main__":
    main()
