//! The ground-station endpoint `rtflight-gcs`, with the real processes and real clients no
//! one here wrote: MAVSDK (its C++ core, from PyPI's `mavsdk` wheel) and pymavlink, both
//! installed into the test command's virtualenv. Each test flies its own vehicle on its own
//! UDP ports; the peers' verdicts are JSON lines (tests/peers/).

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use std::time::Duration;

/// Runs `script args…` to its end (at most `timeout`) and returns its JSON verdict and
/// whether it passed.
fn peer(script: &str, args: &[&str], timeout: Duration) -> (serde_json::Value, bool, String) {
    let mut child = std::process::Command::new(venv_python("pymavlink, mavsdk"))
        .arg(repo(&format!("tests/peers/{script}")))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + timeout;
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{script} {args:?} did not finish within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let line = stdout.lines().last().unwrap_or("").to_owned();
    let v: serde_json::Value = serde_json::from_str(&line)
        .unwrap_or_else(|e| panic!("{script}: not JSON ({e}):\n{stdout}\n{stderr}"));
    (v, out.status.success(), stderr)
}

/// `rtflight fly --realtime --operator gcs` plus `extra`: a stack that waits for a ground
/// station.
fn gcs_flight(vehicle: &str, config: &std::path::Path, extra: &[&str]) -> Stack {
    let mut args = vec!["--realtime", "--operator", "gcs"];
    args.extend_from_slice(extra);
    Stack::fly(vehicle, config, &args)
}

/// A config for a vehicle flown by a ground station on `port` (and nothing else), plus
/// `extra` lines in `[gcs]` (they take precedence).
fn gcs_config(tag: &str, port: u16, extra: &[(&str, &str)]) -> (String, std::path::PathBuf) {
    let link = format!("\"udpout:127.0.0.1:{port}\"");
    // The first of a key wins: `extra` may name a second link.
    let mut replace = extra.to_vec();
    replace.extend_from_slice(&[("link_0", link.as_str()), ("link_1", "\"\"")]);
    unique_config(tag, &replace)
}

fn finish(mut stack: Stack, timeout: Duration) -> Finished {
    let out = stack.wait(timeout);
    assert_nothing_left(&stack);
    remove_management_file(&stack.vehicle);
    out
}

/// A `--operator gcs` flight of `seconds` with the peer `script` as the ground station (its
/// arguments: `before`, the gcs link's port, `after`); the peer's JSON (it must pass) and the
/// finished stack.
fn flight_with_peer(
    tag: &str,
    script: &str,
    (before, after): (&[&str], &[&str]),
    seconds: u64,
) -> (serde_json::Value, Finished) {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = gcs_config(tag, port, &[]);
    let duration = seconds.to_string();
    let stack = gcs_flight(&vehicle, &config, &["--duration", &duration, "--json"]);
    let port = port.to_string();
    let all: Vec<&str> = before
        .iter()
        .copied()
        .chain([port.as_str()])
        .chain(after.iter().copied())
        .collect();
    let (v, ok, err) = peer(script, &all, Duration::from_secs(seconds));
    assert!(ok, "{script} {all:?}: {v}\n{err}");
    eprintln!("{script} {all:?}: {v}");
    (v, finish(stack, Duration::from_secs(150)))
}

#[test]
fn operator_gcs_needs_real_time() {
    let (vehicle, config) = unique_config("gcsnort", &[]);
    let stack = Stack::fly(&vehicle, &config, &["--operator", "gcs"]);
    let out = finish(stack, Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("--realtime"), "{}", out.stderr);
}

