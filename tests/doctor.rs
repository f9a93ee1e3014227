//! `rtflight doctor` on this machine: the report's shape, its exit status, and a configuration
//! that names a core the machine lacks.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers in this file fail the test by panicking, with the reason"
)]

mod common;

use common::*;

const CHECKS: [&str; 16] = [
    "config.check",
    "kernel.preempt_rt",
    "kernel.rt_throttling",
    "kernel.timers",
    "kernel.clocksource",
    "cores.irqbalance",
    "memory.dev_shm",
    "memory.remove_ipc",
    "cores.configured",
    "cores.isolation",
    "cores.governor",
    "memory.swap",
    "permissions.sched_fifo",
    "permissions.memlock",
    "devices.serial",
    "latency.probe",
];

fn doctor(args: &[&str]) -> (std::process::Output, serde_json::Value) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("doctor")
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let v = serde_json::from_str(&stdout).unwrap_or(serde_json::Value::Null);
    (out, v)
}

fn statuses(v: &serde_json::Value) -> Vec<(String, String)> {
    v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let status = c["status"].as_str().unwrap().to_owned();
            assert!(["pass", "warn", "fail"].contains(&status.as_str()), "{c}");
            assert!(!c["measured"].as_str().unwrap().is_empty(), "{c}");
            // A fix for every check that does not pass, none for one that does.
            assert_eq!(
                c["fix"].as_str().unwrap().is_empty(),
                status == "pass",
                "{c}"
            );
            (c["name"].as_str().unwrap().to_owned(), status)
        })
        .collect()
}

#[test]
fn doctor_reports_every_check_and_exits_1_exactly_when_one_fails() {
    let (out, v) = doctor(&["--json", "--probe-seconds", "0.5"]);
    let got = statuses(&v);
    let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, CHECKS, "{v:#}");
    let failed = got.iter().any(|(_, s)| s == "fail");
    assert_eq!(out.status.code(), Some(i32::from(failed)), "{v:#}");
    // The probe ran the rate loop's period.
    let probe = &v["checks"][15]["measured"];
    assert!(probe.as_str().unwrap().contains("every 1.25 ms"), "{probe}");
    // The text report: one line per check.
    let (out, _) = doctor(&["--probe-seconds", "0.2"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in CHECKS {
        assert!(text.contains(name), "{name}: {text}");
    }
}

#[test]
fn a_core_the_machine_does_not_have_fails_the_doctor_with_the_key_and_the_fix() {
    // SAFETY: sysconf is always safe to call.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    let core = (online + 5).to_string();
    let (_, config) = unique_config("doctor", &[("[runtime.mixer] core", &core)]);
    let (out, v) = doctor(&[
        "--json",
        "--probe-seconds",
        "0.2",
        "--config",
        config.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{v:#}");
    let cores = v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "cores.configured")
        .unwrap();
    assert_eq!(cores["status"], "fail", "{cores}");
    assert!(
        cores["measured"]
            .as_str()
            .unwrap()
            .contains(&format!("[runtime.mixer] core = {core}")),
        "{cores}"
    );
    assert!(
        cores["fix"].as_str().unwrap().contains("online core"),
        "{cores}"
    );
    std::fs::remove_dir_all(config.parent().unwrap()).ok();
}

#[test]
fn a_configuration_that_does_not_load_fails_the_doctor_and_bad_arguments_are_refused() {
    let (out, v) = doctor(&["--json", "--config", "/nonexistent/rtflight.toml"]);
    assert_eq!(out.status.code(), Some(1), "{v:#}");
    let got = statuses(&v);
    assert_eq!(
        got[0],
        ("config.check".to_owned(), "fail".to_owned()),
        "{v:#}"
    );
    assert!(
        v["checks"][0]["measured"]
            .as_str()
            .unwrap()
            .contains("/nonexistent/rtflight.toml")
    );
    // The checks that need the configuration are skipped, the machine's are not.
    assert!(
        got.iter()
            .all(|(n, _)| n != "cores.configured" && n != "latency.probe")
    );
    assert!(got.iter().any(|(n, _)| n == "kernel.rt_throttling"));
    let (out, _) = doctor(&["--probe-seconds", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--probe-seconds 0 is outside (0, 600]"));
}
