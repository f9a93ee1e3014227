//! Fault injection and supervision (faults.md), launching the real binaries: every control
//! role killed mid-mission recovers and the run repeats byte for byte; a stopped role is
//! found hung and restarted; a role past its restart limit is given up and the vehicle lands;
//! the launcher's death lands the vehicle (real time) or ends the stack (lockstep); a crashed
//! stack leaves nothing the next flight cannot clean; a restart keeps its core and priority;
//! warm restarts beat cold ones. Every test leaves no process and no shared memory behind.

#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::panic,
    reason = "test helpers: a failed expect is a failed test, with the reason in the message"
)]

mod common;

use common::{
    Stack, assert_nothing_left, chaos, heavy, json, leftover_shm, paper, repo, unique_config,
};
use std::time::Duration;

/// The restartable roles, in name order (a kill of each).
const RESTARTABLE_ROLES: [&str; 6] = [
    "actuator",
    "attitude",
    "commander",
    "estimator",
    "mixer",
    "position",
];

fn roles_of(v: &serde_json::Value) -> Vec<String> {
    v["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["role"].as_str().unwrap().to_owned())
        .collect()
}

#[test]
fn each_control_role_killed_once_in_lockstep_recovers_and_the_run_repeats_byte_for_byte() {
    let _one = heavy();
    let dir = common::temp_dir("chaos-repeat");
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    let mut runs = Vec::new();
    for path in [&a, &b] {
        let (out, v) = chaos(
            "chaosrepeat",
            &[],
            &[
                "--mission",
                &paper(),
                "--kills",
                "6",
                "--seed",
                "7",
                "--json",
                "--truth-csv",
                path.to_str().unwrap(),
            ],
        );
        assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
        runs.push(v);
    }
    let v = &runs[0];
    assert_eq!(v["completed"], true, "{v:#}");
    assert_eq!(v["crashes"], 0, "{v:#}");
    assert_eq!(v["leaks"], 0, "{v:#}");
    let mut roles = roles_of(v);
    roles.sort();
    assert_eq!(roles, RESTARTABLE_ROLES);
    for role in &roles {
        assert_eq!(v["restarts"][role], 1, "{role}: {v:#}");
    }
    for f in v["faults"].as_array().unwrap() {
        let deviation = f["max_deviation_m"].as_f64().unwrap();
        assert!(
            deviation <= 0.5,
            "{}: deviation {deviation} m during the recovery",
            f["role"]
        );
        assert!(f["detected_after_us"].as_f64().unwrap() > 0.0, "{f}");
        assert!(f["first_output_after_ms"].as_f64().is_some(), "{f}");
        assert!(f["step"].as_u64().is_some(), "{f}");
        // Down for the 20 ms (16 steps) of downtime: no output from it for at least that.
        let steps = f["output_gap_steps"]
            .as_u64()
            .unwrap_or_else(|| panic!("no gap: {f}"));
        assert!(steps >= 16, "{f}");
    }
    // Same configuration, mission and seed: the same faults at the same steps, the same bytes.
    assert_eq!(roles_of(&runs[0]), roles_of(&runs[1]));
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ta.len() > 100_000);
    assert!(ta == tb, "two chaos runs with the same seed differ");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_chaos_run_without_faults_is_byte_identical_to_the_in_process_reference() {
    let _one = heavy();
    let dir = common::temp_dir("chaos-none");
    let (a, b) = (dir.join("chaos.csv"), dir.join("sim.csv"));
    let (out, v) = chaos(
        "chaosnone",
        &[],
        &[
            "--mission",
            &paper(),
            "--kills",
            "0",
            "--json",
            "--truth-csv",
            a.to_str().unwrap(),
        ],
    );
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(v["faults"].as_array().unwrap().len(), 0);
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args(["sim", "--mission", &paper(), "--truth-csv"])
        .arg(&b)
        .output()
        .unwrap();
    assert!(sim.status.success());
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_stopped_role_is_found_hung_killed_and_restarted() {
    let _one = heavy();
    let (out, v) = chaos(
        "chaosstop",
        &[],
        &[
            "--mission",
            &paper(),
            "--kills",
            "1",
            "--roles",
            "attitude",
            "--signal",
            "stop",
            "--json",
        ],
    );
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let f = &v["faults"][0];
    assert_eq!(f["signal"], "stop");
    assert!(
        f["exit"].as_str().unwrap().contains("hung"),
        "{f}\n{}",
        out.stderr
    );
    assert!(out.stderr.contains("is stopped: hung"), "{}", out.stderr);
    // Found by the liveness deadline (50 ms after its last heartbeat, which came at most a
    // tick of 10 ms before the signal), not by a death (a few ms).
    assert!(f["detected_after_us"].as_f64().unwrap() >= 35_000.0, "{f}");
    assert_eq!(v["restarts"]["attitude"], 1);
    assert_eq!(v["completed"], true);
}

/// Each fault of a `--signal segv` chaos run killed its target by SIGSEGV, and the JSON counts
/// them planned, injected and effective (the Rust runtime's own handler once let the first
/// SIGSEGV pass: one fault injected of eight, and nothing died).
fn assert_every_segv_killed(out: &common::Finished, v: &serde_json::Value, planned: u64) {
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(v["planned_faults"], planned, "{v:#}");
    assert_eq!(v["injected_faults"], planned, "{v:#}");
    assert_eq!(v["effective_faults"], planned, "{v:#}");
    assert_eq!(v["ineffective_faults"].as_array().map(Vec::len), Some(0));
    for f in v["faults"].as_array().unwrap() {
        assert_eq!(f["signal"], "segv");
        assert!(f["exit"].as_str().unwrap().contains("SIGSEGV"), "{f}");
        // The role's output stopped, and came back: an 800 Hz consumer missed some (a
        // 100 Hz one may not: a spare takes over within about one of its periods).
        let gap = f["output_gap_ms"]
            .as_f64()
            .unwrap_or_else(|| panic!("no output gap: {f}"));
        assert!(gap > 0.0 && gap < 1000.0, "{f}");
        let missed = f["missed_outputs"].as_u64().unwrap();
        if f["role"] != "position" {
            assert!(missed >= 1, "{f}");
        }
    }
    assert_eq!(v["completed"], true);
}

#[test]
fn segv_kills_its_target_as_a_memory_fault_would_in_lockstep_and_in_real_time() {
    let _one = heavy();
    let args = [
        "--mission",
        &paper(),
        "--kills",
        "3",
        "--roles",
        "mixer,attitude,position",
        "--signal",
        "segv",
        "--seed",
        "31",
    ];
    let (out, v) = chaos("chaossegv", &[], &[&args[..], &["--json"]].concat());
    assert_every_segv_killed(&out, &v, 3);
    assert_eq!(v["mode"], "lockstep");
    let (out, v) = chaos(
        "chaossegvrt",
        &[],
        &[&args[..], &["--realtime", "--json"]].concat(),
    );
    assert_every_segv_killed(&out, &v, 3);
    assert_eq!(v["mode"], "realtime");
}

#[test]
fn in_real_time_a_stopped_process_is_restarted_from_a_spare_and_the_flight_goes_on() {
    let _one = heavy();
    let (vehicle, config) = unique_config("rtstop", &[]);
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--realtime", "--duration", "24", "--json"],
    );
    stack.wait_until_airborne(Duration::from_secs(60));
    let pid = stack.primary("position").expect("position process");
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    let out = stack.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["restarts"]["position"], 1, "{}", out.stderr);
    let r = &v["recoveries"][0];
    assert_eq!(r["role"], "position");
    assert_eq!(r["signal"], "hang");
    assert!(r["first_output_after_ms"].as_f64().is_some(), "{r}");
    assert!(
        out.stderr
            .contains(&format!("(pid {pid}) sent no heartbeat")),
        "{}",
        out.stderr
    );
    assert_nothing_left(&stack);
}