#[test]
fn a_ground_station_lists_sets_a_live_gain_and_gets_one_answer_per_command() {
    let port = free_udp_port();
    let (vehicle, config) = gcs_config("gcsparams", port, &[]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "45", "--json"]);
    let p = port.to_string();
    let (params, ok, err) = peer("gcs_peer.py", &["params", &p], Duration::from_secs(60));
    assert!(ok, "params: {params}\n{err}");
    assert!(params["param_count"].as_u64().unwrap() > 50, "{params}");
    let (dup, ok, err) = peer("gcs_peer.py", &["duplicate", &p], Duration::from_secs(60));
    assert!(ok, "duplicate: {dup}\n{err}");
    let (numbers, ok, err) = peer("gcs_peer.py", &["numbers", &p], Duration::from_secs(90));
    assert!(ok, "numbers: {numbers}\n{err}");
    eprintln!("gcs numbers: {numbers}");
    let out = finish(stack, Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let j = json(&out);
    assert_eq!(j["gcs"]["restarts"], 0, "{j}");
    // The endpoint saw the retry and did not execute it (its own count).
    assert!(out.stderr.contains("retries"), "{}", out.stderr);
}

#[test]
fn on_a_signed_link_unsigned_frames_are_dropped_and_counted() {
    let port = free_udp_port();
    let dir = temp_dir("gcssign");
    let key = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
    let key_file = dir.join("key");
    std::fs::write(&key_file, key).unwrap();
    let key_value = format!("{:?}", key_file.display().to_string());
    let (vehicle, config) = gcs_config("gcssign", port, &[("signing_key_file", &key_value)]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "20"]);
    let p = port.to_string();
    let (v, ok, err) = peer(
        "gcs_peer.py",
        &["signing", &p, key],
        Duration::from_secs(60),
    );
    assert!(ok, "signing: {v}\n{err}");
    let out = finish(stack, Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let dropped: u64 = out
        .stderr
        .lines()
        .find_map(|l| {
            l.strip_suffix(" unsigned frames dropped")
                .and_then(|l| l.rsplit(' ').next())
                .and_then(|n| n.parse().ok())
        })
        .unwrap_or_else(|| panic!("no unsigned-frame count:\n{}", out.stderr));
    assert!(dropped >= 1, "{}", out.stderr);
}

#[test]
fn a_bad_signing_key_file_is_refused_at_start() {
    let dir = temp_dir("gcsbadkey");
    let key_file = dir.join("key");
    std::fs::write(&key_file, "not a key").unwrap();
    let key_value = format!("{:?}", key_file.display().to_string());
    let (vehicle, config) = gcs_config(
        "gcsbadkey",
        free_udp_port(),
        &[("signing_key_file", &key_value)],
    );
    let stack = gcs_flight(&vehicle, &config, &[]);
    let out = finish(stack, Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("[gcs] signing_key_file") && out.stderr.contains("64 hex digits"),
        "{}",
        out.stderr
    );
}

