"""A ground station written with pymavlink, for rtflight-gcs's tests.

Each sub-command talks to the vehicle on udpin:127.0.0.1:PORT (the endpoint sends there),
checks what the MAVLink protocols require, and prints ONE JSON line with what it saw; the
exit status is 0 only if every check passed (failures are listed under "errors").

  params PORT           list, set a live gain, refuse a boot-time one and a stranger's set
                        (PORT may be serial:PATH:BAUD instead of a UDP port)
  duplicate PORT        a retried arm (confirmation 1) is answered, not executed again
  signing PORT KEYHEX   unsigned frames are ignored, signed ones answered
  numbers PORT          command -> ACK latency, telemetry rates, 100-item upload time
  vocabulary PORT       a mission with a speed change, a DO_JUMP loop, a yaw, a delay and a
                        camera item: stored and downloaded as uploaded, bad ones refused by
                        parameter, flown with PX4's progress (the jump never current, the
                        loop's items reached twice)
  commands PORT         pause/continue, a reposition (COMMAND_INT, change-mode flag), a hold's
                        point moved, a speed change, bad parameters and a stranger refused
  kill PORT             in flight: an unforced disarm is DENIED, a stranger's forced one
                        (MAVSDK's `kill`) DENIED, the accepted sender's stops the motors
  offboard PORT         600 fuzzed setpoints not flown (disarmed); the switch refused
                        without a stream, bad frames and limits refused by name; a 10 Hz
                        stream, the switch, a climb with NaN setpoints among good ones, a
                        GLOBAL_INT setpoint flown to; land
  fence PORT            fence and rally uploads and downloads; bad items refused by number and
                        result, the fence kept; a mission leaving the fence refused; a
                        stranger's fence denied; MISSION_CLEAR_ALL of every type; then with
                        GF_MAX_VER_DIST 20 and GF_ACTION land (the test's config) a takeoff
                        to 30 m stopped short of 20 m and landed
  failure PORT          MAV_CMD_INJECT_FAILURE (PX4's units and types): denied while
                        SYS_FAILURE_EN is 0, and to a stranger; with it set to 1, in flight,
                        GPS off takes the fix away and GPS ok gives it back; garbage on gyro 1
                        (param3) of three keeps the vehicle level and aloft, a gyro 4 is
                        denied; a motor unit is unsupported, a type 9 denied; land
  mission PORT [--kill-gcs-at SEQ --gcs-pid-file F]
                        refused uploads leave the old mission; download equals upload; the
                        vehicle flies the mission; random frames on the link; the endpoint
                        killed mid-mission comes back
"""

import json
import math
import os
import random
import struct
import sys
import threading
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
HOME = (47.397742, 8.545594)
GCS_SYSID = 255
errors = []
out = {}


def check(ok, what):
    if not ok:
        errors.append(what)
    return ok


def connect(port, sysid=GCS_SYSID, signing_key=None):
    """The vehicle on udpin:127.0.0.1:PORT, or on serial:PATH:BAUD."""
    if isinstance(port, str) and port.startswith("serial:"):
        path, baud = port[len("serial:"):].rsplit(":", 1)
        m = mavutil.mavlink_connection(
            path, baud=int(baud), source_system=sysid, source_component=190, dialect="common"
        )
    else:
        m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=sysid, source_component=190, dialect="common"
        )
    if signing_key is not None:
        m.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
    hb = wait(m, "HEARTBEAT", 20, lambda h: h.get_srcComponent() == 1)
    if not check(hb is not None, "no HEARTBEAT from component 1"):
        finish()
    m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    out["heartbeat"] = {
        "system": hb.get_srcSystem(),
        "component": hb.get_srcComponent(),
        "type": hb.type,
        "autopilot": hb.autopilot,
        "custom_mode": hb.custom_mode,
    }
    check(hb.type == mav.MAV_TYPE_QUADROTOR, "HEARTBEAT type is not QUADROTOR")
    return m


def wait(m, types, timeout, cond=lambda _: True):
    deadline = time.time() + timeout
    while time.time() < deadline:
        msg = m.recv_match(type=types, blocking=True, timeout=max(0.01, deadline - time.time()))
        if msg is not None and cond(msg):
            return msg
    return None


def finish():
    out["errors"] = errors
    print(json.dumps(out))
    sys.exit(1 if errors else 0)


def command(m, cmd, params, confirmation=0, timeout=3):
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, confirmation, *p)
    return wait(m, "COMMAND_ACK", timeout, lambda a: a.command == cmd)


def arm(m, force=False, timeout=30):
    deadline = time.time() + timeout
    while time.time() < deadline:
        a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 21196 if force else 0])
        if a is not None and a.result == mav.MAV_RESULT_ACCEPTED:
            return True
        time.sleep(0.5)
    return False


def armed(m, timeout=3):
    hb = wait(m, "HEARTBEAT", timeout, lambda h: h.get_srcComponent() == 1)
    return hb is not None and bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def item(seq, cmd, lat=0.0, lon=0.0, alt=0.0, p1=0.0, p2=0.0, p4=float("nan"), frame=None):
    if frame is None:
        frame = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return (frame, cmd, p1, p2, 0.0, p4, int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt))


REACHED = []
TEXTS = []


def note(msg):
    """Keeps the events an exchange would otherwise swallow."""
    if msg.get_type() == "MISSION_ITEM_REACHED" and msg.seq not in REACHED:
        REACHED.append(msg.seq)
    elif msg.get_type() == "STATUSTEXT":
        TEXTS.append(msg.text)


def upload(m, items, timeout=5, mission_type=mav.MAV_MISSION_TYPE_MISSION):
    """Uploads `items` as `mission_type`; returns the MISSION_ACK type (None on timeout)."""
    m.mav.mission_count_send(1, 1, len(items), mission_type)
    deadline = time.time() + timeout
    while time.time() < deadline:
        r = m.recv_match(blocking=True, timeout=1)
        if r is None:
            continue
        note(r)
        if r.get_type() not in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            continue
        if r.get_type() == "MISSION_ACK":
            return r.type
        if r.mission_type != mission_type:
            errors.append(f"a {r.get_type()} of type {r.mission_type} in a type {mission_type} upload")
            return None
        f, c, p1, p2, p3, p4, x, y, z = items[r.seq]
        m.mav.mission_item_int_send(1, 1, r.seq, f, c, 0, 1, p1, p2, p3, p4, x, y, z, mission_type)
    return None


def download(m, timeout=5, mission_type=mav.MAV_MISSION_TYPE_MISSION):
    m.mav.mission_request_list_send(1, 1, mission_type)
    c = wait(m, "MISSION_COUNT", timeout, lambda c: c.mission_type == mission_type)
    if c is None:
        return None
    items = []
    for seq in range(c.count):
        m.mav.mission_request_int_send(1, 1, seq, mission_type)
        it = wait(m, "MISSION_ITEM_INT", 2, lambda i, s=seq: i.seq == s and i.mission_type == mission_type)
        if it is None:
            return None
        items.append((it.frame, it.command, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z))
    if c.count:
        m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
    return items


