//! The multi-process stack, launched as a user launches it (`rtflight fly`), with the real
//! processes. Each test flies its own vehicle name, so tests run in parallel, and every test
//! checks that no process and no shared memory of its stack is left behind.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers in this file fail the test by panicking, with the reason"
)]

mod common;

use common::*;
use std::time::Duration;

#[test]
fn paper_and_survey_missions_fly_to_completion_in_lockstep() {
    let _heavy = heavy();
    for mission in ["paper", "survey"] {
        let (vehicle, config) = unique_config(&format!("lockstep{mission}"), &[]);
        let path = repo(&format!("config/missions/{mission}.toml"));
        let mut stack = Stack::fly(
            &vehicle,
            &config,
            &["--json", "--mission", path.to_str().unwrap()],
        );
        let out = stack.wait(Duration::from_secs(180));
        assert_eq!(
            out.code,
            Some(0),
            "{mission}: stdout {}\nstderr {}",
            out.stdout,
            out.stderr
        );
        let v = json(&out);
        assert_eq!(v["completed"], true, "{v}");
        assert_eq!(v["mode"], "lockstep");
        assert_eq!(v["waypoints_reached"], v["waypoints_total"]);
        // Launch → every process ready → the first armable status, in that order.
        let ready = v["startup_ms"]["ready"].as_f64().unwrap();
        let armable = v["startup_ms"]["ready_to_arm"].as_f64().unwrap();
        assert!(ready > 0.0 && armable >= ready && armable < 60_000.0, "{v}");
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
                v["processes"][role]["cpu_time_s"].as_f64().is_some(),
                "{role} missing in {v}"
            );
            assert!(v["processes"][role]["max_rss_kib"].as_u64().unwrap() > 0);
            // Every process sleeps between its steps: thousands of context switches.
            assert!(
                v["processes"][role]["context_switches"].as_u64().unwrap() > 100,
                "{role}: {v}"
            );
        }
        if mission == "survey" {
            assert_eq!(v["landed"], true, "{v}");
            assert!(
                v["final_position_error_m"].as_f64().unwrap() < common::LANDING_TOLERANCE_M,
                "{v}"
            );
        } else {
            assert!(
                v["final_position_error_m"].as_f64().unwrap() < common::LANDING_TOLERANCE_M,
                "{v}"
            );
        }
        assert_nothing_left(&stack);
        // The last one out removed iceoryx2's management file as well: nothing of the
        // vehicle is left in /dev/shm (the test's own clean-up has not run yet).
        assert_eq!(
            rtflight_msg::shm_files(&vehicle, rtflight_msg::ShmFiles::All),
            Vec::<String>::new()
        );
    }
}

/// Flies the paper mission in lockstep on the default configuration — with its own setpoint
/// generation ("v1.6.5"), or with `trajectory` in its place — and asserts its trajectory is
/// byte-identical to `rtflight sim`'s; returns it.
fn assert_lockstep_is_the_reference(tag: &str, trajectory: Option<&str>) -> String {
    assert_mission_in_lockstep_is_the_reference(tag, "paper", trajectory)
}

/// [`assert_lockstep_is_the_reference`] for the shipped mission `name`.
fn assert_mission_in_lockstep_is_the_reference(
    tag: &str,
    name: &str,
    trajectory: Option<&str>,
) -> String {
    assert_configured_lockstep_is_the_reference(tag, name, trajectory, &[])
}

/// [`assert_mission_in_lockstep_is_the_reference`] with `replace` in the configuration.
fn assert_configured_lockstep_is_the_reference(
    tag: &str,
    name: &str,
    trajectory: Option<&str>,
    replace: &[(&str, &str)],
) -> String {
    lockstep_against_the_reference(tag, name, trajectory, replace).0
}

