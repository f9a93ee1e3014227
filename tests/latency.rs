//! Latency and jitter measurement (issue 4): stale inputs are counted, the report files are
//! valid, the latency benchmark prints every field, `rtflight top` shows a running stack.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers in this file fail the test by panicking, with the reason"
)]

mod common;

use common::*;
use rtflight_runtime::InputPort;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// The benchmarks run SCHED_FIFO loops that take both cores (a back-to-back ring at the
/// chain's priority, cyclictest at the plant's); a real-time flight beside them is starved
/// for hundreds of milliseconds and measures the benchmark, not itself. Tests that run
/// either hold this lock, so they take turns.
static CORES: Mutex<()> = Mutex::new(());

fn exclusive_cores() -> MutexGuard<'static, ()> {
    // A test that failed while holding the lock leaves it poisoned; the cores are free again.
    CORES
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn a_stale_input_is_withheld_from_the_stage_and_counted_once() {
    let vehicle = format!("tstale{}", std::process::id());
    let node = rtflight_msg::create_node(&vehicle, "rtflight-test-stale").unwrap();
    let publisher = rtflight_msg::publisher::<rtflight_msg::Imu>(&node, &vehicle, "imu").unwrap();
    let input: rtflight_runtime::Input<rtflight_msg::Imu> =
        rtflight_runtime::ports::subscribe_standalone(&node, &vehicle, "imu").unwrap();
    let header = rtflight_msg::Header {
        step: 7,
        ..rtflight_msg::Header::default()
    };
    rtflight_msg::send(&publisher, header, &rtflight_laws::model::ImuSet::default()).unwrap();
    let (_, received) = input.drain().expect("sample");
    let inputs: [&dyn InputPort; 1] = [&input];
    let limit = [12_500_000u64];
    // A fake clock: just within the deadline, then past it, then still past it.
    assert_eq!(
        rtflight_runtime::stage::mark_stale(&inputs, &limit, received + 12_500_000),
        0
    );
    assert!(input.fresh_sample().is_some());
    assert_eq!(
        rtflight_runtime::stage::mark_stale(&inputs, &limit, received + 12_500_001),
        1
    );
    assert!(
        input.fresh_sample().is_none(),
        "a stale sample reached the stage"
    );
    assert!(input.sample_any_age().is_some_and(|s| s.step == 7));
    assert_eq!(
        rtflight_runtime::stage::mark_stale(&inputs, &limit, received + 50_000_000),
        0,
        "counted twice"
    );
    assert_eq!(input.stale_events(), 1);
    // A new sample makes it fresh again.
    rtflight_msg::send(
        &publisher,
        rtflight_msg::Header { step: 8, ..header },
        &rtflight_laws::model::ImuSet::default(),
    )
    .unwrap();
    let (_, again) = input.drain().expect("sample");
    assert_eq!(
        rtflight_runtime::stage::mark_stale(&inputs, &limit, again + 1),
        0
    );
    assert_eq!(input.fresh_sample().map(|s| s.step), Some(8));
    drop(input);
    drop(publisher);
    drop(node);
    remove_management_file(&vehicle);
}

#[test]
fn the_report_files_are_valid_and_the_interval_logs_add_up_to_the_summary() {
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let _cores = exclusive_cores();
    let (vehicle, config) = unique_config("report", &[]);
    let dir = config.parent().unwrap().join("report");
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--realtime",
            "--duration",
            "3",
            "--json",
            "--report",
            dir.to_str().unwrap(),
        ],
    );
    let out = stack.wait(Duration::from_secs(90));
    // Three seconds do not complete the mission, but the run ended as asked (--duration):
    // exit status 0, and the report is written.
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let latency = &summary["latency"];
    for role in [
        "plant",
        "estimator",
        "commander",
        "position",
        "attitude",
        "mixer",
        "actuator",
    ] {
        assert!(
            latency["processes"][role]["metrics"]["compute"]["count"]
                .as_u64()
                .unwrap()
                > 0,
            "{role}"
        );
        let log = std::fs::read(dir.join(format!("{role}.hlog"))).unwrap();
        let mut totals: std::collections::BTreeMap<String, u64> = Default::default();
        let mut deserializer = Deserializer::new();
        for entry in IntervalLogIterator::new(&log) {
            if let Ok(LogEntry::Interval(h)) = entry {
                let bytes = base64_decode(h.encoded_histogram());
                let decoded: hdrhistogram::Histogram<u64> =
                    deserializer.deserialize(&mut bytes.as_slice()).unwrap();
                *totals
                    .entry(h.tag().map(|t| t.as_str().to_owned()).unwrap_or_default())
                    .or_default() += decoded.len();
            }
        }
        let metrics = latency["processes"][role]["metrics"].as_object().unwrap();
        assert!(!metrics.is_empty());
        for (name, p) in metrics {
            assert_eq!(
                totals.get(name).copied().unwrap_or(0),
                p["count"].as_u64().unwrap(),
                "{role} {name}: intervals do not add up"
            );
        }
    }
    let e2e = &latency["end_to_end"]["e2e.imu_to_actuator"];
    // 3 s at 400 Hz is 1200 outputs; a loaded machine skips steps, so only ask for some.
    assert!(e2e["count"].as_u64().unwrap() > 100, "{e2e}");
    assert!(e2e["p50_us"].as_f64().unwrap() > 0.0);
    for plot in ["latency_percentiles.svg", "jitter_over_time.svg"] {
        let svg = std::fs::read_to_string(dir.join(plot)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<polyline"),
            "{plot} has no lines"
        );
    }
    let flight: serde_json::Value = serde_json::from_str(out.stdout.trim()).unwrap();
    assert_eq!(flight["mode"], "realtime");
    assert!(flight["latency"]["end_to_end"].is_object());
    drop(stack);
}