def same_items(a, b):
    def norm(t):
        return tuple("nan" if isinstance(v, float) and v != v else v for v in t)

    return a is not None and b is not None and [norm(x) for x in a] == [norm(x) for x in b]


def param_value(m, name, timeout=3):
    return wait(m, "PARAM_VALUE", timeout, lambda p: p.param_id == name)


def cmd_params(port):
    m = connect(port)
    t0 = time.time()
    m.mav.param_request_list_send(1, 1)
    seen = {}
    count = None
    while time.time() - t0 < 10:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is None:
            continue
        seen[p.param_index] = p
        count = p.param_count
        if len(seen) >= count:
            break
    out["param_count"] = count
    out["param_list_s"] = time.time() - t0
    check(count is not None and len(seen) == count, f"listed {len(seen)} of {count} parameters")
    names = {p.param_id for p in seen.values()}
    check("MPC_XY_P" in names and "MC_ROLLRATE_P" in names, "PX4-named gains not listed")
    # Read by name.
    m.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
    before = param_value(m, "MPC_XY_P")
    check(before is not None, "no PARAM_VALUE for a read by name")
    old = before.param_value if before else 0.95
    new = round(old + 0.15, 3)
    t0 = time.time()
    m.mav.param_set_send(1, 1, b"MPC_XY_P", new, mav.MAV_PARAM_TYPE_REAL32)
    echo = param_value(m, "MPC_XY_P", 5)
    out["param_set_echo_s"] = time.time() - t0
    check(echo is not None and abs(echo.param_value - new) < 1e-6, f"live set not echoed: {echo}")
    m.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
    again = param_value(m, "MPC_XY_P")
    check(again is not None and abs(again.param_value - new) < 1e-6, "read-back differs")
    out["MPC_XY_P"] = [old, new]
    # A parameter that cannot change in flight: refused with a STATUSTEXT, unchanged.
    m.mav.param_request_read_send(1, 1, b"MPC_TILTMAX_AIR", -1)
    vmax = param_value(m, "MPC_TILTMAX_AIR")
    m.mav.param_set_send(1, 1, b"MPC_TILTMAX_AIR", 30.0, mav.MAV_PARAM_TYPE_REAL32)
    text = wait(m, "STATUSTEXT", 3, lambda t: "MPC_TILTMAX_AIR" in t.text)
    echo = param_value(m, "MPC_TILTMAX_AIR")
    check(text is not None, "no STATUSTEXT for a refused set")
    check(
        echo is not None and vmax is not None and echo.param_value == vmax.param_value,
        "refused parameter changed",
    )
    out["refused_text"] = text.text if text else None
    # A stranger (system 42) may read but not set.
    m.mav.srcSystem = 42
    m.mav.param_set_send(1, 1, b"MPC_XY_P", 2.0, mav.MAV_PARAM_TYPE_REAL32)
    text = wait(m, "STATUSTEXT", 3, lambda t: "not an accepted GCS" in t.text)
    check(text is not None, "a stranger's set was not refused with a STATUSTEXT")
    m.mav.srcSystem = GCS_SYSID
    m.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
    again = param_value(m, "MPC_XY_P")
    check(again is not None and abs(again.param_value - new) < 1e-6, "a stranger changed MPC_XY_P")
    finish()


def cmd_duplicate(port):
    m = connect(port)
    check(arm(m), "could not arm")
    out["armed_after_arm"] = armed(m)
    a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [0])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"disarm not accepted: {a}")
    time.sleep(0.3)
    check(not armed(m), "still armed after disarm")
    # A late retry of the arm that was already answered: the answer again, no second arming.
    a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0], confirmation=1)
    out["retry_ack"] = a.result if a else None
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, "retry not answered with its result")
    time.sleep(1.0)
    out["armed_after_retry"] = armed(m)
    check(not out["armed_after_retry"], "the retried arm was executed again")
    # An unknown command: exactly one ACK, UNSUPPORTED.
    m.mav.command_long_send(1, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 1, 1500, 0, 0, 0, 0, 0)
    acks = []
    t_end = time.time() + 1.5
    while time.time() < t_end:
        x = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if x is not None and x.command == mav.MAV_CMD_DO_SET_SERVO:
            acks.append(x.result)
    out["unsupported_acks"] = acks
    check(acks == [mav.MAV_RESULT_UNSUPPORTED], f"unknown command acks: {acks}")
    finish()


def cmd_signing(port, key_hex):
    key = bytes.fromhex(key_hex)
    # Unsigned: the vehicle sends signed frames; pymavlink without signing still decodes
    # them, but our requests must be ignored.
    m = connect(port)
    m.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
    unsigned_answer = param_value(m, "MPC_XY_P", 2)
    out["unsigned_answered"] = unsigned_answer is not None
    check(unsigned_answer is None, "an unsigned request was answered")
    m.close()
    s = connect(port, signing_key=key)
    s.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
    signed_answer = param_value(s, "MPC_XY_P", 3)
    out["signed_answered"] = signed_answer is not None
    check(signed_answer is not None, "a signed request was not answered")
    a = command(s, mav.MAV_CMD_REQUEST_MESSAGE, [148])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, "signed command not accepted")
    finish()


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else None