/// pymavlink uploads a good mission, has broken ones refused (the good one stays), downloads
/// it back, arms and starts; random frames hit the link mid-flight, and the endpoint is
/// killed at the second waypoint: the flight goes on, the endpoint comes back, the mission
/// lands.
#[test]
fn a_ground_station_flies_its_mission_through_random_frames_and_a_killed_endpoint() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = gcs_config("gcsmission", port, &[]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "200", "--json"]);
    // The endpoint's pid, for the peer to kill.
    let pid_file = temp_dir("gcsmission").join("gcs.pid");
    let needle = config.display().to_string();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    let pid = loop {
        if let Some((pid, _)) = processes_with(&needle)
            .into_iter()
            .find(|(_, cmd)| cmd.contains("rtflight-gcs"))
        {
            break pid;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "rtflight-gcs did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    std::fs::write(&pid_file, pid.to_string()).unwrap();
    let p = port.to_string();
    let (v, ok, err) = peer(
        "gcs_peer.py",
        &[
            "mission",
            &p,
            "--kill-gcs-at",
            "2",
            "--gcs-pid-file",
            &pid_file.display().to_string(),
        ],
        Duration::from_secs(200),
    );
    assert!(ok, "mission: {v}\n{err}");
    let out = finish(stack, Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let j = json(&out);
    assert_eq!(j["completed"], true, "{j}");
    assert_eq!(j["gcs"]["restarts"], 1, "{j}");
    assert!(j["failure"].is_null(), "{j}");
}

/// MAVSDK, a strict client: it waits for a position, uploads a four-waypoint mission built as
/// MAVSDK's examples build one (`speed_m_s` on every item: a DO_CHANGE_SPEED after each
/// waypoint; a NAV_DELAY; a photo), arms and starts it, follows the telemetry to the landing,
/// and the mission it downloads equals the one it uploaded.
#[test]
fn mavsdk_flies_a_four_waypoint_mission_to_the_landing() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = gcs_config("gcsmavsdk", port, &[]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "240", "--json"]);
    let (v, ok, err) = peer(
        "mavsdk_mission.py",
        &[&port.to_string()],
        Duration::from_secs(240),
    );
    assert!(ok, "mavsdk: {v}\n{err}");
    assert_eq!(v["download_equal"], true, "{v}");
    assert_eq!(v["mission_finished"], true, "{v}");
    assert_eq!(v["landed_disarmed"], true, "{v}");
    for d in v["waypoint_min_dist_m"].as_array().unwrap() {
        assert!(
            d.as_f64().unwrap() < 2.0,
            "a waypoint was not flown to: {v}"
        );
    }
    // The speed items are flown: MAVSDK puts each after its waypoint, so the first leg flies
    // at MPC_XY_CRUISE (5 m/s) and the later ones near the 4 m/s asked for.
    let legs: Vec<f64> = v["max_speed_to_item_m_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(legs[0] > 4.5, "the first leg at cruise speed: {legs:?}");
    // The speeds are MAVSDK's telemetry, the vehicle's estimate: the plant's GPS lags and
    // wanders, and a leg begins at the last one's 5 m/s; 4 m/s flown reads below 4.8.
    for leg in &legs[1..3] {
        assert!(*leg > 3.0 && *leg < 4.8, "a leg at 4 m/s: {legs:?}");
    }
    // The photo item is kept, and said once not to be acted on.
    let texts = v["status_texts"].to_string();
    assert_eq!(texts.matches("not acted on").count(), 1, "{texts}");
    let out = finish(stack, Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert_eq!(json(&out)["completed"], true);
}

/// pymavlink uploads the mission vocabulary (a speed change, a DO_JUMP loop, a yaw, a delay,
/// a camera item): stored and downloaded as uploaded, bad items refused by their parameter
/// with the flying mission unchanged, flown with PX4's progress (the jump never current, the
/// loop's items reached twice, in order) to the landing.
#[test]
fn a_ground_station_flies_the_mission_vocabulary_with_px4s_progress() {
    // The peer checks the progress and the refusals itself.
    let (_, out) = flight_with_peer("gcsvocab", "gcs_peer.py", (&["vocabulary"], &[]), 200);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert_eq!(json(&out)["completed"], true);
}

/// pymavlink drives the commands: pause and continue, a reposition with the change-mode flag
/// (QGC's "Go to location") flown to, a hold's point moved without it, a speed change, bad
/// parameters refused by name, a stranger's reposition denied, and the landing.
#[test]
fn a_ground_station_pauses_repositions_and_changes_speed() {
    let (_, out) = flight_with_peer("gcscmds", "gcs_peer.py", (&["commands"], &[]), 200);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
}

/// SAFETY-CRITICAL, one path each: in flight an unforced disarm is refused, a stranger's
/// kill (forced disarm, MAVSDK's `kill`) is refused, the accepted sender's stops the motors.
#[test]
fn in_flight_only_the_accepted_senders_forced_disarm_stops_the_motors() {
    let (_, out) = flight_with_peer("gcskill", "gcs_peer.py", (&["kill"], &[]), 120);
    // The vehicle fell from where it was killed: the run ends, not completed.
    assert!(out.code.is_some(), "{}", out.stderr);
}

/// MAVSDK's Action plugin as a companion program drives it: MIS_TAKEOFF_ALT and
/// MPC_XY_VEL_MAX set through the Param plugin (PARAM_SETs), takeoff to that
/// altitude, `goto_location`
/// (DO_REPOSITION) flown to, `set_current_speed` (DO_CHANGE_SPEED) then a second goto flown
/// at that speed, `hold`, `land` to the disarm.
#[test]
fn mavsdk_actions_take_off_go_to_locations_at_a_set_speed_hold_and_land() {
    let (v, out) = flight_with_peer(
        "gcsactions",
        "mavsdk_mission.py",
        (&[], &["--actions"]),
        200,
    );
    assert_eq!(v["set_MIS_TAKEOFF_ALT"], "SUCCESS", "{v}");
    assert_eq!(v["set_MPC_XY_VEL_MAX"], "SUCCESS", "{v}");
    let up = v["takeoff_rel_alt_m"].as_f64().unwrap();
    assert!((up - 6.0).abs() < 0.8, "MIS_TAKEOFF_ALT 6: {v}");
    assert_eq!(v["goto_flown"], true, "{v}");
    // Cruise 5 m/s flown at the new maximum (with the controller's overshoot).
    let limited = v["goto_max_speed_m_s"].as_f64().unwrap();
    assert!(limited > 2.0 && limited < 3.6, "MPC_XY_VEL_MAX 3: {v}");
    assert_eq!(v["goto_2_flown"], true, "{v}");
    let fastest = v["goto_2_max_speed_m_s"].as_f64().unwrap();
    assert!(fastest < 2.6, "the second goto at 2 m/s: {v}");
    assert_eq!(v["landed_disarmed"], true, "{v}");
    assert_eq!(out.code, Some(0), "{}", out.stderr);
}

/// A QGroundControl `.plan` file: rtflight's importer gives the items MAVSDK's
/// `import_qgroundcontrol_mission` gives for the same file.
#[test]
fn a_qgc_plan_imports_as_mavsdk_imports_it() {
    let plan = repo("config/missions/qgc-survey.plan");
    let ours = rtflight_config::load_mission(&plan).unwrap();
    let raw = ours.raw.expect("a plan keeps its items");
    let (v, ok, err) = peer(
        "mavsdk_mission.py",
        &["--plan", &plan.display().to_string()],
        Duration::from_secs(60),
    );
    assert!(ok, "mavsdk import: {v}\n{err}");
    let theirs = v["mission_items"]
        .as_array()
        .unwrap_or_else(|| panic!("no items: {v}"));
    assert_eq!(theirs.len(), raw.len(), "{v}");
    let num = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
    let same = |a: f32, b: &serde_json::Value| {
        (a.is_nan() && num(b).is_nan()) || (f64::from(a) - num(b)).abs() < 1e-6
    };
    for (i, (r, t)) in raw.iter().zip(theirs).enumerate() {
        assert_eq!(
            u64::from(r.command),
            t["command"].as_u64().unwrap(),
            "item {i}: {t}"
        );
        assert_eq!(
            u64::from(r.frame),
            t["frame"].as_u64().unwrap(),
            "item {i}: {t}"
        );
        assert_eq!(i64::from(r.x), t["x"].as_i64().unwrap(), "item {i}: {t}");
        assert_eq!(i64::from(r.y), t["y"].as_i64().unwrap(), "item {i}: {t}");
        assert!(same(r.z, &t["z"]), "item {i}: {t}");
        for (k, p) in [r.param1, r.param2, r.param3, r.param4].iter().enumerate() {
            assert!(
                same(*p, &t[format!("param{}", k + 1)]),
                "item {i} param{}: {t}",
                k + 1
            );
        }
    }
}

/// `rtflight fly --mission x.plan` flies the plan's mission (lockstep), to its return home.
#[test]
fn a_qgc_plan_is_flown_by_the_stack_to_its_return_home() {
    let _heavy = heavy();
    let (vehicle, config) = unique_config(
        "gcsplan",
        &[("RTL_RETURN_ALT", "15.0"), ("RTL_DESCEND_ALT", "10.0")],
    );
    let plan = repo("config/missions/qgc-survey.plan");
    let stack = Stack::fly(
        &vehicle,
        &config,
        &["--mission", &plan.display().to_string(), "--json"],
    );
    let out = finish(stack, Duration::from_secs(300));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let j = json(&out);
    assert_eq!(j["completed"], true, "{j}");
    assert_eq!(j["landed"], true, "{j}");
    assert_eq!(j["mission"], "qgc-survey", "{j}");
}

/// The same ground station over a serial link (a socat pty pair at 115200 baud), through
/// the transport code the actuator's backend uses.
#[test]
fn a_ground_station_on_a_serial_link_reads_and_sets_parameters() {
    let pty = PtyPair::new(&temp_dir("gcsserial"));
    let link = format!("\"serial:{}:115200\"", pty.ours.display());
    let (vehicle, config) = unique_config("gcsserial", &[("link_0", &link), ("link_1", "\"\"")]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "25"]);
    let port = format!("serial:{}:115200", pty.theirs.display());
    let (v, ok, err) = peer("gcs_peer.py", &["params", &port], Duration::from_secs(60));
    assert!(ok, "params over serial: {v}\n{err}");
    let out = finish(stack, Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}", out.stderr);
}

/// MAVSDK's Offboard plugin, as its examples fly it: up and a square in position setpoints,
/// legs in NED and body velocity setpoints; then the companion program is killed mid-flight
/// and the vehicle, watched on a second link, holds after COM_OF_LOSS_T, lands after
/// COM_FAIL_ACT_T and disarms on the ground.
#[test]
fn mavsdk_offboard_flies_a_square_and_velocity_legs_and_a_dead_companion_lands_the_vehicle() {
    let _heavy = heavy();
    let (port, watch) = (free_udp_port(), free_udp_port());
    let watch_link = format!("\"udpout:127.0.0.1:{watch}\"");
    let (vehicle, config) = gcs_config("gcsoffboard", port, &[("link_1", &watch_link)]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "150", "--json"]);
    let (v, ok, err) = peer(
        "mavsdk_offboard.py",
        &[&port.to_string(), &watch.to_string()],
        Duration::from_secs(200),
    );
    eprintln!("mavsdk_offboard.py: {v}");
    let out = finish(stack, Duration::from_secs(180));
    assert!(ok, "mavsdk_offboard: {v}\n{err}\n{}", out.stderr);
    let c = &v["companion"];
    assert_eq!(c["start_without_setpoint"], "NO_SETPOINT_SET", "{v}");
    assert_eq!(c["mode_after_start"], "OFFBOARD", "{v}");
    assert_eq!(c["corners_s"].as_array().unwrap().len(), 5, "{v}");
    assert!(out.stderr.contains("offboard setpoints"), "{}", out.stderr);
    // The flight ended in a failsafe: reported as such, and the run exits non-zero.
    let summary = json(&out);
    assert_eq!(
        summary["failsafe_events"]["commander: failsafe mode"], 1,
        "{summary}"
    );
    assert!(
        summary["failure"]
            .as_str()
            .unwrap()
            .contains("a failsafe landed and disarmed")
    );
    assert_eq!(summary["landed"], true);
    assert_eq!(out.code, Some(1), "{}", out.stderr);
}

