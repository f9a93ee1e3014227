//! The board sensor source (issue 25), with the real processes: the built-in plant plays an
//! autopilot board (`rtflight-plant --serve-board`), the board source in the plant's seat
//! reads its sensor stream over MAVLink, synchronises its clock, judges the arming checks and
//! sends the motor frames back on the same link; the whole loop closes over that one link.
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use std::time::Duration;

/// A companion stack whose sensors come from a board on UDP `port`, played by the plant.
fn board_config(tag: &str, autopilot: &str, protocol: &str) -> (String, std::path::PathBuf) {
    let port = free_udp_port();
    let (url, serve) = (
        format!("\"udpout:127.0.0.1:{port}\""),
        format!("\"udpin:127.0.0.1:{port}\""),
    );
    let (autopilot, protocol) = (format!("\"{autopilot}\""), format!("\"{protocol}\""));
    unique_config(
        tag,
        &[
            ("profile", "\"companion\""),
            ("source", "\"board\""),
            ("[sensors.board] url", &url),
            ("[sensors.board] serve", &serve),
            ("autopilot", &autopilot),
            ("backend", "\"mavlink\""),
            ("protocol", &protocol),
        ],
    )
}

/// Flies `config` on the board stand-in for `seconds` and checks what every board flight
/// must show; returns the run's JSON and stderr. (Long enough for the EKF too, which fuses
/// the board's GPS EKF2_REQ_GPS_H, 10 s, after its fix passed the checks: only then may the
/// vehicle arm.)
fn fly_on_board(
    vehicle: &str,
    config: &std::path::Path,
    seconds: &str,
) -> (serde_json::Value, String) {
    let mut stack = Stack::fly(
        vehicle,
        config,
        &[
            "--json",
            "--realtime",
            "--simulator",
            "board",
            "--duration",
            seconds,
        ],
    );
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    for said in [
        "rtflight-plant: playing a",
        "the board's sensors and outputs pass every arming check",
        "rtflight-bridge: board udpout:127.0.0.1:",
    ] {
        assert!(
            out.stderr.contains(said),
            "{said:?} missing:\n{}",
            out.stderr
        );
    }
    let v = json(&out);
    assert_eq!(v["duration_reached"], true, "{v}");
    assert_eq!(v["arming_refused"], serde_json::Value::Null, "{v}");
    // It took off and flew the mission's first items.
    assert!(v["waypoints_reached"].as_u64().unwrap() >= 1, "{v}");
    // The latency is measured from the board's sample time, mapped onto our clock.
    let e2e = &v["latency"]["end_to_end"]["e2e.imu_to_actuator"];
    assert!(e2e["count"].as_u64().unwrap() > 1000, "{e2e}");
    assert_nothing_left(&stack);
    (v, out.stderr)
}

/// The TIMESYNC answers the source counted, from its closing line.
fn timesync_answers(stderr: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.contains("TIMESYNC: "))
        .unwrap_or_else(|| panic!("no TIMESYNC report:\n{stderr}"));
    line.split("TIMESYNC: ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn a_px4_board_streams_highres_imu_and_flies_the_mission_on_hil_frames_over_one_link() {
    let _heavy = heavy();
    let (vehicle, config) = board_config("boardpx4", "px4", "hil");
    let (_, stderr) = fly_on_board(&vehicle, &config, "30");
    // Ten TIMESYNC requests a second, every one answered (nothing is lost on loopback).
    assert!(timesync_answers(&stderr) >= 150, "{stderr}");
}

#[test]
fn an_ardupilot_board_streams_scaled_imu_and_is_driven_by_rc_override_after_its_check() {
    let _heavy = heavy();
    let (vehicle, config) = board_config("boardap", "ardupilot", "rc-override");
    let (_, stderr) = fly_on_board(&vehicle, &config, "30");
    assert!(
        stderr.contains("rtflight-bridge: the board's parameters make its outputs safe"),
        "{stderr}"
    );
}