def cmd_numbers(port):
    m = connect(port)
    # Telemetry rates over 5 s.
    counts = {}
    t0 = time.time()
    while time.time() - t0 < 5:
        msg = m.recv_match(blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcComponent() == 1:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    out["rates_hz"] = {k: round(v / 5.0, 2) for k, v in sorted(counts.items())}
    for needed in [
        "HEARTBEAT", "SYS_STATUS", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED", "GPS_RAW_INT", "EXTENDED_SYS_STATE", "VFR_HUD", "MISSION_CURRENT",
    ]:
        check(needed in counts, f"{needed} not streamed")
    # SET_MESSAGE_INTERVAL: ATTITUDE_QUATERNION at 50 Hz.
    a = command(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL, [31, 20000])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, "SET_MESSAGE_INTERVAL refused")
    n = 0
    t0 = time.time()
    while time.time() - t0 < 3:
        x = m.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=0.5)
        n += x is not None
    out["attitude_quaternion_after_interval_hz"] = round(n / 3.0, 1)
    check(n / 3.0 > 35, f"ATTITUDE_QUATERNION at {n / 3.0} Hz after asking for 50")
    # Command -> ACK latency: REQUEST_MESSAGE (answered by the endpoint) and an arm refusal or
    # acceptance (answered by the commander), 50 each.
    lat = []
    for _ in range(50):
        t = time.time()
        a = command(m, mav.MAV_CMD_REQUEST_MESSAGE, [148])
        if a is not None:
            lat.append((time.time() - t) * 1e3)
    out["request_message_ack_ms"] = {"p50": percentile(lat, 0.5), "p99": percentile(lat, 0.99), "n": len(lat)}
    lat = []
    for _ in range(20):
        t = time.time()
        a = command(m, mav.MAV_CMD_NAV_LAND, [])
        if a is not None:
            lat.append((time.time() - t) * 1e3)
    out["commander_ack_ms"] = {"p50": percentile(lat, 0.5), "p99": percentile(lat, 0.99), "n": len(lat)}
    # 100-item upload.
    items = [item(0, mav.MAV_CMD_NAV_TAKEOFF, alt=5)]
    for i in range(1, 99):
        items.append(item(i, mav.MAV_CMD_NAV_WAYPOINT, HOME[0] + 0.00001 * i, HOME[1], 5))
    items.append(item(99, mav.MAV_CMD_NAV_LAND))
    t = time.time()
    r = upload(m, items, timeout=30)
    out["upload_100_s"] = time.time() - t
    check(r == mav.MAV_MISSION_ACCEPTED, f"100-item upload: {r}")
    t = time.time()
    back = download(m, timeout=10)
    out["download_100_s"] = time.time() - t
    check(same_items(back, items), "100-item download differs")
    # Parameter list.
    t = time.time()
    m.mav.param_request_list_send(1, 1)
    got = set()
    count = None
    while time.time() - t < 10:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is None:
            continue
        got.add(p.param_index)
        count = p.param_count
        if len(got) >= count:
            break
    out["param_list_s"] = time.time() - t
    out["param_count"] = count
    finish()


def blast(m, n=2000, seed=7):
    """Random traffic on the link: datagrams of random bytes, and MAVLink 2 frames of random
    known message ids with random payloads and valid CRCs (so they reach the decoder and,
    when they decode, the endpoint's handlers)."""
    rnd = random.Random(seed)
    classes = list(mavutil.mavlink.mavlink_map.values())
    for i in range(n):
        if i % 3 == 0:
            m.write(bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 280))))
        else:
            cls = rnd.choice(classes)
            payload = bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 255)))
            seq = rnd.randint(0, 255)
            hdr = struct.pack(
                "<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, GCS_SYSID, 190,
                cls.id & 0xFFFF, cls.id >> 16,
            )
            crc = mavutil.mavlink.x25crc(hdr[1:] + payload)
            crc.accumulate(bytes([cls.crc_extra]))
            m.write(hdr + payload + struct.pack("<H", crc.crc))
        if i % 50 == 0:
            time.sleep(0.01)
    return n


def refused_uploads(m, good):
    """Broken uploads, each refused with its result, the flying mission unchanged."""
    # Unsupported item (DO_SET_SERVO at index 1: no servo here): refused with UNSUPPORTED,
    # the item named.
    bad = [good[0], (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_SERVO, 9, 1500, 0, 0, 0, 0, 0.0), good[3]]
    del TEXTS[:]
    r = upload(m, bad)
    out["unsupported_upload"] = r
    check(r == mav.MAV_MISSION_UNSUPPORTED, f"unsupported item: {r}")
    text = wait(m, "STATUSTEXT", 2, lambda t: "Mission refused" in t.text)
    texts = TEXTS + ([text.text] if text else [])
    refusal = next((t for t in texts if "Mission refused" in t), None)
    out["refusal_text"] = refusal
    check(refusal is not None and "item 1" in refusal, f"refusal text names no item: {texts}")
    # Malformed: a land that is not last, and a latitude out of range.
    r = upload(m, [good[0], good[3], good[1]])
    out["land_not_last_upload"] = r
    check(r not in (None, mav.MAV_MISSION_ACCEPTED), "land-not-last accepted")
    r = upload(m, [good[0], item(1, mav.MAV_CMD_NAV_WAYPOINT, 123.0, HOME[1], 5), good[3]])
    out["bad_latitude_upload"] = r
    check(r == mav.MAV_MISSION_INVALID_PARAM5_X, f"bad latitude: {r}")
    back = download(m)
    check(same_items(back, good), f"the mission changed after refused uploads: {back}")


