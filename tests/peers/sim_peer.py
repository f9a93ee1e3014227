#!/usr/bin/env python3
"""A PX4-protocol simulator written against pymavlink's own codec, the far end of the bridge.

It serves PX4's simulator MAVLink API as jMAVSim or Gazebo-classic do: it listens on TCP, waits
for the flight stack's first message, then steps a simple vertical model (level attitude, point
mass, four motors whose thrust is linear in the command) in lockstep: per step HIL_GPS when due,
HIL_STATE_QUATERNION, then HIL_SENSOR (with fields_updated), and it waits for the one
HIL_ACTUATOR_CONTROLS answering that HIL_SENSOR before it steps again. It checks every answer
(time_usec, LOCKSTEP flag, mode bits, zero controls when disarmed, range) and prints a JSON
summary on stdout; it exits non-zero on the first violation, naming it.

usage: sim_peer.py PORT STEPS [--rate HZ] [--gps-every N] [--close-after N]
"""
import argparse
import json
import os
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink

HOME = (47.397742, 8.545594, 488.0)
MASS = 2.06
G = 9.80665
HOVER = 0.6
T_MAX = MASS * G / (4 * HOVER)  # per motor [N]
MAG_NED = (0.21, 0.01, 0.42)  # gauss


def closed(m):
    """True once the flight stack closed the connection."""
    if m.port is None:
        return True
    try:
        return m.port.recv(1, socket.MSG_PEEK) == b""
    except BlockingIOError:
        return False
    except OSError:
        return True


def fail(why):
    print(json.dumps({"ok": False, "why": why}))
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("port", type=int)
    ap.add_argument("steps", type=int)
    ap.add_argument("--rate", type=int, default=800)
    ap.add_argument("--gps-every", type=int, default=80)
    ap.add_argument("--baro-every", type=int, default=16)
    ap.add_argument("--mag-every", type=int, default=8)
    ap.add_argument("--close-after", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()

    m = mavutil.mavlink_connection(
        f"tcpin:127.0.0.1:{a.port}", source_system=1, source_component=51, dialect="common"
    )
    print("listening", flush=True, file=sys.stderr)
    first = m.recv_match(blocking=True, timeout=a.timeout)
    if first is None:
        fail("the flight stack never spoke")

    dt_us = 1_000_000 // a.rate
    z, vz = 0.0, 0.0  # NED, m and m/s
    armed_frames = 0
    answers = 0
    max_alt = 0.0
    heartbeats = 0
    for k in range(a.steps):
        if a.close_after and k == a.close_after:
            m.close()
            print(json.dumps({"ok": True, "closed_at": k}))
            return
        t = k * dt_us
        on_ground = z >= 0.0
        lat, lon = HOME[0], HOME[1]
        alt = HOME[2] - z
        if k % a.gps_every == 0:
            m.mav.hil_gps_send(
                t, 3, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 50, 80, 0,
                0, 0, int(vz * 100), 65535, 10,
            )
        m.mav.hil_state_quaternion_send(
            t, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(lat * 1e7), int(lon * 1e7),
            int(alt * 1000), 0, 0, int(vz * 100), 0, 0, 0, 0, 0,
        )
        fields = 0x3F  # accel and gyro
        mag = (0.0, 0.0, 0.0)
        if k % a.mag_every == 0:
            fields |= 0x1C0
            mag = MAG_NED
        pressure, palt = 0.0, 0.0
        if k % a.baro_every == 0:
            fields |= 0x200 | 0x800 | 0x1000
            palt = alt
            pressure = 1013.25 * (1 - 0.0065 * alt / 288.15) ** 5.2558
        thrust_prev = getattr(main, "thrust", 0.0)
        specific_z = -G if on_ground and thrust_prev < MASS * G else -thrust_prev / MASS
        m.mav.hil_sensor_send(
            t, 0.0, 0.0, specific_z, 0.0, 0.0, 0.0, mag[0], mag[1], mag[2],
            pressure, 0.0, palt, 15.0, fields,
        )
        # Lockstep: the one answer to this HIL_SENSOR.
        give_up = time.monotonic() + a.timeout
        ended = False
        while True:
            r = m.recv_match(type=["HIL_ACTUATOR_CONTROLS", "HEARTBEAT"], blocking=True,
                             timeout=0.2)
            if r is None:
                if closed(m):
                    ended = True
                    break
                if time.monotonic() > give_up:
                    fail(f"no HIL_ACTUATOR_CONTROLS for step {k} (time_usec {t})")
                continue
            if r.get_type() == "HEARTBEAT":
                heartbeats += 1
                continue
            break
        if ended:
            # The stack stopped (its --duration): this last step goes unanswered.
            print(json.dumps({
                "ok": True, "sent": k + 1, "answers": answers, "armed_frames": armed_frames,
                "max_altitude_m": round(max_alt, 3), "heartbeats": heartbeats,
                "max_control_sum": round(getattr(main, "max_sum", 0.0), 3),
                "ended_by_stack": True,
            }))
            return
        if r.time_usec != t:
            fail(f"step {k}: answer has time_usec {r.time_usec}, the HIL_SENSOR had {t}")
        if not r.flags & mav.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP:
            fail(f"step {k}: no LOCKSTEP flag")
        if not r.mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            fail(f"step {k}: mode {r.mode} lacks CUSTOM_MODE_ENABLED")
        controls = list(r.controls)
        armed = bool(r.mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        if not armed and any(c != 0.0 for c in controls):
            fail(f"step {k}: disarmed but controls {controls[:4]}")
        if any(not (0.0 <= c <= 1.0) for c in controls):
            fail(f"step {k}: controls out of [0, 1]: {controls[:4]}")
        answers += 1
        armed_frames += armed
        max_sum = max(getattr(main, "max_sum", 0.0), sum(controls[:4]))
        main.max_sum = max_sum
        # Vertical model: thrust from the four motors, ground contact at z = 0.
        thrust = sum(controls[:4]) * T_MAX if armed else 0.0
        main.thrust = thrust
        az = G - thrust / MASS
        vz += az * dt_us * 1e-6
        z += vz * dt_us * 1e-6
        if z > 0.0:
            z, vz = 0.0, 0.0
        max_alt = max(max_alt, -z)
    # One more HIL_SENSOR is not answered once the stack stops; close cleanly.
    m.close()
    print(json.dumps({
        "ok": True, "sent": a.steps, "answers": answers, "armed_frames": armed_frames,
        "max_altitude_m": round(max_alt, 3), "heartbeats": heartbeats,
    }))


if __name__ == "__main__":
    main()
