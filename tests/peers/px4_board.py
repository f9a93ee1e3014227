#!/usr/bin/env python3
"""A PX4-like (or, with --autopilot ardupilot, an ArduPilot-like) autopilot board on pymavlink's
codec: the far end of rtflight's board sensor source, standing still on the ground.

Like PX4's mavlink module it streams nothing it was not asked for: MAV_CMD_SET_MESSAGE_INTERVAL
(acknowledged) turns on HIGHRES_IMU (SI units, body FRD; `fields_updated` flags the
magnetometer every 10 ms and the barometer every 20 ms) and GPS_RAW_INT (5 Hz, a 3-D fix with
its accuracies). Its clock is the time since it booted; it answers TIMESYNC with it. It counts
the HIL_ACTUATOR_CONTROLS it gets back, and those that say armed. With --reboot-at S its clock
starts again at S seconds (a board that rebooted; `armed_at_reboot` and
`armed_controls_after_reboot` tell whether that was mid-flight and whether the outputs went on). It prints a JSON summary once the stack has
been quiet for --quiet seconds.

--autopilot ardupilot plays ArduPilot Copter (libraries/GCS_MAVLink/GCS_Common.cpp) wired as
config/companion.toml says: MAV_CMD_SET_MESSAGE_INTERVAL (acknowledged) turns on SCALED_IMU
(mG, mrad/s, mgauss, `time_boot_ms`; the compass in every message; at most its 400 Hz loop
rate), SCALED_PRESSURE (hPa, cdegC, at the interval asked) and GPS_RAW_INT (each fix once, at
the GPS's 5 Hz, `time_usec` the fix's boot time in ms), and SERVO_OUTPUT_RAW at the interval
asked. It answers PARAM_REQUEST_READ by name from its parameter table (PARAM_VALUE with
ArduPilot's types; an unknown name is not answered) and takes RC_CHANNELS_OVERRIDE as
ArduPilot does: only from the system SYSID_MYGCS names, addressed to SYSID_THISMAV, ignored
when RC_OVERRIDE_TIME is 0; an override expires after RC_OVERRIDE_TIME. Outputs whose
SERVOn_FUNCTION is RCINm passthrough (50 + m) copy RC input m (holding their last value when
the override expires). `controls` counts the overrides taken, `armed_controls` those with a
motor channel (RC 1-4) above the disarmed 1000 µs.

--garbage puts bad input on the live link, mixed into the normal stream: before every 50th
write one piece of garbage, in turn a truncated copy of the frame about to go, a copy of it
with a corrupted CRC byte, random bytes, and a frame with a valid CRC but an enum value the
dialect does not define (a HEARTBEAT of MAV_TYPE 250: the only kind a MAVLink parser can count
as undecodable; the first three are skipped while it resynchronises); and every 200th IMU
message is bad: HIGHRES_IMU with a NaN acceleration, SCALED_IMU with its time 5 ms back. The
summary counts them (`garbage_sent`, `garbage` by kind, `nan_sent`, `time_back_sent`,
`bad_samples_sent`).

It streams only while the stack talks to it (within 0.5 s).

usage: px4_board.py (udpin:IP:PORT | serial:PATH:BAUD) [--rate HZ] [--reboot-at S]
                    [--autopilot px4|ardupilot] [--param NAME=VALUE ...] [--garbage]
"""
import argparse
import json
import math
import os
import random
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink

GPS_RAW_INT, SCALED_IMU, SCALED_PRESSURE, SERVO_OUTPUT_RAW, HIGHRES_IMU = 24, 26, 29, 36, 105
IMU_FIELDS = 0b111111 | (1 << 12)           # accel, gyro, temperature
MAG_FIELDS = 0b111 << 6
BARO_FIELDS = (1 << 9) | (1 << 11)           # abs_pressure, pressure_alt
G = 9.80665
ALT_M = 488.0
PRESSURE_HPA = 1013.25 * (1.0 - 0.0065 * ALT_M / 288.15) ** 5.2558
MAG_GAUSS = (0.21, 0.01, 0.42)
DISARMED_PWM = 1000
# ArduPilot's loop rate caps every stream (Copter: 400 Hz), and its GPS gives a fix at 5 Hz
# (GPS_RATE_MS 200).
ARDUPILOT_MAX_HZ = 400.0
GPS_PERIOD_S = 0.2