def cmd_mission(port, kill_at=None, pid_file=None):
    m = connect(port)
    good = [
        item(0, mav.MAV_CMD_NAV_TAKEOFF, alt=5),
        item(1, mav.MAV_CMD_NAV_WAYPOINT, HOME[0] + 0.00018, HOME[1], 5, p2=1.0),
        item(2, mav.MAV_CMD_NAV_WAYPOINT, HOME[0] + 0.00018, HOME[1] + 0.00026, 5, p2=1.0),
        item(3, mav.MAV_CMD_NAV_LAND),
    ]
    r = upload(m, good)
    check(r == mav.MAV_MISSION_ACCEPTED, f"good upload: {r}")
    back = download(m)
    check(same_items(back, good), f"download differs from the upload: {back}")
    check(arm(m), "could not arm")
    a = command(m, mav.MAV_CMD_MISSION_START, [0, 0])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"mission start: {a}")
    max_alt = 0.0
    min_dist = [1e9] * len(good)
    killed = False
    refused = False
    blasted = False
    t0 = time.time()
    last_hb = time.time()
    gcs_gap = 0.0
    landed = False
    while time.time() - t0 < 150:
        msg = m.recv_match(blocking=True, timeout=0.5)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        note(msg)
        t = msg.get_type()
        if t == "HEARTBEAT":
            gcs_gap = max(gcs_gap, time.time() - last_hb)
            last_hb = time.time()
            if len(REACHED) >= len(good) and not (msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
                landed = True
                break
        elif t == "MISSION_ITEM_REACHED":
            # In flight, after the takeoff: broken uploads are refused and the mission flies on.
            if not refused and msg.seq >= 0:
                refused = True
                refused_uploads(m, good)
            if not blasted and msg.seq >= 1:
                blasted = True
                out["random_frames_sent"] = blast(m)
                m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if kill_at is not None and not killed and msg.seq >= kill_at and pid_file:
                with open(pid_file) as f:
                    pid = int(f.read().strip())
                os.kill(pid, 9)
                killed = True
                out["killed_gcs_pid"] = pid
                last_hb = time.time()
        elif t == "GLOBAL_POSITION_INT":
            max_alt = max(max_alt, msg.relative_alt / 1000.0)
            lat, lon = msg.lat * 1e-7, msg.lon * 1e-7
            for i, it in enumerate(good):
                if it[1] == mav.MAV_CMD_NAV_WAYPOINT:
                    dn = (lat - it[6] * 1e-7) * 111_320.0
                    de = (lon - it[7] * 1e-7) * 111_320.0 * 0.6769
                    min_dist[i] = min(min_dist[i], (dn * dn + de * de) ** 0.5)
    out["reached"] = REACHED
    out["max_rel_alt_m"] = max_alt
    out["waypoint_min_dist_m"] = [round(d, 2) for i, d in enumerate(min_dist) if good[i][1] == mav.MAV_CMD_NAV_WAYPOINT]
    out["longest_heartbeat_gap_s"] = round(gcs_gap, 2)
    out["landed_disarmed"] = landed
    check(refused, "no upload was tried in flight")
    check(sorted(REACHED) == list(range(len(good))), f"items reached: {REACHED}")
    check(all(d < 2.5 for d in out["waypoint_min_dist_m"]), "a waypoint was not flown to")
    check(4.0 < max_alt < 7.0, f"max altitude {max_alt}")
    check(landed, "did not land and disarm")
    if kill_at is not None:
        check(killed, "the endpoint was not killed")
    finish()


def bare(cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0, z=0.0):
    """An item without a position (MISSION frame)."""
    return (mav.MAV_FRAME_MISSION, cmd, p1, p2, p3, p4, 0, 0, z)


def offset(north, east):
    """HOME moved by north/east metres [deg]."""
    return HOME[0] + north / 111_320.0, HOME[1] + east / (111_320.0 * 0.6769)


def cmd_vocabulary(port):
    m = connect(port)
    a, b = offset(15, 0), offset(15, 10)
    good = [
        item(0, mav.MAV_CMD_NAV_TAKEOFF, alt=5),
        bare(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 3, -1, 0),
        item(2, mav.MAV_CMD_NAV_WAYPOINT, a[0], a[1], 5, p2=1.0),
        item(3, mav.MAV_CMD_NAV_WAYPOINT, b[0], b[1], 5, p2=1.0),
        bare(mav.MAV_CMD_DO_JUMP, 2, 1),
        bare(mav.MAV_CMD_CONDITION_YAW, 90, 20, 1, 0),
        bare(mav.MAV_CMD_NAV_DELAY, 2, -1, -1, -1),
        bare(mav.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0),
        item(8, mav.MAV_CMD_NAV_LAND),
    ]
    del TEXTS[:]
    r = upload(m, good)
    check(r == mav.MAV_MISSION_ACCEPTED, f"good upload: {r}")
    # The notice is longer than one STATUSTEXT: its first chunk names the camera item.
    text = wait(m, "STATUSTEXT", 2, lambda t: "camera/gimbal" in t.text)
    out["payload_text"] = text.text if text else [t for t in TEXTS]
    check(text is not None or any("camera/gimbal" in t for t in TEXTS),
          f"no word that the camera item is not acted on: {TEXTS}")
    back = download(m)
    check(same_items(back, good), f"download differs from the upload: {back}")
    # Bad items, each refused by its parameter; the stored mission stays.
    refusals = {
        "jump to itself": ([good[0], bare(mav.MAV_CMD_DO_JUMP, 1, 1)], mav.MAV_MISSION_INVALID_PARAM1),
        "jump past the end": ([good[0], bare(mav.MAV_CMD_DO_JUMP, 9, 1)], mav.MAV_MISSION_INVALID_PARAM1),
        "negative repeat": ([good[0], bare(mav.MAV_CMD_DO_JUMP, 0, -1)], mav.MAV_MISSION_INVALID_PARAM2),
        "NaN delay": ([good[0], bare(mav.MAV_CMD_NAV_DELAY, float("nan"))], mav.MAV_MISSION_INVALID_PARAM1),
        "yaw flag 2": ([good[0], bare(mav.MAV_CMD_CONDITION_YAW, 10, 0, 0, 2)], mav.MAV_MISSION_INVALID_PARAM4),
        "NaN speed": ([good[0], bare(mav.MAV_CMD_DO_CHANGE_SPEED, 1, float("nan"))], mav.MAV_MISSION_INVALID_PARAM2),
        "servo": ([good[0], bare(mav.MAV_CMD_DO_SET_SERVO, 9, 1500)], mav.MAV_MISSION_UNSUPPORTED),
    }
    got = {}
    for name, (items, expected) in refusals.items():
        r = upload(m, items)
        got[name] = r
        check(r == expected, f"{name}: {r}, expected {expected}")
    out["refusals"] = got
    back = download(m)
    check(same_items(back, good), f"the mission changed after refused uploads: {back}")
    check(arm(m), "could not arm")
    ack = command(m, mav.MAV_CMD_MISSION_START, [0, 0])
    check(ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, f"mission start: {ack}")
    currents, reached = [], []
    yaw_at_delay = None
    t0 = time.time()
    landed = False
    while time.time() - t0 < 150:
        msg = m.recv_match(blocking=True, timeout=0.5)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        t = msg.get_type()
        if t == "MISSION_CURRENT" and (not currents or currents[-1] != msg.seq):
            currents.append(msg.seq)
        elif t == "MISSION_ITEM_REACHED":
            reached.append(msg.seq)
        elif (t == "GLOBAL_POSITION_INT" and currents and currents[-1] == 6
              and yaw_at_delay is None and msg.hdg != 65535):
            yaw_at_delay = math.radians(msg.hdg / 100.0)
        elif t == "HEARTBEAT" and 8 in reached and not (msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
            landed = True
            break
    out["currents"] = currents
    out["reached"] = reached
    out["yaw_at_delay_deg"] = None if yaw_at_delay is None else round(yaw_at_delay * 57.2958, 1)
    # PX4: the jump (4) is never current, the loop's items (2, 3) are reached twice, in order.
    check(4 not in currents, f"the jump was current: {currents}")
    check(reached == [0, 1, 2, 3, 2, 3, 5, 6, 7, 8], f"items reached: {reached}")
    check(yaw_at_delay is not None and abs(yaw_at_delay * 57.2958 - 90) < 12,
          f"not facing east at the delay: {out['yaw_at_delay_deg']}")
    check(landed, "did not land and disarm")
    finish()


def heartbeat_mode(m, timeout=3):
    """(armed, PX4 sub mode) of the next vehicle HEARTBEAT."""
    hb = wait(m, "HEARTBEAT", timeout, lambda h: h.get_srcComponent() == 1)
    if hb is None:
        return None
    return bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED), (hb.custom_mode >> 24) & 0xFF


def wait_mode(m, sub, timeout=5):
    deadline = time.time() + timeout
    while time.time() < deadline:
        hm = heartbeat_mode(m, 2)
        if hm is not None and hm[1] == sub:
            return True
    return False


def position(m, timeout=3):
    p = wait(m, "GLOBAL_POSITION_INT", timeout)
    return None if p is None else (p.lat * 1e-7, p.lon * 1e-7, p.relative_alt / 1000.0)


def distance_m(p, lat, lon):
    dn = (p[0] - lat) * 111_320.0
    de = (p[1] - lon) * 111_320.0 * 0.6769
    return (dn * dn + de * de) ** 0.5


def cmd_commands(port):
    loiter, mission_mode = 3, 4  # PX4 AUTO sub modes
    m = connect(port)
    far = offset(60, 0)
    good = [
        item(0, mav.MAV_CMD_NAV_TAKEOFF, alt=5),
        item(1, mav.MAV_CMD_NAV_WAYPOINT, far[0], far[1], 5, p2=1.0),
        item(2, mav.MAV_CMD_NAV_LAND),
    ]
    check(upload(m, good) == mav.MAV_MISSION_ACCEPTED, "upload")
    # On the ground a reposition is refused.
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 1, 0, float("nan"), int(far[0] * 1e7), int(far[1] * 1e7), 5)
    a = wait(m, "COMMAND_ACK", 3, lambda a: a.command == mav.MAV_CMD_DO_REPOSITION)
    out["ground_reposition"] = None if a is None else a.result
    check(a is not None and a.result != mav.MAV_RESULT_ACCEPTED, f"reposition on the ground: {a}")
    check(arm(m), "could not arm")
    a = command(m, mav.MAV_CMD_MISSION_START, [0, 0])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"mission start: {a}")
    check(wait(m, "MISSION_ITEM_REACHED", 40, lambda r: r.seq == 0) is not None, "no takeoff")
    time.sleep(2.0)
    # Pause: hold where it is; continue: the mission flies on.
    a = command(m, mav.MAV_CMD_DO_PAUSE_CONTINUE, [0])
    out["pause"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"pause: {a}")
    check(wait_mode(m, loiter), "pause did not hold")
    p0 = position(m)
    time.sleep(3.0)
    p1 = position(m)
    out["drift_while_paused_m"] = round(distance_m(p1, p0[0], p0[1]), 2) if p0 and p1 else None
    check(out["drift_while_paused_m"] is not None and out["drift_while_paused_m"] < 3.0,
          f"moved while paused: {out['drift_while_paused_m']}")
    a = command(m, mav.MAV_CMD_DO_PAUSE_CONTINUE, [1])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"continue: {a}")
    check(wait_mode(m, mission_mode), "continue did not resume the mission")
    a = command(m, mav.MAV_CMD_DO_PAUSE_CONTINUE, [5])
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"pause 5: {a}")
    # A speed change with a NaN speed is refused by parameter; a real one accepted.
    a = command(m, mav.MAV_CMD_DO_CHANGE_SPEED, [1, float("nan"), -1])
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"NaN speed: {a}")
    a = command(m, mav.MAV_CMD_DO_CHANGE_SPEED, [1, 2.0, -1])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"speed 2: {a}")
    # A stranger (system 7, not an accepted ground station) cannot move the vehicle.
    target = offset(10, 15)
    m.mav.srcSystem = 7
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 1, 0, float("nan"), int(target[0] * 1e7), int(target[1] * 1e7), 8)
    a = wait(m, "COMMAND_ACK", 3, lambda a: a.command == mav.MAV_CMD_DO_REPOSITION)
    m.mav.srcSystem = GCS_SYSID
    out["stranger_reposition"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"a stranger's reposition: {a}")
    check(wait_mode(m, mission_mode, 2), "a stranger's reposition changed the mode")
    # Go to location (QGC, MAVSDK's goto_location): COMMAND_INT, change-mode flag, relative
    # altitude 8 m.
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 1, 0, float("nan"), int(target[0] * 1e7), int(target[1] * 1e7), 8)
    a = wait(m, "COMMAND_ACK", 3, lambda a: a.command == mav.MAV_CMD_DO_REPOSITION)
    out["reposition"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"reposition: {a}")
    check(wait_mode(m, loiter), "reposition did not hold")
    arrived = None
    deadline = time.time() + 40
    while time.time() < deadline:
        p = position(m)
        if p and distance_m(p, *target) < 1.5 and abs(p[2] - 8.0) < 0.8:
            arrived = p
            break
    out["reposition_arrived"] = arrived is not None
    out["reposition_target"] = [round(target[0], 7), round(target[1], 7), 8.0]
    out["position_after_reposition"] = p and [round(p[0], 7), round(p[1], 7), round(p[2], 2)]
    check(arrived is not None, "did not reach the reposition point")
    # Without the flag, in Hold: the point moves.
    nudge = offset(10, 5)
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 0, 0, float("nan"), int(nudge[0] * 1e7), int(nudge[1] * 1e7), 8)
    a = wait(m, "COMMAND_ACK", 3, lambda a: a.command == mav.MAV_CMD_DO_REPOSITION)
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"nudge: {a}")
    moved = None
    deadline = time.time() + 30
    while time.time() < deadline:
        p = position(m)
        if p and distance_m(p, *nudge) < 1.5:
            moved = p
            break
    check(moved is not None, "the hold's point did not move")
    a = command(m, mav.MAV_CMD_NAV_LAND, [])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"land: {a}")
    landed = False
    deadline = time.time() + 40
    while time.time() < deadline:
        hm = heartbeat_mode(m, 2)
        if hm is not None and not hm[0]:
            landed = True
            break
    check(landed, "did not land and disarm")
    finish()


