#!/usr/bin/env python3
"""A PX4-like autopilot board on pymavlink's codec: the far end of rtflight's board sensor
source, standing still on the ground.

Like PX4's mavlink module it streams nothing it was not asked for: MAV_CMD_SET_MESSAGE_INTERVAL
(acknowledged) turns on HIGHRES_IMU (SI units, body FRD; `fields_updated` flags the
magnetometer every 10 ms and the barometer every 20 ms) and GPS_RAW_INT (5 Hz, a 3-D fix with
its accuracies). Its clock is the time since it booted; it answers TIMESYNC with it. It counts
the HIL_ACTUATOR_CONTROLS it gets back, and those that say armed. With --reboot-at S its clock
starts again at S seconds (a board that rebooted). It prints a JSON summary once the stack has
been quiet for --quiet seconds.

It streams only while the stack talks to it (within 0.5 s).

usage: px4_board.py (udpin:IP:PORT | serial:PATH:BAUD) [--rate HZ] [--reboot-at S]
"""
import argparse
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink

HIGHRES_IMU, GPS_RAW_INT = 105, 24
IMU_FIELDS = 0b111111 | (1 << 12)           # accel, gyro, temperature
MAG_FIELDS = 0b111 << 6
BARO_FIELDS = (1 << 9) | (1 << 11)           # abs_pressure, pressure_alt
G = 9.80665
ALT_M = 488.0
PRESSURE_HPA = 1013.25 * (1.0 - 0.0065 * ALT_M / 288.15) ** 5.2558


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("address")
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--reboot-at", type=float, default=None)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--quiet", type=float, default=3.0)
    a = ap.parse_args()
    if a.address.startswith("serial:"):
        _, path, baud = a.address.split(":")
        m = mavutil.mavlink_connection(path, baud=int(baud), source_system=1, source_component=1)
        # A pty nobody reads fills up: a write that would block means the stack is gone.
        m.port.write_timeout = 0.5
    else:
        m = mavutil.mavlink_connection(a.address, source_system=1, source_component=1)
    print("listening", file=sys.stderr, flush=True)
    start = time.monotonic()
    boot = start
    streams = set()
    summary = {"imu_sent": 0, "gps_sent": 0, "timesync_answered": 0, "controls": 0,
               "armed_controls": 0, "requested": [], "reboots": 0}
    next_imu = next_gps = next_heartbeat = 0.0
    k = 0
    last_rx = None
    spoke = False
    while time.monotonic() - start < a.seconds:
        now = time.monotonic()
        if last_rx is not None and now - last_rx > a.quiet:
            break
        if a.reboot_at is not None and summary["reboots"] == 0 and now - start >= a.reboot_at:
            boot = now
            summary["reboots"] = 1
        board_us = int((now - boot) * 1e6)
        if spoke and now >= next_heartbeat:
            next_heartbeat = now + 1.0
            m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0,
                                 mav.MAV_STATE_STANDBY)
        # The stack went away (it answers 400 times a second while it runs): stop streaming.
        talking = last_rx is not None and now - last_rx < 0.5
        if HIGHRES_IMU in streams and talking and now >= next_imu:
            next_imu = max(next_imu + 1.0 / a.rate, now - 1.0 / a.rate)
            fields = IMU_FIELDS
            if k % max(1, int(a.rate / 100)) == 0:
                fields |= MAG_FIELDS
            if k % max(1, int(a.rate / 50)) == 0:
                fields |= BARO_FIELDS
            k += 1
            # At rest and level, with a little noise: specific force (0, 0, -g).
            n = 0.01 * math.sin(k * 0.7)
            m.mav.highres_imu_send(board_us, n, -n, -G + n, 0.001 * n, -0.001 * n, 0.0,
                                   0.21, 0.01, 0.42, PRESSURE_HPA, 0.0, ALT_M, 20.0, fields)
            summary["imu_sent"] += 1
        if GPS_RAW_INT in streams and talking and now >= next_gps:
            next_gps = now + 0.2
            m.mav.gps_raw_int_send(board_us, 3, 473977418, 85455939, int(ALT_M * 1000), 70, 110,
                                   0, 65535, 12, 0, 500, 800, 100, 0, 0)
            summary["gps_sent"] += 1
        r = m.recv_match(blocking=False)
        if r is None:
            if last_rx is not None and time.monotonic() - last_rx > a.quiet:
                break
            time.sleep(0.0002)
            continue
        spoke = True
        last_rx = time.monotonic()
        typ = r.get_type()
        if typ == "COMMAND_LONG" and r.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            summary["requested"].append(int(r.param1))
            if r.param2 > 0:
                streams.add(int(r.param1))
            elif r.param2 < 0:
                streams.discard(int(r.param1))
            m.mav.command_ack_send(r.command, mav.MAV_RESULT_ACCEPTED)
        elif typ == "TIMESYNC" and r.tc1 == 0:
            m.mav.timesync_send(int((time.monotonic() - boot) * 1e9), r.ts1)
            summary["timesync_answered"] += 1
        elif typ == "HIL_ACTUATOR_CONTROLS":
            summary["controls"] += 1
            if r.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
                summary["armed_controls"] += 1
    summary["requested"] = sorted(set(summary["requested"]))
    summary["ok"] = True
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