/// MAVSDK's Geofence plugin and MissionRaw's rally points, as a ground station sets them up: the
/// fence and rally point uploaded and downloaded, a mission leaving the fence refused with
/// its item named, a smaller fence uploaded mid-mission stopping the vehicle inside it in
/// Hold (GF_ACTION's default), a goto outside refused, and Return landing at the rally
/// point nearer than home.
#[test]
fn mavsdk_geofence_stops_the_vehicle_inside_the_fence_and_return_lands_at_the_rally_point() {
    let _heavy = heavy();
    let port = free_udp_port();
    // A low return (the default climbs to 60 m): the test is where it lands.
    let (vehicle, config) = gcs_config(
        "gcsfence",
        port,
        &[("RTL_RETURN_ALT", "15.0"), ("RTL_DESCEND_ALT", "12.0")],
    );
    let stack = gcs_flight(&vehicle, &config, &["--duration", "170", "--json"]);
    let (v, ok, err) = peer(
        "mavsdk_geofence.py",
        &[&port.to_string()],
        Duration::from_secs(200),
    );
    eprintln!("mavsdk_geofence.py: {v}");
    let out = finish(stack, Duration::from_secs(180));
    assert!(ok, "mavsdk_geofence: {v}\n{err}\n{}", out.stderr);
    assert_eq!(v["mode_after_breach"], "HOLD", "{v}");
    assert_eq!(v["goto_outside"], "COMMAND_DENIED", "{v}");
    let summary = json(&out);
    assert_eq!(summary["landed"], true, "{summary}");
}

