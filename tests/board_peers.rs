//! The board sensor source against boards no one here wrote (pymavlink's codec,
//! `tests/peers/px4_board.py`): an ArduPilot-like board that streams SCALED_IMU and is driven by
//! RC_CHANNELS_OVERRIDE after its parameter check, and a PX4-like board that mixes garbage
//! into its stream on a serial link.
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use std::time::Duration;

/// A companion stack reading a board at `url`: a peer no one here wrote (pymavlink's codec),
/// streaming at 400 Hz; `extra` replaces more keys.
fn peer_config(tag: &str, url: &str, extra: &[(&str, &str)]) -> (String, std::path::PathBuf) {
    let mut replace = vec![
        ("profile", "\"companion\""),
        ("source", "\"board\""),
        ("[sensors.board] url", url),
        ("backend", "\"mavlink\""),
        ("physics_hz", "400"),
    ];
    replace.extend_from_slice(extra);
    unique_config(tag, &replace)
}

/// What the board source said about its stream at exit.
fn closing_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("rtflight-bridge: board "))
        .unwrap_or_else(|| panic!("no closing line:\n{stderr}"))
}

/// The count the closing line gives before `what` ("… 50 undecodable, 48 not used …").
fn count(line: &str, what: &str) -> u64 {
    line.find(what)
        .and_then(|i| line[..i].rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no {what:?} count in: {line}"))
}

#[test]
fn a_pymavlink_ardupilot_board_over_udp_streams_scaled_imu_and_is_driven_by_rc_override() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = peer_config(
        "boardpyap",
        &format!("\"udpout:127.0.0.1:{port}\""),
        &[
            ("autopilot", "\"ardupilot\""),
            ("protocol", "\"rc-override\""),
        ],
    );
    let peer = Peer::start(
        "px4_board.py",
        &[
            &format!("udpin:127.0.0.1:{port}"),
            "--autopilot",
            "ardupilot",
        ],
    );
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "22"],
    );
    let out = stack.wait(Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    for said in [
        "rtflight-bridge: the board's parameters make its outputs safe to drive",
        "the board's sensors and outputs pass every arming check",
    ] {
        assert!(
            out.stderr.contains(said),
            "{said:?} missing:\n{}",
            out.stderr
        );
    }
    // Every frame decoded, every sample used (its millisecond times always go forward).
    let line = closing_line(&out.stderr);
    assert!(line.contains(" 0 undecodable, 0 not used"), "{line}");
    assert_nothing_left(&stack);
    let v = peer.verdict(Duration::from_secs(30));
    // ArduPilot's sensor messages by id (GPS_RAW_INT, SCALED_IMU, SCALED_PRESSURE), and
    // SERVO_OUTPUT_RAW for the rc-override readback.
    assert_eq!(v["requested"], serde_json::json!([24, 26, 29, 36]), "{v}");
    for name in [
        "SERVO1_FUNCTION",
        "SERVO2_FUNCTION",
        "SERVO3_FUNCTION",
        "SERVO4_FUNCTION",
        "RC_OVERRIDE_TIME",
        "SYSID_MYGCS",
    ] {
        assert!(
            v["params_requested"]
                .as_array()
                .unwrap()
                .iter()
                .any(|r| r == name),
            "{name} never requested: {v}"
        );
    }
    assert!(v["timesync_answered"].as_u64().unwrap() >= 50, "{v}");
    assert!(v["baro_sent"].as_u64().unwrap() > 100, "{v}");
    assert!(v["servo_reports"].as_u64().unwrap() > 100, "{v}");
    // Every override came from its SYSID_MYGCS, and once the vehicle armed they drove the
    // motor channels above the disarmed 1000 µs; the last ones left the outputs disarmed.
    assert_eq!(v["overrides_ignored"], 0, "{v}");
    assert!(v["armed_controls"].as_u64().unwrap() > 100, "{v}");
    assert_eq!(
        v["final_outputs"],
        serde_json::json!([1000, 1000, 1000, 1000]),
        "{v}"
    );
}

#[test]
fn a_pymavlink_px4_board_sending_garbage_on_a_pty_still_passes_the_checks_and_arms() {
    let _heavy = heavy();
    let pty = PtyPair::new(&temp_dir("boardpygarbage"));
    let url = format!("\"serial:{}:921600\"", pty.ours.display());
    let (vehicle, config) = peer_config("boardpygarbage", &url, &[]);
    let peer = Peer::start(
        "px4_board.py",
        &[
            &format!("serial:{}:921600", pty.theirs.display()),
            "--garbage",
        ],
    );
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "22"],
    );
    let out = stack.wait(Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr
            .contains("the board's sensors and outputs pass every arming check"),
        "{}",
        out.stderr
    );
    let line = closing_line(&out.stderr).to_owned();
    let (undecodable, rejected) = (count(&line, " undecodable"), count(&line, " not used"));
    assert!(
        line.contains("(last: HIGHRES_IMU acceleration is not finite)"),
        "{line}"
    );
    assert_nothing_left(&stack);
    let v = peer.verdict(Duration::from_secs(30));
    let injected = |what: &str| v[what].as_u64().unwrap_or_else(|| panic!("{what}: {v}"));
    let bad_enum = v["garbage"]["bad_enum"].as_u64().unwrap();
    // It injected some of every kind.
    for kind in ["truncated", "bad_crc", "random", "bad_enum"] {
        assert!(v["garbage"][kind].as_u64().unwrap() >= 20, "{kind}: {v}");
    }
    // Truncated frames, bad CRCs and random bytes are skipped while the parser
    // resynchronises; a frame with a valid CRC and an undefined enum value is the
    // undecodable kind. The stack stopped reading before the peer stopped writing.
    assert!(
        undecodable >= bad_enum / 2 && undecodable <= injected("garbage_sent"),
        "{line}\n{v}"
    );
    // Every NaN sample was refused (not used), and nothing else was.
    let nan = injected("nan_sent");
    assert!(nan >= 20, "{v}");
    assert!(rejected >= nan / 2 && rejected <= nan, "{line}\n{v}");
    // The frames it sent back said armed once the vehicle armed.
    assert!(v["armed_controls"].as_u64().unwrap() > 100, "{v}");
    assert!(v["controls"].as_u64().unwrap() > 2000, "{v}");
}