#[test]
fn past_its_restart_limit_a_role_is_given_up_the_vehicle_lands_and_the_run_names_it() {
    let _one = heavy();
    let (vehicle, config) = unique_config("giveup", &[("max_restarts", "0")]);
    let mut stack = Stack::fly(&vehicle, &config, &["--json"]);
    stack.wait_until_airborne(Duration::from_secs(60));
    let pid = stack.primary("position").expect("position process");
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(1), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["given_up"]["role"], "position", "{v:#}");
    assert!(
        v["failure"]
            .as_str()
            .unwrap()
            .contains("gave up on rtflight-position"),
        "{v:#}"
    );
    assert!(out.stderr.contains("giving up on rtflight-position"));
    // The vehicle failsafe: the commander lands; the attitude loop descends level.
    assert_eq!(v["failsafe_events"]["commander: failsafe mode"], 1, "{v:#}");
    assert_eq!(v["failsafe_events"]["attitude: level descent"], 1, "{v:#}");
    assert_eq!(v["landed"], true, "{v:#}");
    assert_eq!(v["completed"], false);
    assert_nothing_left(&stack);
}

#[test]
fn after_kill_9_of_the_whole_stack_the_next_flight_cleans_up_and_completes() {
    let _one = heavy();
    let (vehicle, config) = unique_config("crashall", &[]);
    let mut crashed = Stack::fly(&vehicle, &config, &["--mission", &paper()]);
    crashed.wait_until_flying(Duration::from_secs(30));
    let launcher = crashed.pid();
    // SAFETY: kill(2) on the launcher this test started, then on its children.
    unsafe { libc::kill(launcher, libc::SIGKILL) };
    for (pid, _) in crashed.children() {
        // SAFETY: as above.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    }
    let _ = crashed.wait(Duration::from_secs(10));
    for _ in 0..250 {
        if crashed.children().is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        !leftover_shm(&vehicle).is_empty(),
        "a killed stack left nothing: the test cannot tell"
    );
    // No manual clean-up: the next flight removes what the dead nodes left and flies.
    let mut next = Stack::fly(&vehicle, &config, &["--mission", &paper(), "--json"]);
    let out = next.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(json(&out)["completed"], true);
    assert_nothing_left(&next);
}

#[test]
fn a_live_stack_of_the_same_vehicle_still_refuses_a_second_one() {
    let _one = heavy();
    let (vehicle, config) = unique_config("twice", &[]);
    let mut first = Stack::fly(&vehicle, &config, &["--realtime", "--duration", "8"]);
    first.wait_until_flying(Duration::from_secs(30));
    let mut second = Stack::fly(&vehicle, &config, &["--realtime"]);
    let out = second.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}\n{}", out.stdout, out.stderr);
    assert!(out.stderr.contains("is already running"), "{}", out.stderr);
    let out = first.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&first);
    drop(second);
}