/// pymavlink: fence and rally uploads and downloads, each bad item refused by number with its
/// MAV_MISSION_RESULT and the fence kept, a mission leaving the fence refused, a stranger's
/// fence denied, MISSION_CLEAR_ALL of every type; then, with GF_MAX_VER_DIST 20 and GF_ACTION
/// land, a takeoff to 30 m stopped below 20 m and landed.
#[test]
fn a_ground_station_uploads_fences_and_rally_points_and_an_altitude_breach_lands() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = gcs_config(
        "gcsfencepy",
        port,
        &[("GF_ACTION", "\"land\""), ("GF_MAX_VER_DIST", "20.0")],
    );
    let stack = gcs_flight(&vehicle, &config, &["--duration", "120", "--json"]);
    let (v, ok, err) = peer(
        "gcs_peer.py",
        &["fence", &port.to_string()],
        Duration::from_secs(150),
    );
    eprintln!("gcs_peer.py fence: {v}");
    let out = finish(stack, Duration::from_secs(150));
    assert!(ok, "gcs_peer fence: {v}\n{err}\n{}", out.stderr);
    let summary = json(&out);
    assert_eq!(summary["landed"], true, "{summary}");
}

/// pymavlink: MAV_CMD_INJECT_FAILURE denied while SYS_FAILURE_EN is 0 and to a stranger,
/// unsupported for a motor, denied for an unknown type; once the ground station sets
/// SYS_FAILURE_EN to 1, in flight, GPS off takes the fix away (the plant injects it, the
/// estimator says the GPS is unhealthy), GPS ok brings it back; garbage on the first of three
/// gyros (param3 = 1) fails the vote over and the vehicle flies on level; and it lands.
#[test]
fn a_ground_station_injects_a_gps_failure_only_once_sys_failure_en_allows_it() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = gcs_config("gcsfailpy", port, &[]);
    let stack = gcs_flight(&vehicle, &config, &["--duration", "120", "--json"]);
    let (v, ok, err) = peer(
        "gcs_peer.py",
        &["failure", &port.to_string()],
        Duration::from_secs(150),
    );
    eprintln!("gcs_peer.py failure: {v}");
    let out = finish(stack, Duration::from_secs(150));
    assert!(ok, "gcs_peer failure: {v}\n{err}\n{}", out.stderr);
    let summary = json(&out);
    let events = &summary["failsafe_events"];
    assert_eq!(events["plant: gps fault"], 1, "{summary}");
    assert_eq!(events["estimator: gps unhealthy"], 1, "{summary}");
    assert_eq!(events["plant: gyro fault"], 1, "{summary}");
    assert_eq!(events["estimator: gyro failover"], 1, "{summary}");
    assert!(
        events.get("estimator: gyro unhealthy").is_none(),
        "{summary}"
    );
}

/// pymavlink: fuzzed setpoint fields (random masks, frames, NaN, infinities, huge values) are
/// never flown outside Offboard; the switch is refused without a stream and bad setpoints by
/// name; with a 10 Hz stream the switch is accepted and the vehicle climbs, NaN setpoints
/// among the good ones ignored, a SET_POSITION_TARGET_GLOBAL_INT stream flown to; a land
/// command leaves Offboard.
#[test]
fn a_ground_station_fuzzes_switches_and_leaves_offboard() {
    let (_, out) = flight_with_peer("gcsoffpy", "gcs_peer.py", (&["offboard"], &[]), 150);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let refused = out
        .stderr
        .lines()
        .find(|l| l.contains("offboard setpoints ("))
        .unwrap_or_default()
        .to_owned();
    assert!(!refused.contains("(0 refused)"), "{refused}");
}