def cmd_kill(port):
    """SAFETY-CRITICAL: MAV_CMD_COMPONENT_ARM_DISARM with the force code in flight, each path."""
    m = connect(port)
    check(arm(m), "could not arm")
    a = command(m, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), float("nan"), float("nan"),
                                             float("nan")])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"takeoff: {a}")
    up = None
    deadline = time.time() + 30
    while time.time() < deadline:
        p = position(m)
        if p and p[2] > 2.0:
            up = p
            break
    check(up is not None, "did not climb")
    if up is None:
        finish()
    # Unforced: refused in the air.
    a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [0, 0])
    out["unforced"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"unforced disarm in flight: {a}")
    check(armed(m), "an unforced disarm disarmed in flight")
    # A stranger's kill: denied, nothing changes.
    m.mav.srcSystem = 7
    a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [0, 21196])
    m.mav.srcSystem = GCS_SYSID
    out["stranger_kill"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"a stranger's kill: {a}")
    check(armed(m), "a stranger's kill disarmed the vehicle")
    # The accepted sender's kill: the motors stop in the air.
    before = position(m)
    out["rel_alt_before_kill_m"] = None if before is None else round(before[2], 2)
    check(before is not None and before[2] > 1.0, f"not in the air before the kill: {before}")
    t_kill = time.time()
    a = command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, [0, 21196])
    out["kill"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"kill: {a}")
    disarmed_after = None
    deadline = time.time() + 3
    while time.time() < deadline:
        hb = wait(m, "HEARTBEAT", 1, lambda h: h.get_srcComponent() == 1)
        if hb is not None and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
            disarmed_after = time.time() - t_kill
            break
    out["disarmed_after_s"] = None if disarmed_after is None else round(disarmed_after, 2)
    check(disarmed_after is not None, "the kill did not disarm")
    finish()