/// (allowed cores, scheduling policy, real-time priority) of `pid`, from `/proc`.
fn placement(pid: i32) -> (String, u64, u64) {
    placement_of(&format!("/proc/{pid}"))
}

/// The placement of `pid`'s wake-up alarm thread, once it has one.
fn alarm_placement(pid: i32) -> Option<(String, u64, u64)> {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .ok()?
        .flatten()
        .find(|t| {
            std::fs::read_to_string(t.path().join("comm"))
                .is_ok_and(|c| c.trim() == "rtflight-alarm")
        })
        .map(|t| placement_of(&t.path().to_string_lossy()))
}

/// Cores, policy and real-time priority of the process or thread at `/proc` path `dir`.
fn placement_of(dir: &str) -> (String, u64, u64) {
    let status = std::fs::read_to_string(format!("{dir}/status")).unwrap();
    let cores = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .unwrap()
        .trim()
        .to_owned();
    let stat = std::fs::read_to_string(format!("{dir}/stat")).unwrap();
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .unwrap()
        .1
        .split_whitespace()
        .collect();
    // After the command: state is field 3, rt_priority 40 and policy 41 (proc(5)).
    let rt_priority = fields[40 - 3].parse().unwrap();
    let policy = fields[41 - 3].parse().unwrap();
    (cores, policy, rt_priority)
}