# An ArduPilot Copter configured as config/companion.toml says (name: (value, MAV_PARAM_TYPE)).
INT16, REAL32 = mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_REAL32
ARDUPILOT_PARAMS = {
    "SYSID_THISMAV": (1, INT16), "SYSID_MYGCS": (255, INT16),
    "RC_OVERRIDE_TIME": (0.3, REAL32), "BRD_SAFETY_DEFLT": (0, INT16),
    "SERIAL2_PROTOCOL": (2, mav.MAV_PARAM_TYPE_INT8), "SERIAL2_BAUD": (921, mav.MAV_PARAM_TYPE_INT32),
}
for _n in range(1, 17):
    ARDUPILOT_PARAMS[f"SERVO{_n}_FUNCTION"] = (50 + _n if _n <= 4 else 0, INT16)
    ARDUPILOT_PARAMS[f"SERVO{_n}_MIN"] = (1000, INT16)
    ARDUPILOT_PARAMS[f"SERVO{_n}_MAX"] = (2000, INT16)
    ARDUPILOT_PARAMS[f"SERVO{_n}_TRIM"] = (1000 if _n <= 4 else 1500, INT16)
    ARDUPILOT_PARAMS[f"RC{_n}_MIN"] = (1100, INT16)
    ARDUPILOT_PARAMS[f"RC{_n}_MAX"] = (1900, INT16)
    ARDUPILOT_PARAMS[f"RC{_n}_TRIM"] = (1100 if _n == 3 else 1500, INT16)

GARBAGE_KINDS = ("truncated", "bad_crc", "random", "bad_enum")
GARBAGE_EVERY = 50
BAD_SAMPLE_EVERY = 200