def main_mode(m, timeout=3):
    """(armed, PX4 main mode, sub mode) of the next vehicle HEARTBEAT."""
    hb = wait(m, "HEARTBEAT", timeout, lambda h: h.get_srcComponent() == 1)
    if hb is None:
        return None
    armed_now = bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    return armed_now, (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF


def statustexts(m, seconds):
    """The STATUSTEXT lines (chunks joined by id) heard within SECONDS."""
    chunks, deadline = {}, time.time() + seconds
    while time.time() < deadline:
        t = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
        if t is not None:
            chunks.setdefault(getattr(t, "id", 0) or id(t), []).append(t.text)
    return ["".join(c) for c in chunks.values()]


POSITION_YAW_MASK = 8 | 16 | 32 | 64 | 128 | 256 | 2048
VELOCITY_YAW_MASK = 1 | 2 | 4 | 64 | 128 | 256 | 2048


def local_target(m, x, y, z, vx=0.0, vy=0.0, vz=0.0, mask=POSITION_YAW_MASK, frame=None):
    frame = mav.MAV_FRAME_LOCAL_NED if frame is None else frame
    m.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, x, y, z, vx, vy, vz,
                                             0.0, 0.0, 0.0, 0.0, 0.0)


def fuzz_setpoints(m, n, seed):
    """N random SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT / SET_ATTITUDE_TARGET: random
    masks, frames and fields (NaN, infinities, huge values, random bits among plausible ones)."""
    import random
    rnd = random.Random(seed)
    specials = [float("nan"), float("inf"), float("-inf"), 1e30, -1e30, 0.0, 12.01, -3.0]

    def value():
        r = rnd.random()
        if r < 0.1:
            return rnd.choice(specials)
        if r < 0.2:
            return struct.unpack("<f", struct.pack("<I", rnd.getrandbits(32)))[0]
        return rnd.uniform(-5.0, 5.0)

    frames = [mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_NED, mav.MAV_FRAME_LOCAL_OFFSET_NED,
              mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 21]
    for _ in range(n):
        kind = rnd.randrange(3)
        mask = rnd.getrandbits(12)
        if kind == 0:
            m.mav.set_position_target_local_ned_send(
                0, 1, 1, rnd.choice(frames), mask, *[value() for _ in range(11)])
        elif kind == 1:
            m.mav.set_position_target_global_int_send(
                0, 1, 1, rnd.choice(frames), mask, 473977420 + rnd.randrange(-900, 900),
                85455940 + rnd.randrange(-900, 900), *[value() for _ in range(9)])
        else:
            m.mav.set_attitude_target_send(
                0, 1, 1, rnd.getrandbits(8), [value() for _ in range(4)], value(), value(),
                value(), value(), [value() for _ in range(3)])
        time.sleep(0.004)


def cmd_offboard(port):
    """Offboard with pymavlink: fuzzed setpoints flown by nobody outside Offboard, the switch
    refused without a stream (named), bad setpoints refused by name, the switch with a 10 Hz
    stream, a climb, bad setpoints among good ones ignored, and leaving by a land command."""
    offboard_main = 6
    m = connect(port)
    fuzz_setpoints(m, 600, 11)
    hm = main_mode(m)
    out["after_fuzz"] = hm
    check(hm is not None and not hm[0] and hm[1] == 4 and hm[2] == 1,
          f"fuzzed setpoints outside Offboard changed the vehicle: {hm}")
    # Armed, the vehicle waits in Ready (it disarms itself after COM_DISARM_PRFLT, 10 s).
    check(arm(m), "could not arm")
    time.sleep(0.6)
    a = command(m, mav.MAV_CMD_DO_SET_MODE, [1, offboard_main, 0])
    out["switch_without_stream"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_TEMPORARILY_REJECTED,
          f"switch without a stream: {a}")
    said = statustexts(m, 0.5)
    check(any("no offboard setpoint stream" in t for t in said), f"not said why: {said}")
    time.sleep(0.5)
    local_target(m, 0, 0, -3, frame=mav.MAV_FRAME_LOCAL_OFFSET_NED)
    said = statustexts(m, 0.6)
    check(any("refused: frame 7" in t for t in said), f"LOCAL_OFFSET_NED not refused: {said}")
    time.sleep(0.6)
    local_target(m, 0, 0, 0, vx=20.0, mask=VELOCITY_YAW_MASK)
    said = statustexts(m, 0.6)
    check(any("above the limit" in t for t in said), f"20 m/s not refused: {said}")
    # A stream at 10 Hz, then the switch.
    stop = threading.Event()
    bad_sent = [0]

    def stream():
        while not stop.is_set():
            local_target(m, 0, 0, -3)
            time.sleep(0.1)

    t = threading.Thread(target=stream, daemon=True)
    t.start()
    time.sleep(0.5)
    a = command(m, mav.MAV_CMD_DO_SET_MODE, [1, offboard_main, 0])
    out["switch"] = None if a is None else a.result
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"switch with a stream: {a}")
    hm = main_mode(m)
    check(hm is not None and hm[1] == offboard_main, f"not in Offboard: {hm}")
    up = None
    deadline = time.time() + 25
    while time.time() < deadline:
        p = position(m)
        if p and p[2] > 2.5:
            up = p
            break
        # Bad setpoints among the good ones: refused, the climb goes on.
        local_target(m, float("nan"), 0, -30)
        bad_sent[0] += 1
    out["climbed_to_m"] = None if up is None else round(up[2], 2)
    check(up is not None, "did not climb to the offboard setpoint")
    p = position(m, 3)
    check(p is not None and p[2] < 4.0, f"a refused setpoint was flown: {p}")
    # The stream goes global (SET_POSITION_TARGET_GLOBAL_INT, altitude above home): 10 m
    # north at 4 m.
    target = offset(10, 0)
    stop.set()
    t.join()
    stop.clear()

    def stream_global():
        while not stop.is_set():
            m.mav.set_position_target_global_int_send(
                0, 1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_YAW_MASK,
                int(target[0] * 1e7), int(target[1] * 1e7), 4.0, 0, 0, 0, 0, 0, 0, 0, 0)
            time.sleep(0.1)

    t = threading.Thread(target=stream_global, daemon=True)
    t.start()
    reached = None
    deadline = time.time() + 25
    while time.time() < deadline:
        p = position(m)
        if p and distance_m(p, target[0], target[1]) < 1.0 and abs(p[2] - 4.0) < 0.7:
            reached = p
            break
    out["global_reached"] = reached is not None
    check(reached is not None, f"the global setpoint was not flown to: at {position(m)}")
    # Leaving by command.
    a = command(m, mav.MAV_CMD_NAV_LAND, [])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"land: {a}")
    check(wait_mode(m, 6, 5), "not in Land after the land command")
    stop.set()
    deadline = time.time() + 40
    landed = False
    while time.time() < deadline:
        if not armed(m, 2):
            landed = True
            break
    check(landed, "did not land and disarm")
    finish()