/// [`assert_configured_lockstep_is_the_reference`], returning the trajectory, `fly --json`'s
/// and `sim --json`'s objects.
fn lockstep_against_the_reference(
    tag: &str,
    name: &str,
    trajectory: Option<&str>,
    replace: &[(&str, &str)],
) -> (String, serde_json::Value, serde_json::Value) {
    let _heavy = heavy();
    let (vehicle, config) = unique_config(tag, replace);
    let dir = config.parent().unwrap().to_path_buf();
    let (fly_csv, sim_csv) = (dir.join("fly.csv"), dir.join("sim.csv"));
    let paper = repo(&format!("config/missions/{name}.toml"));
    let mission = match trajectory {
        None => paper,
        Some(t) => {
            let text = std::fs::read_to_string(&paper).unwrap();
            assert!(text.contains("trajectory = \"v1.6.5\""));
            let copy = dir.join("paper.toml");
            let text = text.replace("trajectory = \"v1.6.5\"", &format!("trajectory = {t:?}"));
            std::fs::write(&copy, text).unwrap();
            copy
        }
    };
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--mission",
            mission.to_str().unwrap(),
            "--truth-csv",
            fly_csv.to_str().unwrap(),
            "--json",
        ],
    );
    let out = stack.wait(Duration::from_secs(180));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let fly_json: serde_json::Value = serde_json::from_str(out.stdout.trim())
        .unwrap_or_else(|e| panic!("fly --json: {e}: {}", out.stdout));
    sim_trajectory(Some(&config), &mission, &sim_csv);
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args(["sim", "--json", "--config"])
        .arg(&config)
        .arg("--mission")
        .arg(&mission)
        .output()
        .expect("run rtflight sim --json");
    let sim_json: serde_json::Value =
        serde_json::from_slice(&sim.stdout).expect("sim --json prints one object");
    let (a, b) = (
        std::fs::read_to_string(&fly_csv).unwrap(),
        std::fs::read_to_string(&sim_csv).unwrap(),
    );
    assert!(a.lines().count() > 20_000, "short trajectory");
    if let Some((i, (x, y))) = a
        .lines()
        .zip(b.lines())
        .enumerate()
        .find(|(_, (x, y))| x != y)
    {
        panic!("{trajectory:?}: trajectories differ first at line {i}:\nfly: {x}\nsim: {y}");
    }
    assert_eq!(a.len(), b.len(), "same prefix, different length");
    assert_nothing_left(&stack);
    (a, fly_json, sim_json)
}

/// The paper mission flies "v1.6.5", the seed paper's PX4.
#[test]
fn lockstep_trajectory_is_byte_identical_to_the_in_process_reference() {
    assert_lockstep_is_the_reference("bitexact", None);
}

#[test]
fn lockstep_with_the_px4_and_step_trajectories_is_byte_identical_to_the_in_process_reference() {
    let step = assert_lockstep_is_the_reference("bitexactstep", Some("step"));
    let px4 = assert_lockstep_is_the_reference("bitexactpx4", Some("px4"));
    // The mission's choice is what flies.
    assert!(px4 != step, "px4 flew the step setpoint's trajectory");
}

/// The EKF in its own process flies the survey as the reference does, to the bit: its
/// delayed horizon, output predictor and checkpoint are as deterministic as the rest.
#[test]
fn lockstep_with_the_ekf_is_byte_identical_to_the_in_process_reference() {
    let (csv, fly, sim) = lockstep_against_the_reference(
        "bitexactekf",
        "survey",
        None,
        &[("[estimator] filter", "\"ekf\"")],
    );
    // `fly --json` judges the estimate against the truth as `sim --json` does: the same
    // figures, from (nearly) every sample — the launcher reads the topics without holding
    // the flight, so a sample that overflowed its queue is not compared.
    let (f, r) = (&fly["estimation"], &sim["estimation"]);
    assert_eq!(f["filter"], "ekf", "{f}");
    let n = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    for k in ["position_samples", "nees_samples"] {
        assert!(
            n(f, k) >= 0.95 * n(r, k) && n(f, k) <= n(r, k),
            "{k}: fly {} of sim {}",
            f[k],
            r[k]
        );
    }
    for k in [
        "position_rmse_m",
        "velocity_rmse_mps",
        "attitude_rmse_deg",
        "yaw_rmse_deg",
        "nees_mean",
    ] {
        assert!(
            (n(f, k) - n(r, k)).abs() <= 0.05 * n(r, k),
            "{k}: fly {} sim {}",
            f[k],
            r[k]
        );
    }
    assert!(n(&f["test_ratios"]["gps_pos"], "mean") > 0.0, "{f}");
    // A clean flight raises no failsafe: waiting on the ground for the first valid
    // estimate (EKF2_REQ_GPS_H) is not a position-loop fallback.
    assert_eq!(fly["failsafe_events"], serde_json::json!({}), "{fly:#}");
    // The plant's sensor biases are not on any topic: only the in-process run has them.
    assert!(f["gyro_bias_rmse_radps"].is_null());
    assert!(n(r, "gyro_bias_rmse_radps") < 0.002, "{r}");
    // The EKF waits EKF2_REQ_GPS_H (10 s) for the GPS before the position is valid: the
    // flight is longer than the complementary pair's 66.7 s (53 360 rows at 800 Hz).
    let rows = csv.lines().count();
    assert!(rows > 60_000, "{rows} rows: not the EKF's flight");
}