class Garbage:
    """The connection's writer (pymavlink's `mav.file`): every GARBAGE_EVERY-th write is
    preceded by one piece of garbage, the kinds in turn."""

    def __init__(self, conn, summary, enabled):
        self.conn, self.summary, self.enabled = conn, summary, enabled
        self.writes = 0
        self.rng = random.Random(25)
        if enabled:
            summary["garbage"] = {k: 0 for k in GARBAGE_KINDS}

    def junk(self, buf):
        kind = GARBAGE_KINDS[self.summary["garbage_sent"] % len(GARBAGE_KINDS)]
        if kind == "truncated":
            out = buf[: self.rng.randint(4, max(4, len(buf) - 3))]
        elif kind == "bad_crc":
            out = bytearray(buf)
            out[-1 - self.rng.randint(0, 1)] ^= 0x5A
            out = bytes(out)
        elif kind == "random":
            out = bytes(self.rng.getrandbits(8) for _ in range(self.rng.randint(8, 64)))
            if self.rng.random() < 0.5:
                out = b"\xfd" + out
        else:
            # MAV_TYPE 250 is not in the dialect: valid framing, undecodable message.
            out = mav.MAVLink_heartbeat_message(250, mav.MAV_AUTOPILOT_GENERIC, 0, 0,
                                                mav.MAV_STATE_STANDBY, 3).pack(self.conn.mav)
        self.summary["garbage"][kind] += 1
        self.summary["garbage_sent"] += 1
        return out

    def write(self, buf):
        self.writes += 1
        if self.enabled and self.writes % GARBAGE_EVERY == 0:
            self.conn.write(self.junk(bytes(buf)))
        self.conn.write(buf)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("address")
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--reboot-at", type=float, default=None)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--quiet", type=float, default=3.0)
    ap.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4")
    ap.add_argument("--param", action="append", default=[],
                    help="ardupilot: NAME=VALUE replaces (or adds) a parameter")
    ap.add_argument("--garbage", action="store_true")
    a = ap.parse_args()
    ardupilot = a.autopilot == "ardupilot"
    params = dict(ARDUPILOT_PARAMS)
    for p in a.param:
        name, value = p.split("=")
        params[name] = (float(value), params.get(name, (0, REAL32))[1])
    rate = min(a.rate, ARDUPILOT_MAX_HZ) if ardupilot else a.rate
    if a.address.startswith("serial:"):
        _, path, baud = a.address.split(":")
        m = mavutil.mavlink_connection(path, baud=int(baud), source_system=1, source_component=1)
        # A pty nobody reads fills up: a write that would block means the stack is gone.
        m.port.write_timeout = 0.5
    else:
        m = mavutil.mavlink_connection(a.address, source_system=1, source_component=1)
    summary = {"autopilot": a.autopilot, "imu_sent": 0, "gps_sent": 0, "timesync_answered": 0,
               "controls": 0, "armed_controls": 0, "armed_controls_after_reboot": 0,
               "armed_at_reboot": False, "requested": [], "reboots": 0,
               "garbage_sent": 0, "nan_sent": 0, "time_back_sent": 0, "bad_samples_sent": 0}
    if ardupilot:
        summary.update({"baro_sent": 0, "servo_reports": 0, "overrides_ignored": 0,
                        "params_requested": [], "max_motor_pwm": 0, "expired": 0})
    m.mav.file = Garbage(m, summary, a.garbage)
    print("listening", file=sys.stderr, flush=True)
    start = time.monotonic()
    boot = start
    # id -> interval asked [s] (0: the board's default).
    streams = {}
    imu_id = SCALED_IMU if ardupilot else HIGHRES_IMU
    next_imu = next_gps = next_heartbeat = next_baro = next_servo = 0.0
    # ArduPilot's times are milliseconds: the last one of each stream, kept increasing.
    last_ms = {}
    k = 0
    last_rx = None
    spoke = False
    rc = [0] * 19
    outputs = [DISARMED_PWM] * 17
    last_override = None

    def boot_ms(stream, now):
        ms = max(int((now - boot) * 1000), last_ms.get(stream, -1) + 1)
        last_ms[stream] = ms
        return ms

    def value(name):
        return params[name][0] if name in params else None

    while time.monotonic() - start < a.seconds:
        now = time.monotonic()
        if last_rx is not None and now - last_rx > a.quiet:
            break
        if a.reboot_at is not None and summary["reboots"] == 0 and now - start >= a.reboot_at:
            boot = now
            last_ms.clear()
            summary["reboots"] = 1
            summary["armed_at_reboot"] = summary["armed_controls"] > 0
        board_us = int((now - boot) * 1e6)
        if spoke and now >= next_heartbeat:
            next_heartbeat = now + 1.0
            if ardupilot:
                m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                     mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
                                     mav.MAV_STATE_STANDBY)
            else:
                m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0,
                                     mav.MAV_STATE_STANDBY)
        # The stack went away (it answers 400 times a second while it runs): stop streaming.
        talking = last_rx is not None and now - last_rx < 0.5
        if imu_id in streams and talking and now >= next_imu:
            next_imu = max(next_imu + 1.0 / rate, now - 1.0 / rate)
            k += 1
            bad = a.garbage and k % BAD_SAMPLE_EVERY == 0
            # At rest and level, with a little noise: specific force (0, 0, -g).
            n = 0.01 * math.sin(k * 0.7)
            if ardupilot:
                if bad:
                    # A sample from 5 ms before the last one (a reordered or repeated frame).
                    ms = max(0, last_ms.get(SCALED_IMU, 0) - 5)
                    summary["time_back_sent"] += 1
                else:
                    ms = boot_ms(SCALED_IMU, now)
                m.mav.scaled_imu_send(ms, round(n * 1000 / G), round(-n * 1000 / G),
                                      round((-G + n) * 1000 / G), round(n), round(-n), 0,
                                      *(round(f * 1000) for f in MAG_GAUSS), 2000)
            else:
                fields = IMU_FIELDS
                if (k - 1) % max(1, int(rate / 100)) == 0:
                    fields |= MAG_FIELDS
                if (k - 1) % max(1, int(rate / 50)) == 0:
                    fields |= BARO_FIELDS
                xacc = float("nan") if bad else n
                if bad:
                    summary["nan_sent"] += 1
                m.mav.highres_imu_send(board_us, xacc, -n, -G + n, 0.001 * n, -0.001 * n, 0.0,
                                       *MAG_GAUSS, PRESSURE_HPA, 0.0, ALT_M, 20.0, fields)
            if bad:
                summary["bad_samples_sent"] += 1
            summary["imu_sent"] += 1
        if ardupilot and SCALED_PRESSURE in streams and talking and now >= next_baro:
            period = max(streams[SCALED_PRESSURE] or 0.1, 1.0 / ARDUPILOT_MAX_HZ)
            next_baro = max(next_baro + period, now - period)
            m.mav.scaled_pressure_send(boot_ms(SCALED_PRESSURE, now), PRESSURE_HPA, 0.0, 2000, 0)
            summary["baro_sent"] += 1
        if GPS_RAW_INT in streams and talking and now >= next_gps:
            next_gps = now + GPS_PERIOD_S
            fix_us = boot_ms(GPS_RAW_INT, now) * 1000 if ardupilot else board_us
            m.mav.gps_raw_int_send(fix_us, 3, 473977418, 85455939, int(ALT_M * 1000), 70, 110,
                                   0, 65535, 12, 0, 500, 800, 100, 0, 0)
            summary["gps_sent"] += 1
        if ardupilot:
            t = value("RC_OVERRIDE_TIME")
            if last_override is not None and t > 0 and now - last_override > t:
                last_override = None
                summary["expired"] += 1
            for out in range(1, 17):
                f = value(f"SERVO{out}_FUNCTION") or 0
                if 51 <= f <= 66 and last_override is not None and rc[int(f) - 50]:
                    outputs[out] = rc[int(f) - 50]
            if SERVO_OUTPUT_RAW in streams and talking and now >= next_servo:
                period = max(streams[SERVO_OUTPUT_RAW] or 0.1, 1.0 / ARDUPILOT_MAX_HZ)
                next_servo = now + period
                m.mav.servo_output_raw_send(board_us & 0xFFFFFFFF, 0, *outputs[1:9])
                summary["servo_reports"] += 1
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
            if r.param2 >= 0:
                streams[int(r.param1)] = r.param2 * 1e-6
            else:
                streams.pop(int(r.param1), None)
            m.mav.command_ack_send(r.command, mav.MAV_RESULT_ACCEPTED)
        elif typ == "TIMESYNC" and r.tc1 == 0:
            m.mav.timesync_send(int((time.monotonic() - boot) * 1e9), r.ts1)
            summary["timesync_answered"] += 1
        elif typ == "HIL_ACTUATOR_CONTROLS" and not ardupilot:
            summary["controls"] += 1
            if r.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
                summary["armed_controls"] += 1
                if summary["reboots"]:
                    summary["armed_controls_after_reboot"] += 1
        elif typ == "PARAM_REQUEST_READ" and ardupilot:
            name = r.param_id if isinstance(r.param_id, str) else r.param_id.decode()
            summary["params_requested"].append(name)
            if name in params and r.target_system == value("SYSID_THISMAV"):
                names = list(params)
                v, kind = params[name]
                m.mav.param_value_send(name.encode(), float(v), kind, len(names),
                                       names.index(name))
        elif typ == "RC_CHANNELS_OVERRIDE" and ardupilot:
            if (r.get_srcSystem() != value("SYSID_MYGCS")
                    or r.target_system != value("SYSID_THISMAV")
                    or value("RC_OVERRIDE_TIME") == 0):
                summary["overrides_ignored"] += 1
                continue
            summary["controls"] += 1
            chans = [getattr(r, f"chan{i}_raw") for i in range(1, 9)]
            for i, v in enumerate(chans, start=1):
                # UINT16_MAX: leave the channel alone; 0: release it to the radio.
                if v != 65535:
                    rc[i] = v
            last_override = last_rx
            motors = [v for v in chans[:4] if v not in (0, 65535)]
            if any(v > DISARMED_PWM for v in motors):
                summary["armed_controls"] += 1
            summary["max_motor_pwm"] = max([summary["max_motor_pwm"]] + motors)
    summary["requested"] = sorted(set(summary["requested"]))
    if ardupilot:
        summary["params_requested"] = sorted(set(summary["params_requested"]))
        summary["final_outputs"] = outputs[1:5]
    summary["ok"] = True
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