/// Standard base64 (the `.hlog` histogram encoding).
fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let bytes: Vec<u8> = s
        .bytes()
        .filter(|c| *c != b'=' && !c.is_ascii_whitespace())
        .collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let v: Vec<u32> = chunk.iter().map(|c| u32::from(value(*c))).collect();
        let n = v.iter().fold(0u32, |acc, x| (acc << 6) | x) << (6 * (4 - v.len()));
        let b = n.to_be_bytes();
        out.extend_from_slice(&b[1..v.len()]);
    }
    out
}

/// Runs `rtflight bench <args> --json` on a vehicle of its own (so that no iceoryx2 file of
/// the default one is left behind) and returns its JSON; fails the test if it fails.
fn bench_json(tag: &str, args: &[&str]) -> serde_json::Value {
    require_stack_binaries();
    let _cores = exclusive_cores();
    let (vehicle, config) = unique_config(tag, &[]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("bench")
        .args(args)
        .args(["--json", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    remove_management_file(&vehicle);
    // The test's config directory goes too, whatever the outcome.
    if let Some(dir) = config.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn bench_latency_runs_end_to_end_and_prints_every_field() {
    let v = bench_json("benchlat", &["latency", "--duration", "2"]);
    let r = &v["idle"];
    for (section, key) in [
        ("cyclictest", "latency"),
        ("iceoryx2_ping_pong", "one_way"),
        ("iceoryx2_ping_pong_paced", "one_way"),
        ("iceoryx2_ring", "lap"),
        ("iceoryx2_ring_paced", "lap"),
        ("udp_loopback", "one_way"),
        ("futex_floor", "one_way"),
        ("futex_floor_paced", "one_way"),
        ("stack", "plant_timer_jitter"),
        ("stack", "end_to_end"),
    ] {
        assert!(
            r[section][key].is_object(),
            "missing {section}.{key} in {v}"
        );
    }
    for p in ["p50_us", "p90_us", "p99_us", "p99_9_us", "max_us"] {
        assert!(r["cyclictest"]["latency"][p].as_f64().is_some(), "{p}");
        assert!(r["iceoryx2_ring"]["lap"][p].as_f64().is_some(), "{p}");
    }
    assert_eq!(r["iceoryx2_ring"]["hops"], 4);
    // The paced ring starts one lap per physics period (800 Hz: 1250 µs), not back to back:
    // at most 2 s of periods and the warm-up, where a free-running ring laps tens of thousands.
    let paced = &r["iceoryx2_ring_paced"];
    assert_eq!(paced["hops"], 4);
    assert_eq!(paced["period_us"], 1250);
    let laps = paced["laps"].as_u64().unwrap();
    assert!(laps > 500 && laps <= 1600 + 10, "{laps} paced laps in 2 s");
    // So does the paced ping-pong.
    let ping = &r["iceoryx2_ping_pong_paced"];
    assert_eq!(ping["period_us"], 1250);
    let trips = ping["round_trips"].as_u64().unwrap();
    assert!(
        trips > 500 && trips <= 1600 + 10,
        "{trips} paced round trips in 2 s"
    );
    // And so does the paced futex floor, the baseline of the stack's (paced) hop.
    let floor = &r["futex_floor_paced"];
    assert_eq!(floor["period_us"], 1250);
    let trips = floor["round_trips"].as_u64().unwrap();
    assert!(
        trips > 500 && trips <= 1600 + 10,
        "{trips} paced futex round trips in 2 s"
    );
    // Every ratio is like for like: the stack against paced baselines, back to back against
    // back to back; none of the stack against a back-to-back baseline is left.
    let expected = [
        "stack_plant_jitter_p99_over_cyclictest_p99",
        "stack_e2e_p99_over_paced_ring_p99",
        "stack_e2e_p50_over_paced_ring_p50",
        "framework_overhead_per_hop_over_paced_hop_p50_us",
        "stack_hop_over_paced_futex_floor_p50",
        "iceoryx2_paced_hop_over_paced_futex_floor_p50",
        "iceoryx2_hop_over_futex_floor_p50",
        "udp_over_iceoryx2_one_way_p50",
        "paced_futex_floor_over_back_to_back_p50",
    ];
    let mut names: Vec<&str> = r["ratios"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    names.sort_unstable();
    let mut want = expected.to_vec();
    want.sort_unstable();
    assert_eq!(names, want);
    for ratio in expected {
        assert!(
            r["ratios"][ratio].as_f64().is_some_and(f64::is_finite),
            "{ratio}: {}",
            r["ratios"]
        );
    }
    assert!(r["cyclictest"]["tool"].as_str().is_some());
    // The floor is a real measurement: thousands of round trips, none of them free.
    assert!(r["futex_floor"]["round_trips"].as_u64().unwrap() > 100);
    assert!(r["futex_floor"]["one_way"]["min_us"].as_f64().unwrap() > 0.0);
    // Its shared file is gone (no other test runs the benchmark).
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("rtflight-bench-futex-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn top_against_a_running_stack_prints_every_process() {
    let _cores = exclusive_cores();
    let (vehicle, config) = unique_config("top", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--duration", "15"]);
    stack.wait_until_flying(Duration::from_secs(30));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args([
            "top",
            "--config",
            config.to_str().unwrap(),
            "--iterations",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.rsplit("rtflight top").next().unwrap();
    for (pid, cmd) in stack.primaries() {
        let role = cmd
            .split("rtflight-")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .unwrap();
        let line = last
            .lines()
            .find(|l| l.starts_with(role))
            .unwrap_or_else(|| panic!("{role} missing:\n{text}"));
        assert!(
            line.contains(&pid.to_string()),
            "{role} line lacks pid {pid}: {line}"
        );
        assert!(line.contains("running"), "{line}");
    }
    assert_eq!(
        last.lines().filter(|l| l.contains("running")).count(),
        7,
        "{text}"
    );
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(143));
}

/// `bench stack` puts the lockstep stack's CPU per step beside the lap of a raw iceoryx2 ring
/// with as many hops as a step takes, and says which hop count it used.
#[test]
fn bench_stack_reports_the_lockstep_step_against_a_raw_ring() {
    let v = bench_json("benchstack", &["stack", "--runs", "1"]);
    assert_eq!(v["ring_hops"], 5, "{v}");
    // Placed as lockstep runs: the default takes no priority.
    assert_eq!(v["ring_priority"], 0, "{v}");
    for key in [
        "lockstep_step_over_ring_lap",
        "lockstep_cpu_per_step_us",
        "lockstep_cpu_per_step_with_startup_us",
        "ring_lap_p50_us",
        "ring_fifo_lap_p50_us",
        "ratio_in_process_to_multi_process",
    ] {
        assert!(
            v[key].as_f64().is_some_and(|x| x.is_finite() && x > 0.0),
            "{key}: {v}"
        );
    }
    // The ratio is what the two figures say.
    let ratio =
        v["lockstep_cpu_per_step_us"].as_f64().unwrap() / v["ring_lap_p50_us"].as_f64().unwrap();
    assert!((ratio - v["lockstep_step_over_ring_lap"].as_f64().unwrap()).abs() < 1e-9);
    // Start-up and shut-down are taken out of the per-step figure (a short flight's CPU
    // is some 1000 µs per step): once flying, a step costs less than the whole run's average.
    assert!(
        v["lockstep_cpu_per_step_us"].as_f64().unwrap()
            < v["lockstep_cpu_per_step_with_startup_us"].as_f64().unwrap(),
        "{v}"
    );
    // The context switches are counted, per step and per lap: each of the ring's five
    // processes sleeps once a lap, and the plant, estimator, attitude loop and mixer once
    // a step, so neither count is below four (a count that read nothing would be 0 or NaN).
    for key in [
        "lockstep_context_switches_per_step",
        "ring_context_switches_per_lap",
    ] {
        assert!(
            v[key].as_f64().is_some_and(|x| x.is_finite() && x >= 4.0),
            "{key}: {v}"
        );
    }
}