#[test]
fn a_restarted_process_keeps_its_core_and_priority() {
    let _one = heavy();
    let (vehicle, config) = unique_config("placement", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--duration", "12"]);
    stack.wait_until_flying(Duration::from_secs(30));
    let before = stack.primary("attitude").expect("attitude process");
    let placed = placement(before);
    // Its wake-up alarm at the lowest real-time priority, on every core the stack may use:
    // it never preempts a loop, ordinary work never delays a timeout, and a busy core 0
    // does not hold it back.
    let alarm = (placement_of("/proc/self").0, 1, 1);
    assert_eq!(alarm_placement(before), Some(alarm.clone()));
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(before, libc::SIGKILL) };
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let after = loop {
        match stack.primary("attitude") {
            Some(pid)
                if pid != before
                    && placement(pid) == placed
                    && alarm_placement(pid) == Some(alarm.clone()) =>
            {
                break pid;
            }
            _ if std::time::Instant::now() > deadline => {
                panic!(
                    "no restarted attitude process with {placed:?} and its alarm at {alarm:?}: {:?}",
                    stack
                        .primary("attitude")
                        .map(|p| (p, placement(p), alarm_placement(p)))
                )
            }
            _ => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    assert_ne!(after, before);
    // SCHED_FIFO (policy 1) at the configured priority 80, on core 0.
    assert_eq!(placed, ("0".to_owned(), 1, 80));
    let out = stack.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}

/// `[runtime] lockstep_priority` runs every process of a lockstep stack at that one SCHED_FIFO
/// priority (by default lockstep takes none), and the flight runs to its end as usual.
#[test]
fn lockstep_priority_puts_the_whole_lockstep_stack_at_one_fifo_priority() {
    let _one = heavy();
    let (vehicle, config) = unique_config("lockfifo", &[("lockstep_priority", "1")]);
    let long = repo("config/missions/long.toml");
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--mission", long.to_str().unwrap(), "--duration", "150"],
    );
    stack.wait_until_flying(Duration::from_secs(30));
    for role in rtflight_laws::schedule::Role::ALL.map(|r| r.name()) {
        let pid = stack
            .primary(role)
            .unwrap_or_else(|| panic!("no {role} process"));
        // SCHED_FIFO (policy 1) at 1 on the configured core 0, whatever the role's own
        // real-time priority.
        assert_eq!(placement(pid), ("0".to_owned(), 1, 1), "{role}");
    }
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}

#[test]
fn warm_restarts_deviate_less_than_cold_ones() {
    let _one = heavy();
    let args = [
        "--mission",
        &paper(),
        "--kills",
        "4",
        "--roles",
        "position,attitude",
        "--seed",
        "3",
        "--json",
    ];
    let worst = |v: &serde_json::Value| {
        v["faults"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["max_deviation_m"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    let (warm_out, warm) = chaos("warm", &[], &args);
    let (cold_out, cold) = chaos("cold", &[("warm_restart", "false")], &args);
    assert_eq!(warm_out.code, Some(0), "{}", warm_out.stderr);
    assert!(
        warm["faults"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["warm"] == true),
        "{warm:#}"
    );
    assert!(
        cold["faults"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["warm"] == false),
        "{cold:#}"
    );
    assert!(
        cold_out.stderr.contains("cold restart"),
        "{}",
        cold_out.stderr
    );
    println!(
        "largest deviation during a recovery: warm {:.3} m, cold {:.3} m",
        worst(&warm),
        worst(&cold)
    );
    assert!(
        worst(&warm) < worst(&cold),
        "warm {} m is not below cold {} m",
        worst(&warm),
        worst(&cold)
    );
}

#[test]
fn when_the_launcher_dies_in_real_time_the_vehicle_lands_and_the_stack_shuts_itself_down() {
    let _one = heavy();
    let (vehicle, config) = unique_config("orphanrt", &[]);
    let dir = config.parent().unwrap().to_path_buf();
    let csv = dir.join("orphan.csv");
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--realtime", "--truth-csv", csv.to_str().unwrap()],
    );
    stack.wait_until_airborne(Duration::from_secs(60));
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(stack.pid(), libc::SIGKILL) };
    let _ = stack.wait(Duration::from_secs(10));
    let deadline = std::time::Instant::now() + Duration::from_secs(90);
    while !stack.children().is_empty() {
        assert!(
            std::time::Instant::now() < deadline,
            "the orphaned stack is still running: {:?}",
            stack.children()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let rows = common::trajectory_rows(&csv);
    let highest = rows.iter().map(|r| -r[3]).fold(0.0, f64::max);
    let last = rows.last().unwrap();
    assert!(highest > 1.5, "it never flew: {highest} m");
    assert!(-last[3] < 0.1, "ended {} m above the ground", -last[3]);
    assert_nothing_left(&stack);
}

#[test]
fn when_the_launcher_dies_in_lockstep_every_process_exits_at_once() {
    let _one = heavy();
    let (vehicle, config) = unique_config("orphanls", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &[]);
    stack.wait_until_flying(Duration::from_secs(30));
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(stack.pid(), libc::SIGKILL) };
    let _ = stack.wait(Duration::from_secs(10));
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while !stack.children().is_empty() {
        assert!(
            std::time::Instant::now() < deadline,
            "processes outlived their flight: {:?}",
            stack.children()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_nothing_left(&stack);
}

#[test]
fn chaos_refuses_what_it_cannot_do_with_a_reason() {
    let mut vehicle = String::new();
    for (args, expected) in [
        (vec!["--roles", "plant"], "the plant is the simulated world"),
        (
            vec!["--roles", "pilot"],
            "\"pilot\" is not a valid role (expected \"plant\"",
        ),
        (
            vec!["--signal", "hup"],
            "\"hup\" is not a valid fault signal (expected \"kill\", \"stop\", \"segv\" or \"corrupt\")",
        ),
        (
            vec!["--mission", &paper(), "--kills", "500"],
            "faults do not fit",
        ),
        (
            vec!["--signal", "corrupt", "--roles", "mixer"],
            "the mixer has no active standby to compare with",
        ),
        (
            vec!["--signal", "corrupt", "--realtime"],
            "that check runs in lockstep",
        ),
    ] {
        let (v, config) = unique_config("chaosbad", &[]);
        vehicle = v;
        let mut stack = Stack::chaos(&vehicle, &config, &args);
        let out = stack.wait(Duration::from_secs(60));
        assert_eq!(out.code, Some(2), "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(expected), "{args:?}: {}", out.stderr);
        assert!(stack.children().is_empty());
    }
    assert!(leftover_shm(&vehicle).is_empty());
}

/// Every restartable role with an active standby (`[runtime.<role>] standby = "active"`).
const ALL_STANDBY: [(&str, &str); 6] = [
    ("[runtime.estimator] standby", "\"active\""),
    ("[runtime.position] standby", "\"active\""),
    ("[runtime.attitude] standby", "\"active\""),
    ("[runtime.mixer] standby", "\"active\""),
    ("[runtime.actuator] standby", "\"active\""),
    ("[runtime.commander] standby", "\"active\""),
];

#[test]
fn with_active_standbys_each_kill_in_lockstep_costs_no_step_and_the_flight_equals_the_reference() {
    let _one = heavy();
    let dir = common::temp_dir("standby-lockstep");
    let (a, b) = (dir.join("chaos.csv"), dir.join("sim.csv"));
    let (vehicle, config) = unique_config("standbyls", &ALL_STANDBY);
    let mut stack = Stack::chaos(
        &vehicle,
        &config,
        &[
            "--mission",
            &paper(),
            "--kills",
            "6",
            "--seed",
            "3",
            "--json",
            "--truth-csv",
            a.to_str().unwrap(),
        ],
    );
    let out = stack.wait(Duration::from_secs(300));
    assert_nothing_left(&stack);
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["completed"], true, "{v:#}");
    assert_eq!(
        (v["crashes"].as_u64(), v["leaks"].as_u64()),
        (Some(0), Some(0))
    );
    assert_eq!(v["effective_faults"], 6, "{v:#}");
    assert_eq!(v["standby_takeovers"], 6, "{v:#}");
    // The standbys that joined after each kill ran in step with their survivors.
    assert_eq!(v["replica_divergences"], 0, "{v:#}");
    let mut roles = roles_of(&v);
    roles.sort();
    assert_eq!(roles, RESTARTABLE_ROLES);
    for f in v["faults"].as_array().unwrap() {
        assert_eq!(f["standby_took_over"], true, "{f}");
        assert!(f["exit"].as_str().unwrap().contains("SIGKILL"), "{f}");
        // Not one output of the role was missed, and no consumer failed safe.
        assert_eq!(f["missed_outputs"], 0, "{f}");
        assert!(f["failsafe"].is_null(), "{f}");
        assert_eq!(f["max_deviation_m"].as_f64(), Some(0.0), "{f}");
    }
    assert!(
        v["failsafe_events"]
            .as_object()
            .is_none_or(|m| m.is_empty()),
        "{v:#}"
    );
    // Six processes killed, and the flight is the fault-free one, byte for byte.
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args(["sim", "--mission", &paper(), "--config"])
        .arg(&config)
        .arg("--truth-csv")
        .arg(&b)
        .output()
        .unwrap();
    assert!(sim.status.success());
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ta.len() > 100_000);
    assert!(
        ta == tb,
        "a chaos run with active standbys differs from the reference"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_silent_fault_in_one_replica_is_seen_by_the_divergence_check() {
    let _one = heavy();
    // A state bit of the estimator (stateful) and an output bit of the mixer (stateless).
    let (out, v) = chaos(
        "standbycorrupt",
        &ALL_STANDBY,
        &[
            "--mission",
            &paper(),
            "--kills",
            "2",
            "--roles",
            "estimator,mixer",
            "--signal",
            "corrupt",
            "--seed",
            "5",
            "--json",
        ],
    );
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(v["completed"], true, "{v:#}");
    assert_eq!(v["effective_faults"], 2, "{v:#}");
    assert!(v["replica_divergences"].as_u64().unwrap() >= 2, "{v:#}");
    for f in v["faults"].as_array().unwrap() {
        assert_eq!(f["signal"], "corrupt");
        // Nothing died: the fault is silent.
        assert_eq!(f["exit"], "", "{f}");
        let d = &f["divergence"];
        assert!(
            d["step"].as_u64().unwrap() >= f["step"].as_u64().unwrap(),
            "{f}"
        );
        assert!(d["topic"].is_string(), "{f}");
    }
    assert!(
        out.stderr
            .contains("replica divergence: the two instances'"),
        "{}",
        out.stderr
    );
    // Every role ran on: no restart.
    for role in ["estimator", "mixer"] {
        assert_eq!(v["restarts"][role], 0, "{v:#}");
    }
}

#[test]
fn in_real_time_an_active_standby_flies_on_when_its_twin_dies() {
    let _one = heavy();
    let (out, v) = chaos(
        "standbyrt",
        &ALL_STANDBY,
        &[
            "--mission",
            &paper(),
            "--kills",
            "3",
            "--roles",
            "estimator,attitude,mixer",
            "--signal",
            "segv",
            "--seed",
            "31",
            "--realtime",
            "--json",
        ],
    );
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(v["mode"], "realtime");
    assert_eq!(v["completed"], true, "{v:#}");
    assert_eq!(v["effective_faults"], 3, "{v:#}");
    assert_eq!(v["standby_takeovers"], 3, "{v:#}");
    for f in v["faults"].as_array().unwrap() {
        assert_eq!(f["standby_took_over"], true, "{f}");
        assert!(f["exit"].as_str().unwrap().contains("SIGSEGV"), "{f}");
        // The output went on: its gap is measured (the figures are the benchmark's).
        assert!(f["output_gap_ms"].as_f64().is_some(), "{f}");
        assert!(
            out.stderr.contains("warm restart") || f["role"] == "mixer",
            "{}",
            out.stderr
        );
    }
}