FENCE, RALLY = mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY


def fence_square(half, cmd=5001, count=4):
    """An inclusion (5001) or exclusion (5002) square of +-half metres about home."""
    return [item(i, cmd, *offset(n, e), p1=float(count), p4=0.0)
            for i, (n, e) in enumerate(((half, -half), (half, half), (-half, half), (-half, -half)))]


def cmd_fence(port):
    m = connect(port)
    fence = fence_square(60.0) + [item(4, 5004, *offset(-30, -30), p1=8.0, p4=0.0)]
    out["fence_upload"] = upload(m, fence, mission_type=FENCE)
    check(out["fence_upload"] == mav.MAV_MISSION_ACCEPTED, f"fence upload: {out['fence_upload']}")
    check(same_items(download(m, mission_type=FENCE), fence), "the fence downloaded differs")
    rally = [item(0, 5100, *offset(20, 5), alt=0.0, p4=0.0), item(1, 5100, *offset(-15, 10), alt=3.0, p4=0.0)]
    out["rally_upload"] = upload(m, rally, mission_type=RALLY)
    check(out["rally_upload"] == mav.MAV_MISSION_ACCEPTED, f"rally upload: {out['rally_upload']}")
    check(same_items(download(m, mission_type=RALLY), rally), "the rally points downloaded differ")
    # Bad fence and rally items: each refused with its result, the item named, nothing kept.
    short = fence_square(60.0)[:3]
    local = [tuple([1] + list(fence[0][1:]))] + fence[1:4]
    bad_radius = [item(0, 5003, *offset(0, 0), p1=-5.0, p4=0.0)]
    cases = [
        ("vertex count", FENCE, short, mav.MAV_MISSION_INVALID_PARAM1, "item 1: polygon vertex count"),
        ("return point", FENCE, fence[:4] + [item(4, 5000, *offset(0, 0), p4=0.0)],
         mav.MAV_MISSION_UNSUPPORTED, "item 5: NAV_FENCE_RETURN_POINT"),
        ("local frame", FENCE, local, mav.MAV_MISSION_UNSUPPORTED_FRAME, "item 1: frame 1"),
        ("radius", FENCE, bad_radius, mav.MAV_MISSION_INVALID_PARAM1, "item 1: circle radius"),
        ("not a rally point", RALLY, [item(0, 16, *offset(1, 1), p4=0.0)],
         mav.MAV_MISSION_UNSUPPORTED, "item 1: command 16"),
    ]
    out["refused"] = {}
    for name, kind, items, result, said in cases:
        del TEXTS[:]
        got = upload(m, items, mission_type=kind)
        texts = TEXTS + statustexts(m, 0.5)
        out["refused"][name] = got
        check(got == result, f"{name}: result {got}, not {result}")
        check(any(said in t for t in texts), f"{name}: no STATUSTEXT with {said!r}: {texts}")
    for kind, n in ((FENCE, 65), (RALLY, 9)):
        m.mav.mission_count_send(1, 1, n, kind)
        a = wait(m, "MISSION_ACK", 3, lambda a, k=kind: a.mission_type == k)
        check(a is not None and a.type == mav.MAV_MISSION_NO_SPACE, f"{n} items of type {kind}: {a}")
    check(same_items(download(m, mission_type=FENCE), fence), "a refused upload changed the fence")
    check(same_items(download(m, mission_type=RALLY), rally), "a refused upload changed the rally points")
    # A mission leaving the fence: refused, the item named; one inside: accepted.
    del TEXTS[:]
    outside = [item(0, 22, *offset(0, 0), alt=5.0), item(1, 16, *offset(80, 0), alt=5.0)]
    out["outside_mission"] = upload(m, outside)
    texts = TEXTS + statustexts(m, 0.5)
    check(out["outside_mission"] == mav.MAV_MISSION_INVALID_PARAM5_X,
          f"a mission leaving the fence: {out['outside_mission']}")
    check(any("item 2 is outside the fence" in t for t in texts), f"outside mission: {texts}")
    # A stranger's fence is denied.
    m.mav.srcSystem = 77
    m.mav.mission_count_send(1, 1, 4, FENCE)
    m.mav.srcSystem = GCS_SYSID
    a = wait(m, "MISSION_ACK", 3)
    check(a is not None and a.type == mav.MAV_MISSION_DENIED and a.mission_type == FENCE,
          f"a stranger's fence: {a}")
    # MISSION_CLEAR_ALL of type ALL clears the fence and the rally points too.
    m.mav.mission_clear_all_send(1, 1, mav.MAV_MISSION_TYPE_ALL)
    a = wait(m, "MISSION_ACK", 3)
    check(a is not None and a.type == mav.MAV_MISSION_ACCEPTED, f"clear all: {a}")
    check(download(m, mission_type=FENCE) == [] and download(m, mission_type=RALLY) == [],
          "clear all left a fence or rally points")
    # GF_MAX_VER_DIST 20 with GF_ACTION land: a takeoff to 30 m stops short and lands (the
    # prediction is PX4's: a jerk-limited stop from a climb still accelerating).
    m.mav.param_request_read_send(1, 1, b"GF_ACTION", -1)
    p = param_value(m, "GF_ACTION")
    # INT32, bytewise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
    gf_action = None if p is None else struct.unpack("<i", struct.pack("<f", p.param_value))[0]
    out["GF_ACTION"] = gf_action
    check(gf_action == 5 and p.param_type == mav.MAV_PARAM_TYPE_INT32, f"GF_ACTION is {p}, not land (5)")
    if not check(arm(m), "arm"):
        finish()
    a = command(m, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), float("nan"), float("nan"), 518.0])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"takeoff: {a}")
    max_alt, landed_mode, chunks = 0.0, False, {}
    deadline = time.time() + 90
    while time.time() < deadline:
        r = m.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=1)
        if r is None:
            continue
        if r.get_type() == "GLOBAL_POSITION_INT":
            max_alt = max(max_alt, r.relative_alt / 1000.0)
        elif r.get_type() == "STATUSTEXT":
            chunks.setdefault(getattr(r, "id", 0) or id(r), []).append(r.text)
        elif r.get_srcComponent() == 1:
            sub = (r.custom_mode >> 24) & 0xFF
            landed_mode |= sub == 6
            if landed_mode and not r.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
                break
    texts = ["".join(c) for c in chunks.values()]
    out["max_alt_m"] = round(max_alt, 2)
    out["breach_texts"] = [t for t in texts if "Geofence" in t]
    check(landed_mode, "the breach did not land")
    check(not armed(m), "not disarmed after the landing")
    check(5.0 < max_alt < 20.0, f"climbed to {max_alt:.2f} m with GF_MAX_VER_DIST 20")
    check(any("Geofence breach: above GF_MAX_VER_DIST (GF_ACTION land)" in t for t in texts),
          f"no breach STATUSTEXT: {texts}")
    finish()


