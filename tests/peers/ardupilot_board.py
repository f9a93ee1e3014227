#!/usr/bin/env python3
"""An ArduPilot-like output board on pymavlink's codec: the far end of the actuator's
rc-override backend.

It answers PARAM_REQUEST_READ (by name) from its parameter table, streams SERVO_OUTPUT_RAW at the
interval MAV_CMD_SET_MESSAGE_INTERVAL asks for, and takes RC_CHANNELS_OVERRIDE as ArduPilot
does: only from the system its GCS-sysid parameter names, addressed to it, ignored when
RC_OVERRIDE_TIME is 0; an override expires after RC_OVERRIDE_TIME. Outputs whose SERVOn_FUNCTION
is RCINm passthrough (50 + m) copy RC input m; as ArduPilot's passthrough, they hold their last
value when the override expires. It prints a JSON summary when the sender has been quiet for
--quiet seconds.

usage: ardupilot_board.py (udpin:IP:PORT | serial:PATH:BAUD) [--param NAME=VALUE ...]
"""
import argparse
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink

DEFAULTS = {
    "SERVO1_FUNCTION": 51, "SERVO2_FUNCTION": 52, "SERVO3_FUNCTION": 53, "SERVO4_FUNCTION": 54,
    "RC_OVERRIDE_TIME": 0.3, "SYSID_MYGCS": 255, "SYSID_THISMAV": 1,
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("address")
    ap.add_argument("--param", action="append", default=[])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--quiet", type=float, default=3.0)
    a = ap.parse_args()
    params = dict(DEFAULTS)
    for p in a.param:
        name, value = p.split("=")
        params[name] = float(value)
    if a.address.startswith("serial:"):
        _, path, baud = a.address.split(":")
        m = mavutil.mavlink_connection(path, baud=int(baud), source_system=1, source_component=1)
    else:
        m = mavutil.mavlink_connection(a.address, source_system=1, source_component=1)
    print("listening", file=sys.stderr, flush=True)
    gcs = params.get("SYSID_MYGCS", params.get("MAV_GCS_SYSID"))
    rc = [0] * 19
    outputs = [1000] * 17
    last_override = None
    interval = None
    next_report = 0.0
    next_heartbeat = 0.0
    start = time.monotonic()
    last_rx = None
    summary = {
        "overrides": 0, "overrides_ignored": 0, "requested": [], "max_motor_pwm": 0,
        "override_max_per_second": 0, "reports": 0, "expired": 0,
    }
    per_second = {}
    spoke = False
    while time.monotonic() - start < a.seconds:
        now = time.monotonic()
        if spoke and now >= next_heartbeat:
            next_heartbeat = now + 1.0
            m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                 mav.MAV_STATE_STANDBY)
        t = params.get("RC_OVERRIDE_TIME", 3.0)
        if last_override is not None and t > 0 and now - last_override > t:
            last_override = None
            summary["expired"] += 1
        for n in range(1, 17):
            f = params.get(f"SERVO{n}_FUNCTION", 0)
            if 51 <= f <= 66 and last_override is not None:
                v = rc[int(f) - 50]
                if v:
                    outputs[n] = v
        if interval and now >= next_report:
            next_report = now + interval
            o = outputs
            m.mav.servo_output_raw_send(int((now - start) * 1e6), 0, o[1], o[2], o[3], o[4], o[5],
                                        o[6], o[7], o[8])
            summary["reports"] += 1
        r = m.recv_match(blocking=True, timeout=0.005)
        if r is None:
            if last_rx is not None and time.monotonic() - last_rx > a.quiet:
                break
            continue
        spoke = True
        last_rx = time.monotonic()
        typ = r.get_type()
        if typ == "PARAM_REQUEST_READ":
            name = r.param_id if isinstance(r.param_id, str) else r.param_id.decode()
            summary["requested"].append(name)
            if name in params:
                m.mav.param_value_send(name.encode(), float(params[name]),
                                       mav.MAV_PARAM_TYPE_REAL32, len(params), 0)
        elif typ == "COMMAND_LONG" and r.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(r.param1) == 36 and r.param2 > 0:
                interval = r.param2 * 1e-6
            m.mav.command_ack_send(r.command, mav.MAV_RESULT_ACCEPTED)
        elif typ == "RC_CHANNELS_OVERRIDE":
            ok = (r.get_srcSystem() == gcs and r.target_system == params["SYSID_THISMAV"]
                  and params.get("RC_OVERRIDE_TIME", 3.0) != 0)
            if not ok:
                summary["overrides_ignored"] += 1
                continue
            summary["overrides"] += 1
            sec = int(last_rx - start)
            per_second[sec] = per_second.get(sec, 0) + 1
            for i in range(1, 9):
                v = getattr(r, f"chan{i}_raw")
                if v != 65535:
                    rc[i] = v
            last_override = last_rx
            motors = [rc[int(params.get(f"SERVO{n}_FUNCTION", 0)) - 50]
                      for n in range(1, 5) if 51 <= params.get(f"SERVO{n}_FUNCTION", 0) <= 66]
            summary["max_motor_pwm"] = max([summary["max_motor_pwm"]] + motors)
    summary["override_max_per_second"] = max(per_second.values()) if per_second else 0
    summary["final_outputs"] = outputs[1:5]
    summary["requested"] = sorted(set(summary["requested"]))
    summary["ok"] = True
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