/// The patrol's vocabulary (a speed change, a DO_JUMP loop, a turn on the spot, a delay)
/// flies the same in the stack as in the reference, and does what it says: the loop twice,
/// at 3 m/s, the way home at MPC_XY_CRUISE.
#[test]
fn the_patrol_mission_flies_its_loop_and_speeds_byte_identically_to_the_reference() {
    let csv = assert_mission_in_lockstep_is_the_reference("patrol", "patrol", None);
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // time, x, y, z, vx, vy: two arrivals at the loop's far corner (20 N, 10 E).
    let mut arrivals = Vec::new();
    let mut near_before = false;
    for r in &rows {
        let near = (r[1] - 20.0).hypot(r[2] - 10.0) < 2.0;
        if near && !near_before {
            arrivals.push(r[0]);
        }
        near_before = near;
    }
    assert_eq!(
        arrivals.len(),
        2,
        "the loop is flown 1 + repeat times: {arrivals:?}"
    );
    let speed = |r: &Vec<f64>| r[4].hypot(r[5]);
    let looping = rows
        .iter()
        .filter(|r| r[0] < arrivals[1])
        .map(speed)
        .fold(0.0, f64::max);
    let home = rows
        .iter()
        .filter(|r| r[0] > arrivals[1] + 3.0)
        .map(speed)
        .fold(0.0, f64::max);
    // Measured 3.77 m/s at 3 m/s (the velocity loop's overshoot, and the truth is the GPS's
    // lag and wander away from the estimate the loop flies), 5.27 at MPC_XY_CRUISE 5.
    assert!(looping < 4.0, "the loop at 3 m/s: {looping}");
    assert!(home > 4.5, "home at MPC_XY_CRUISE: {home}");
}

#[test]
fn realtime_hover_holds_within_30_cm_of_the_setpoint_for_10_s() {
    let _heavy = heavy();
    // Ideal sensors: this measures the control loop under real-time scheduling, not the
    // estimator (whose noise performance the reference-simulation tests cover).
    let (vehicle, config) = unique_config("realtime", &[("noise", "false")]);
    let dir = config.parent().unwrap().to_path_buf();
    let mission = dir.join("hover.toml");
    std::fs::write(&mission, "name = \"hover\"\n[[item]]\ntype = \"takeoff\"\naltitude = 3\n[[item]]\ntype = \"loiter\"\ntime = 14\n").unwrap();
    let csv = dir.join("hover.csv");
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--realtime",
            "--json",
            "--mission",
            mission.to_str().unwrap(),
            "--truth-csv",
            csv.to_str().unwrap(),
        ],
    );
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["mode"], "realtime");
    // Causality in real time: the attitude loop runs on the attitude estimate of its own
    // step, so at the 200 Hz steps it is tens of µs old. Woken on the step's first output
    // (the angular velocity), before the estimator had published the rest, the freshest it
    // ever saw was the previous 200 Hz step's (≥ 0.6 ms old; 2.9 ms at p50 instead of 1.9).
    let age = &v["latency"]["processes"]["attitude"]["metrics"]["age.attitude"];
    let freshest_us = age["min_us"].as_f64().expect("age.attitude in the report");
    assert!(
        freshest_us < 300.0,
        "the attitude loop never saw the attitude estimate of its own step: {age}"
    );
    let rows = trajectory_rows(&csv);
    let end = rows.last().unwrap()[0];
    let last10: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] >= end - 10.0).collect();
    assert!(
        last10.len() > 7000,
        "real-time mode dropped rows: {}",
        last10.len()
    );
    let worst = last10
        .iter()
        .map(|r| (r[1].powi(2) + r[2].powi(2) + (r[3] + 3.0).powi(2)).sqrt())
        .fold(0.0, f64::max);
    println!("real-time hover: worst distance from the setpoint over the last 10 s: {worst:.3} m");
    assert!(
        worst < 0.3,
        "hover error reached {worst} m in the last 10 s"
    );
    assert_nothing_left(&stack);
}

