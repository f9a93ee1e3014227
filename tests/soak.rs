//! `rtflight bench soak`, launching the real binaries: a short real-time soak repeats its
//! mission, kills what it planned, samples every process (the stack's roles, their spares,
//! the logger, the launcher) and writes its series; bad options are refused before anything
//! starts. The hour-long run is a benchmark (README), not a test.

#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::panic,
    reason = "test helpers: a failed expect is a failed test, with the reason in the message"
)]

mod common;

use common::{Stack, assert_nothing_left, heavy, json, paper, unique_config};
use rtflight_laws::schedule::Role;
use std::time::Duration;

#[test]
fn a_short_soak_repeats_its_mission_kills_as_planned_and_samples_every_process() {
    let _heavy = heavy();
    let (vehicle, config) = unique_config("soak", &[]);
    let dir = common::temp_dir("soak-report");
    let report = dir.display().to_string();
    // The survey (the default mission) is 68 s: it lands, is re-armed and flies again within
    // 100 s; kills at 25, 50 and 75 s.
    let mut stack = Stack::run(
        "bench soak",
        &vehicle,
        &config,
        &[
            "--duration",
            "100",
            "--kills-per-minute",
            "2.4",
            "--sample-every",
            "1",
            "--json",
            "--report",
            &report,
        ],
    );
    let out = stack.wait(Duration::from_secs(240));
    assert_nothing_left(&stack);
    let v = json(&out);
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(
        v["missions_started"].as_u64().unwrap() >= 2,
        "the mission was not flown again: {}",
        v["missions_started"]
    );
    assert_eq!(v["planned_kills"], 3);
    assert_eq!(v["injected_kills"], 3);
    assert_eq!(v["effective_kills"], 3);
    assert_eq!(v["restarts"], 3);
    assert_eq!(
        (v["crashes"].as_u64(), v["leaks"].as_u64()),
        (Some(0), Some(0))
    );
    for figure in [
        "rss_growth_percent",
        "rss_growth_series_percent",
        "fd_growth",
        "shm_files_growth",
        "max_consecutive_overruns",
    ] {
        assert!(v[figure].is_number(), "{figure}: {}", v[figure]);
    }
    // Growth is each instance against itself, named by its pid.
    assert!(
        v["rss_growth_process"]
            .as_str()
            .is_some_and(|p| p.contains("(pid ")),
        "{}",
        v["rss_growth_process"]
    );
    assert!(
        v["log_bytes"].as_u64().unwrap() > 1_000_000,
        "{}",
        v["log_bytes"]
    );
    let minutes = v["e2e_p99_us_per_minute"].as_array().unwrap();
    assert!(!minutes.is_empty() && minutes.iter().all(|p| p.as_f64().unwrap() > 0.0));
    let processes = v["processes"].as_object().unwrap();
    let roles = Role::ALL.map(|r| r.name());
    for name in roles
        .into_iter()
        .chain(["logger", "launcher", "mixer spare"])
    {
        let p = &processes[name];
        let rss = p["rss_kib"].as_array().unwrap();
        assert!(rss.len() >= 80, "{name}: {} samples", rss.len());
        assert!(rss.iter().all(|r| r.as_u64().unwrap() > 0), "{name}");
        assert!(p["fds"][0].as_u64().unwrap() > 0, "{name}");
    }
    // The causal order's first three were killed: each series goes on with its successor.
    for killed in ["estimator", "commander", "position"] {
        let pids = processes[killed]["pids"].as_array().unwrap();
        assert_eq!(pids.len(), 2, "{killed}: {pids:?}");
    }
    let csv = std::fs::read_to_string(dir.join("processes.csv")).unwrap();
    let samples: usize = processes
        .values()
        .map(|p| p["rss_kib"].as_array().unwrap().len())
        .sum();
    assert_eq!(csv.lines().count(), samples + 1);
    for file in [
        "stack.csv",
        "minutes.csv",
        "soak.json",
        "rss.svg",
        "fds.svg",
        "e2e.svg",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_soak_with_bad_options_starts_nothing_and_says_why() {
    let paper = paper();
    for (args, says) in [
        (
            &["--duration", "0"][..],
            "--duration 0 must be more than 0 s",
        ),
        (
            &["--duration", "60", "--kills-per-minute=-1"][..],
            "--kills-per-minute -1 must be between 0 and 30",
        ),
        (
            &["--duration", "60", "--mission", &paper][..],
            "does not end on the ground (a land or return-to-launch item)",
        ),
    ] {
        // A stack removes its configuration's directory when dropped: one each.
        let (vehicle, config) = unique_config("soak-bad", &[]);
        let mut stack = Stack::run("bench soak", &vehicle, &config, args);
        let out = stack.wait(Duration::from_secs(30));
        assert_eq!(out.code, Some(2), "{}", out.stderr);
        assert!(out.stderr.contains(says), "{}", out.stderr);
        assert_nothing_left(&stack);
    }
}
