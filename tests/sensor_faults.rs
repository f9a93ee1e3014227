//! Sensor faults, launching the real binaries: a plan in the configuration flies the same bytes
//! in the multi-process stack as in `rtflight sim`, and the plant and the estimator say what
//! happened; `rtflight chaos --sensor-faults` plans, injects and measures them, the same seed
//! giving the same bytes; bad requests are refused with the reason. Every test leaves no
//! process and no shared memory behind.

#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::panic,
    reason = "test helpers: a failed expect is a failed test, with the reason in the message"
)]

mod common;

use common::{Stack, assert_nothing_left, chaos, config_with, heavy, json, paper, unique_config};
use std::time::Duration;

/// `rtflight inject <args…>`, run to its end.
fn rtflight_inject(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("inject")
        .args(args)
        .output()
        .expect("run rtflight inject")
}

const BARO_GARBAGE: &str = "
[[faults.sensor]]
sensor = \"baro\"
failure = \"garbage\"
start = 12.0
duration = 3.0
";

#[test]
fn a_planned_fault_flies_the_same_bytes_in_the_stack_as_in_sim_and_every_transition_is_said() {
    let _one = heavy();
    let (vehicle, config) = config_with("sfplan", BARO_GARBAGE);
    let dir = common::temp_dir("sensor-plan");
    let (a, b) = (dir.join("fly.csv"), dir.join("sim.csv"));
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--mission",
            &paper(),
            "--json",
            "--truth-csv",
            a.to_str().unwrap(),
        ],
    );
    let out = stack.wait(Duration::from_secs(300));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_nothing_left(&stack);
    assert_eq!(v["completed"], true, "{v:#}");
    let events = &v["failsafe_events"];
    assert_eq!(events["plant: baro fault"], 1, "{events}");
    assert_eq!(events["estimator: baro unhealthy"], 1, "{events}");
    assert!(events.get("commander: failsafe mode").is_none(), "{events}");
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args(["sim", "--mission", &paper(), "--config"])
        .arg(&config)
        .arg("--truth-csv")
        .arg(&b)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    assert!(
        std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
        "the faulted stack and the faulted reference differ"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn chaos_sensor_faults_are_detected_and_measured_and_the_same_seed_gives_the_same_bytes() {
    let _one = heavy();
    let dir = common::temp_dir("sensor-chaos");
    let mut runs = Vec::new();
    for name in ["a.csv", "b.csv"] {
        let path = dir.join(name);
        let (out, v) = chaos(
            "sfchaos",
            &[],
            &[
                "--mission",
                &paper(),
                "--kills",
                "0",
                "--sensor-faults",
                "2",
                "--sensors",
                "gps,mag",
                "--failures",
                "off,stuck",
                "--sensor-fault-duration",
                "2",
                "--seed",
                "3",
                "--json",
                "--truth-csv",
                path.to_str().unwrap(),
            ],
        );
        assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
        runs.push((v, std::fs::read(&path).unwrap()));
    }
    let v = &runs[0].0;
    assert_eq!(v["planned_sensor_faults"], 2, "{v:#}");
    assert_eq!(v["crashes"], 0, "{v:#}");
    for f in v["sensor_faults"].as_array().unwrap() {
        assert!(
            ["gps", "mag"].contains(&f["sensor"].as_str().unwrap()),
            "{f}"
        );
        assert!(
            ["off", "stuck"].contains(&f["failure"].as_str().unwrap()),
            "{f}"
        );
        assert_eq!(f["duration_s"], 2.0, "{f}");
        // Detected within the second, the vehicle on its way.
        let detected = f["detected_after_ms"].as_f64().unwrap_or(f64::INFINITY);
        assert!(detected < 1000.0, "{f}");
        assert_eq!(f["outcome"], "flew_on", "{f}");
        assert!(f["max_estimate_error_m"].as_f64().unwrap() < 2.0, "{f}");
        assert!(f["max_deviation_m"].as_f64().is_some(), "{f}");
    }
    assert_eq!(v["sensor_fault_summary"]["detected"], 2, "{v:#}");
    assert_eq!(runs[0].0["sensor_faults"], runs[1].0["sensor_faults"]);
    assert!(runs[0].1 == runs[1].1, "two runs with the same seed differ");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The goal for the inertial sensors: every failure type on one gyro or one
/// accelerometer of the embedded vehicle's three IMUs, over the long mission in lockstep.
/// The vote fails each over (one failover event per fault, within a second), none reaches
/// the filter as unhealthy, and the vehicle flies every one through.
#[test]
fn every_failure_of_one_gyro_or_accelerometer_of_three_is_failed_over_and_flown_through() {
    let _one = heavy();
    let long = common::repo("config/missions/long.toml");
    let (out, v) = chaos(
        "sfimu",
        &[],
        &[
            "--mission",
            long.to_str().unwrap(),
            "--kills",
            "0",
            "--sensor-faults",
            "14",
            "--sensors",
            "gyro,accel",
            "--sensor-fault-duration",
            "2",
            "--seed",
            "5",
            "--json",
        ],
    );
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(v["completed"], true, "{v:#}");
    assert_eq!(v["crashes"], 0, "{v:#}");
    let faults = v["sensor_faults"].as_array().unwrap();
    assert_eq!(faults.len(), 14, "{v:#}");
    let mut pairs = std::collections::BTreeSet::new();
    for f in faults {
        let instance = f["instance"].as_u64().unwrap();
        assert!((1..=3).contains(&instance), "{f}");
        pairs.insert((
            f["sensor"].as_str().unwrap().to_owned(),
            f["failure"].as_str().unwrap().to_owned(),
        ));
        let detected = f["detected_after_ms"].as_f64().unwrap_or(f64::INFINITY);
        assert!(detected < 1000.0, "{f}");
        assert_eq!(f["outcome"], "flew_on", "{f}");
        assert!(f["max_estimate_error_m"].as_f64().unwrap() < 2.0, "{f}");
    }
    assert_eq!(pairs.len(), 14, "2 sensors × 7 failures, each once");
    let events = &v["failsafe_events"];
    assert_eq!(events["estimator: gyro failover"], 7, "{events}");
    assert_eq!(events["estimator: accel failover"], 7, "{events}");
    assert!(
        events.get("estimator: gyro unhealthy").is_none(),
        "{events}"
    );
    assert!(
        events.get("estimator: accel unhealthy").is_none(),
        "{events}"
    );
    assert!(events.get("commander: failsafe mode").is_none(), "{events}");
}

#[test]
fn a_sensor_fault_request_with_nothing_to_fail_is_refused_and_nothing_runs() {
    let _one = heavy();
    let (out, _) = {
        let (vehicle, config) = unique_config("sfnone", &[]);
        let mut stack = Stack::chaos(
            &vehicle,
            &config,
            &[
                "--mission",
                &paper(),
                "--kills",
                "0",
                "--sensor-faults",
                "2",
                "--failures",
                "ok",
            ],
        );
        let out = stack.wait(Duration::from_secs(60));
        assert_nothing_left(&stack);
        (out, ())
    };
    assert_ne!(out.code, Some(0));
    assert!(
        out.stderr.contains(
            "--sensor-faults needs a sensor (--sensors) and a failure type other than ok"
        ),
        "{}",
        out.stderr
    );
    // A configuration that names no sensor is refused by check-config, naming the fault.
    let (_, config) = config_with(
        "sfbad",
        "\n[[faults.sensor]]\nsensor = \"gpss\"\nfailure = \"off\"\nstart = 1\n",
    );
    let check = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("check-config")
        .arg(&config)
        .output()
        .unwrap();
    assert!(!check.status.success());
    let stderr = String::from_utf8_lossy(&check.stderr);
    assert!(
        stderr.contains("[[faults.sensor]] 1 sensor = \"gpss\" is not one of")
            && stderr.contains("did you mean gps?"),
        "{stderr}"
    );
    // `rtflight inject` on an instance no vehicle has: refused before anything is sent.
    let inject = rtflight_inject(&[
        "--sensor",
        "gps",
        "--failure",
        "off",
        "--instance",
        "2",
        "--vehicle",
        "sfbad-none",
    ]);
    assert!(!inject.status.success());
    let stderr = String::from_utf8_lossy(&inject.stderr);
    assert!(
        stderr.contains("--instance 2: a vehicle has at most 1 gps (0 = every one)"),
        "{stderr}"
    );
}

/// `rtflight inject` into a live real-time stack: the plant takes the request at its next
/// step, says so, and the command reports it; the GPS is back after the duration; garbage on
/// the second of three gyros is failed over; the flight flies on. A request to a vehicle with no stack says so and fails.
#[test]
fn rtflight_inject_fails_a_sensor_of_a_live_stack_for_its_duration() {
    let _one = heavy();
    let (vehicle, config) = unique_config("sfinject", &[]);
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--realtime", "--mission", &paper(), "--json"],
    );
    stack.wait_until_airborne(Duration::from_secs(60));
    let inject = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
            .arg("inject")
            .args(args)
            .arg("--config")
            .arg(&config)
            .output()
            .unwrap()
    };
    // What a request that succeeded printed.
    let injected = |args: &[&str]| {
        let out = inject(args);
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{args:?}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        stdout
    };
    let stdout = injected(&["--sensor", "gps", "--failure", "off", "--duration", "2"]);
    assert!(
        stdout.contains("gps off at") && stdout.contains("for 2 s"),
        "{stdout}"
    );
    // A fault that replaces the active one, and `ok` for a healthy sensor, change no
    // sensor's fault state: the plant still answers each request it applied.
    for args in [
        ["--sensor", "gps", "--failure", "stuck", "--duration", "1"],
        ["--sensor", "mag", "--failure", "ok", "--duration", "0"],
    ] {
        let stdout = injected(&args);
        assert!(
            stdout.contains(&format!("{} {} at", args[1], args[3])),
            "{stdout}"
        );
    }
    // One gyro of three, for a second: the plant fails that one, the vote flies on another.
    let stdout = injected(&[
        "--sensor",
        "gyro",
        "--instance",
        "2",
        "--failure",
        "garbage",
        "--duration",
        "1",
    ]);
    assert!(
        stdout.contains("gyro 2 garbage at") && stdout.contains("for 1 s"),
        "{stdout}"
    );
    let bad = inject(&["--sensor", "compass", "--failure", "off"]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("\"compass\" is not a valid sensor"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    let finished = stack.wait(Duration::from_secs(120));
    assert_eq!(
        finished.code,
        Some(0),
        "{}\n{}",
        finished.stdout,
        finished.stderr
    );
    let v = json(&finished);
    assert_nothing_left(&stack);
    assert_eq!(v["completed"], true, "{v:#}");
    let events = &v["failsafe_events"];
    assert_eq!(events["plant: gps fault"], 1, "{events}");
    assert_eq!(events["estimator: gps unhealthy"], 1, "{events}");
    assert_eq!(events["plant: gyro fault"], 1, "{events}");
    assert_eq!(events["estimator: gyro failover"], 1, "{events}");
    assert!(
        events.get("estimator: gyro unhealthy").is_none(),
        "{events}"
    );
    // No stack of that vehicle: refused, saying so (the domain the command opened to look
    // is removed after it).
    let nobody = format!("nostack{}", std::process::id());
    let none = rtflight_inject(&["--sensor", "gps", "--failure", "off", "--vehicle", &nobody]);
    for name in rtflight_msg::shm_files(&nobody, rtflight_msg::ShmFiles::All) {
        let _ = std::fs::remove_file(format!("/dev/shm/{name}"));
    }
    assert!(!none.status.success());
    assert!(
        String::from_utf8_lossy(&none.stderr).contains("is running"),
        "{}",
        String::from_utf8_lossy(&none.stderr)
    );
}