def inject(m, unit, kind, instance=0):
    return command(m, mav.MAV_CMD_INJECT_FAILURE, [float(unit), float(kind), float(instance)])


def fix_type(m, timeout=5, cond=lambda f: True):
    g = wait(m, "GPS_RAW_INT", timeout, lambda g: cond(g.fix_type))
    return None if g is None else g.fix_type


def cmd_failure(port):
    m = connect(port)
    GPS, OFF, OK = 4, 1, 0
    del TEXTS[:]
    a = inject(m, GPS, OFF)
    texts = statustexts(m, 0.5)
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"inject with SYS_FAILURE_EN 0: {a}")
    check(any("SYS_FAILURE_EN is 0" in t for t in texts), f"no refusal text: {texts}")
    # INT32, bytewise.
    one = struct.unpack("<f", struct.pack("<i", 1))[0]
    m.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", one, mav.MAV_PARAM_TYPE_INT32)
    p = param_value(m, "SYS_FAILURE_EN")
    value = None if p is None else struct.unpack("<i", struct.pack("<f", p.param_value))[0]
    out["SYS_FAILURE_EN"] = value
    check(value == 1, f"SYS_FAILURE_EN echoed as {p}")
    # A stranger may not inject even so.
    m.mav.srcSystem = 77
    a = inject(m, GPS, OFF)
    m.mav.srcSystem = GCS_SYSID
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"a stranger's injection: {a}")
    a = inject(m, 101, OFF)
    check(a is not None and a.result == mav.MAV_RESULT_UNSUPPORTED, f"a motor unit: {a}")
    a = inject(m, GPS, 9)
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"failure type 9: {a}")
    if not check(arm(m), "arm"):
        finish()
    a = command(m, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), float("nan"), float("nan"), 498.0])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"takeoff: {a}")
    climbed = wait(m, "GLOBAL_POSITION_INT", 30, lambda g: g.relative_alt > 5000)
    check(climbed is not None, "never climbed past 5 m")
    check(fix_type(m) == mav.GPS_FIX_TYPE_3D_FIX, "no 3-D fix before the failure")
    del TEXTS[:]
    a = inject(m, GPS, OFF)
    texts = statustexts(m, 0.3)
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"GPS off: {a}")
    check(any("Failure injected: gps off" in t for t in texts), f"no injection text: {texts}")
    out["fix_after_off"] = fix_type(m, 5, lambda f: f < mav.GPS_FIX_TYPE_3D_FIX)
    check(out["fix_after_off"] is not None, "GPS off: the fix stayed")
    time.sleep(2.0)
    a = inject(m, GPS, OK)
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"GPS ok: {a}")
    out["fix_after_ok"] = fix_type(m, 5, lambda f: f == mav.GPS_FIX_TYPE_3D_FIX)
    check(out["fix_after_ok"] is not None, "GPS ok: no fix came back")
    # param3, the instance: the first of three gyros reads garbage; the vote flies on the
    # second, level and aloft. A fourth gyro does not exist.
    GYRO, GARBAGE = 0, 3
    a = inject(m, GYRO, GARBAGE, 4)
    check(a is not None and a.result == mav.MAV_RESULT_DENIED, f"gyro 4: {a}")
    del TEXTS[:]
    a = inject(m, GYRO, GARBAGE, 1)
    texts = statustexts(m, 0.3)
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"gyro 1 garbage: {a}")
    check(any("Failure injected: gyro 1 garbage" in t for t in texts), f"no injection text: {texts}")
    worst_tilt, samples, until = 0.0, 0, time.time() + 3.0
    while time.time() < until:
        q = wait(m, "ATTITUDE_QUATERNION", 1)
        if q is not None:
            samples += 1
            # The body z axis from the vertical: acos(1 - 2 (x² + y²)).
            cos_tilt = max(-1.0, min(1.0, 1.0 - 2.0 * (q.q2 * q.q2 + q.q3 * q.q3)))
            worst_tilt = max(worst_tilt, math.degrees(math.acos(cos_tilt)))
    out["tilt_with_gyro_1_garbage_deg"] = round(worst_tilt, 2)
    check(samples >= 5, f"{samples} ATTITUDE_QUATERNION in 3 s")
    check(worst_tilt < 20.0, f"tilted {worst_tilt:.1f} deg on a garbage gyro of three")
    g = wait(m, "GLOBAL_POSITION_INT", 2)
    check(g is not None and g.relative_alt > 5000 and armed(m), f"not flying on: {g}")
    a = inject(m, GYRO, 0, 1)
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"gyro 1 ok: {a}")
    a = command(m, mav.MAV_CMD_NAV_LAND, [0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan")])
    check(a is not None and a.result == mav.MAV_RESULT_ACCEPTED, f"land: {a}")
    deadline = time.time() + 60
    while time.time() < deadline and armed(m):
        time.sleep(0.5)
    check(not armed(m), "not disarmed after the landing")
    finish()


def main():
    if len(sys.argv) < 3:
        print(__doc__)
        sys.exit(2)
    what, port = sys.argv[1], sys.argv[2]
    if not port.startswith("serial:"):
        port = int(port)
    if what == "params":
        cmd_params(port)
    elif what == "duplicate":
        cmd_duplicate(port)
    elif what == "signing":
        cmd_signing(port, sys.argv[3])
    elif what == "numbers":
        cmd_numbers(port)
    elif what == "vocabulary":
        cmd_vocabulary(port)
    elif what == "commands":
        cmd_commands(port)
    elif what == "kill":
        cmd_kill(port)
    elif what == "offboard":
        cmd_offboard(port)
    elif what == "fence":
        cmd_fence(port)
    elif what == "failure":
        cmd_failure(port)
    elif what == "mission":
        kill_at = None
        pid_file = None
        args = sys.argv[3:]
        if "--kill-gcs-at" in args:
            kill_at = int(args[args.index("--kill-gcs-at") + 1])
        if "--gcs-pid-file" in args:
            pid_file = args[args.index("--gcs-pid-file") + 1]
        cmd_mission(port, kill_at, pid_file)
    else:
        print(__doc__)
        sys.exit(2)


if __name__ == "__main__":
    main()