#[test]
fn two_vehicles_fly_side_by_side_without_seeing_each_other() {
    let _heavy = heavy();
    let (a_vehicle, a_config) = unique_config("pairone", &[]);
    let (b_vehicle, b_config) = unique_config("pairtwo", &[("seed", "7")]);
    let mission = repo("config/missions/paper.toml");
    let m = mission.to_str().unwrap();
    let a_csv = a_config.parent().unwrap().join("a.csv");
    let b_csv = b_config.parent().unwrap().join("b.csv");
    let mut a = Stack::fly(
        &a_vehicle,
        &a_config,
        &[
            "--json",
            "--mission",
            m,
            "--truth-csv",
            a_csv.to_str().unwrap(),
        ],
    );
    let mut b = Stack::fly(
        &b_vehicle,
        &b_config,
        &[
            "--json",
            "--mission",
            m,
            // The former spelling, kept one release: it still names the CSV.
            "--trajectory",
            b_csv.to_str().unwrap(),
        ],
    );
    let (oa, ob) = (
        a.wait(Duration::from_secs(240)),
        b.wait(Duration::from_secs(240)),
    );
    assert_eq!(oa.code, Some(0), "{}\n{}", oa.stdout, oa.stderr);
    assert_eq!(ob.code, Some(0), "{}\n{}", ob.stdout, ob.stderr);
    assert!(
        ob.stderr.contains("--trajectory FILE is deprecated"),
        "{}",
        ob.stderr
    );
    assert!(!oa.stderr.contains("deprecated"), "{}", oa.stderr);
    // Each stack computed exactly its own reference: nothing crossed over.
    for (config, csv) in [(&a_config, &a_csv), (&b_config, &b_csv)] {
        let reference = csv.with_extension("sim.csv");
        let sim = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
            .args([
                "sim",
                "--config",
                config.to_str().unwrap(),
                "--mission",
                m,
                "--truth-csv",
                reference.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(sim.status.success());
        assert_eq!(
            std::fs::read(csv).unwrap(),
            std::fs::read(&reference).unwrap(),
            "{} differs from its reference",
            csv.display()
        );
    }
    assert_ne!(
        std::fs::read(&a_csv).unwrap(),
        std::fs::read(&b_csv).unwrap(),
        "different seeds flew identically"
    );
    assert_nothing_left(&a);
    assert_nothing_left(&b);
}

#[test]
fn ctrl_c_mid_flight_stops_every_process_and_leaves_no_shared_memory() {
    let (vehicle, config) = unique_config("ctrlc", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime"]);
    stack.wait_until_flying(Duration::from_secs(30));
    assert_eq!(stack.primaries().len(), 7, "{:?}", stack.children());
    // SAFETY: kill(2) on the launcher this test started.
    unsafe { libc::kill(stack.pid(), libc::SIGINT) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(130), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}

#[test]
fn with_restart_never_a_child_killed_with_sigkill_is_reported_by_name_and_the_stack_stops_cleanly()
{
    let (vehicle, config) = unique_config("sigkill", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--restart", "never"]);
    stack.wait_until_flying(Duration::from_secs(30));
    let children = stack.children();
    let (pid, _) = children
        .iter()
        .find(|(_, cmd)| cmd.contains("rtflight-attitude"))
        .cloned()
        .expect("attitude process");
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let out = stack.wait(Duration::from_secs(30));
    assert_ne!(out.code, Some(0));
    let expected = format!("rtflight-attitude (pid {pid}) was killed by signal 9 (SIGKILL)");
    assert!(
        out.stderr.contains(&expected) || out.stdout.contains(&expected),
        "{}\n{}",
        out.stdout,
        out.stderr
    );
    assert_nothing_left(&stack);
}

#[test]
fn a_bad_config_starts_nothing_and_prints_the_error() {
    let (vehicle, config) = unique_config("badconfig", &[("MPC_XY_P", "3.5")]);
    let mut stack = Stack::fly(&vehicle, &config, &[]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2));
    assert!(
        out.stderr
            .contains("[position] MPC_XY_P = 3.5 is outside [0, 2]"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains(&config.display().to_string()),
        "error does not name the file: {}",
        out.stderr
    );
    assert!(stack.children().is_empty());
    assert!(leftover_shm(&vehicle).is_empty());
}

#[test]
fn a_missing_or_non_executable_process_binary_gives_a_clear_error() {
    let (vehicle, config) = unique_config("nobinary", &[]);
    let bin_dir = config.parent().unwrap().join("bin");
    std::fs::create_dir_all(&bin_dir).unwrap();
    let real = std::path::Path::new(env!("CARGO_BIN_EXE_rtflight"))
        .parent()
        .unwrap()
        .to_path_buf();
    for role in [
        "plant",
        "estimator",
        "commander",
        "position",
        "mixer",
        "actuator",
    ] {
        std::os::unix::fs::symlink(
            real.join(format!("rtflight-{role}")),
            bin_dir.join(format!("rtflight-{role}")),
        )
        .unwrap();
    }
    let run = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
            .args(["fly", "--config", config.to_str().unwrap()])
            .env("RTFLIGHT_BIN_DIR", &bin_dir)
            .output()
            .unwrap()
    };
    let out = run();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot start the attitude process") && err.contains("does not exist"),
        "{err}"
    );
    std::fs::write(bin_dir.join("rtflight-attitude"), "not a program").unwrap();
    let out = run();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is not an executable file"), "{err}");
    assert!(processes_with(&config.display().to_string()).is_empty());
    assert!(leftover_shm(&vehicle).is_empty());
    remove_management_file(&vehicle);
    std::fs::remove_dir_all(config.parent().unwrap()).ok();
}

#[test]
fn stale_motor_commands_make_the_actuator_output_disarmed_values_until_they_resume() {
    use rtflight_msg as msg;
    use rtflight_runtime::InputPort;
    // The stopped mixer must stay stopped (not be found hung and restarted) for the hold to
    // expire: a long hang timeout.
    let (vehicle, config) = unique_config("stale", &[("hang_timeout_ms", "60000")]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime"]);
    stack.wait_until_flying(Duration::from_secs(30));
    let node = msg::create_node(&vehicle, "rtflight-test-observer").unwrap();
    let outputs: rtflight_runtime::Input<msg::ActuatorOutputs> =
        rtflight_runtime::ports::subscribe_standalone(
            &node,
            &vehicle,
            <msg::ActuatorOutputs as msg::Wire>::NAME,
        )
        .unwrap();
    let within = |wait: Duration,
                  want: &dyn Fn(&rtflight_laws::stages::ActuatorOutputs) -> bool| {
        let deadline = std::time::Instant::now() + wait;
        while std::time::Instant::now() < deadline {
            outputs.drain();
            if outputs.latest_received().is_some_and(|o| want(&o.value)) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    };
    let latest = |want: &dyn Fn(&rtflight_laws::stages::ActuatorOutputs) -> bool| {
        within(Duration::from_secs(10), want)
    };
    // Wait for armed outputs: after the preflight settle time and, with the EKF, once it
    // fuses GPS (EKF2_REQ_GPS_H, 10 s after the fix).
    assert!(within(Duration::from_secs(40), &|o| o.armed), "never armed");
    let mixer = stack.primary("mixer").unwrap();
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(mixer, libc::SIGSTOP) };
    let stopped = std::time::Instant::now();
    assert!(
        latest(&|o| o.failsafe && !o.armed && o.pwm_us[..4] == [1000; 4]),
        "no failsafe on stale commands"
    );
    let detected = stopped.elapsed();
    // SAFETY: as above.
    unsafe { libc::kill(mixer, libc::SIGCONT) };
    assert!(
        latest(&|o| o.armed && !o.failsafe),
        "did not resume after the commands came back"
    );
    println!("stale motor commands detected after {detected:?} (timeout 100 ms)");
    assert!(
        detected >= Duration::from_millis(90),
        "failsafe before the hold time: {detected:?}"
    );
    drop(outputs);
    drop(node);
    // SAFETY: as above.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(143), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}