#[test]
fn the_board_world_needs_the_board_source_and_real_time() {
    let (vehicle, config) = unique_config("boardbad", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--simulator", "board"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr.contains("[sensors] source = \"board\""),
        "{}",
        out.stderr
    );
    let (vehicle, config) = board_config("boardlock", "px4", "hil");
    let mut stack = Stack::fly(&vehicle, &config, &["--simulator", "board"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}\n{}", out.stdout, out.stderr);
    assert!(out.stderr.contains("add --realtime"), "{}", out.stderr);
}

/// A companion stack reading a board at `url`: a peer no one here wrote (pymavlink's codec),
/// streaming at 400 Hz.
fn peer_config(tag: &str, url: &str) -> (String, std::path::PathBuf) {
    unique_config(
        tag,
        &[
            ("profile", "\"companion\""),
            ("source", "\"board\""),
            ("[sensors.board] url", url),
            ("backend", "\"mavlink\""),
            ("physics_hz", "400"),
        ],
    )
}

/// What the board source said about its stream at exit.
fn closing_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("rtflight-bridge: board "))
        .unwrap_or_else(|| panic!("no closing line:\n{stderr}"))
}

#[test]
fn a_pymavlink_px4_board_on_a_pty_at_921600_passes_the_checks_and_gets_armed_hil_frames() {
    let _heavy = heavy();
    let pty = PtyPair::new(&temp_dir("boardpypty"));
    let url = format!("\"serial:{}:921600\"", pty.ours.display());
    let (vehicle, config) = peer_config("boardpypty", &url);
    let peer = Peer::start(
        "px4_board.py",
        &[&format!("serial:{}:921600", pty.theirs.display())],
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
    // Every frame decoded, every sample used.
    let line = closing_line(&out.stderr);
    assert!(line.contains(" 0 undecodable, 0 not used"), "{line}");
    assert_nothing_left(&stack);
    let v = peer.verdict(Duration::from_secs(30));
    // It asked for HIGHRES_IMU and GPS_RAW_INT by id, synchronised its clock, and the frames
    // it sent back said armed once the vehicle armed.
    assert_eq!(v["requested"], serde_json::json!([24, 105]), "{v}");
    assert!(v["timesync_answered"].as_u64().unwrap() >= 50, "{v}");
    assert!(v["armed_controls"].as_u64().unwrap() > 100, "{v}");
    assert!(v["controls"].as_u64().unwrap() > 2000, "{v}");
}

/// Flies `seconds` on a pymavlink board that reboots `reboot_at` seconds in; checks the
/// source noticed and resynchronised once, and returns the peer's verdict.
fn fly_on_a_rebooting_board(tag: &str, reboot_at: &str, seconds: &str) -> serde_json::Value {
    let port = free_udp_port();
    let (vehicle, config) = peer_config(tag, &format!("\"udpout:127.0.0.1:{port}\""));
    let peer = Peer::start(
        "px4_board.py",
        &[&format!("udpin:127.0.0.1:{port}"), "--reboot-at", reboot_at],
    );
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", seconds],
    );
    let out = stack.wait(Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr.contains("it rebooted; resynchronising"),
        "{}",
        out.stderr
    );
    let line = closing_line(&out.stderr);
    assert!(line.contains(" 1 board reboots"), "{line}");
    assert_nothing_left(&stack);
    let v = peer.verdict(Duration::from_secs(30));
    assert_eq!(v["reboots"], 1, "{v}");
    v
}

#[test]
fn a_board_that_reboots_before_arming_is_resynchronised_and_the_vehicle_still_arms() {
    let _heavy = heavy();
    let v = fly_on_a_rebooting_board("boardreboot", "3", "26");
    assert_eq!(v["armed_at_reboot"], false, "{v}");
    assert!(v["armed_controls"].as_u64().unwrap() > 100, "{v}");
}

#[test]
fn a_board_that_reboots_in_flight_is_resynchronised_and_the_outputs_go_on() {
    let _heavy = heavy();
    let v = fly_on_a_rebooting_board("boardflyreboot", "25", "34");
    // The vehicle was armed when the board's clock started again, and the armed outputs
    // went on through the resynchronisation (the in-flight rule: no arming check disarms).
    assert_eq!(v["armed_at_reboot"], true, "{v}");
    assert!(
        v["armed_controls_after_reboot"].as_u64().unwrap() > 1000,
        "{v}"
    );
}
