//! `rtflight sim` and `rtflight check-config` as a user runs them.

mod common;

use std::process::Command;

fn rtflight() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rtflight"))
}

#[test]
fn sim_json_reports_every_field_and_exits_zero_on_completion() {
    let out = rtflight()
        .args(["sim", "--json", "--mission"])
        .arg(common::repo("config/missions/paper.toml"))
        .output()
        .unwrap();
    let v = common::succeeded_json(&out);
    for key in [
        "waypoints_total",
        "waypoints_reached",
        "completed",
        "landed",
        "final_position_error_m",
        "max_tilt_deg",
        "sim_time_s",
        "wall_time_s",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["completed"], true);
    assert_eq!(v["waypoints_total"], 4);
    assert!(v["final_position_error_m"].as_f64().unwrap() < common::LANDING_TOLERANCE_M);
}

#[test]
fn sim_truth_csv_is_byte_identical_across_runs_and_round_trips() {
    let dir = common::temp_dir("traj");
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    // The deprecated spelling still writes the file, and says it is deprecated.
    for (path, flag) in [(&a, "--truth-csv"), (&b, "--trajectory")] {
        let out = rtflight()
            .args(["sim", "--duration", "12", "--mission"])
            .arg(common::repo("config/missions/paper.toml"))
            .arg(flag)
            .arg(path)
            .output()
            .unwrap();
        // Twelve seconds do not complete the mission: exit status 1, file still written.
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            stderr.contains("--trajectory FILE is deprecated"),
            flag == "--trajectory",
            "{flag}: {stderr}"
        );
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ta.len() > 100_000);
    assert_eq!(ta, tb, "trajectories differ");
    let text = String::from_utf8(ta).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("time_s,x_m,y_m,z_m"));
    assert_eq!(text.lines().count(), 1 + 12 * 800);
    // Every float parses back to the value that printed it.
    for line in lines.take(2000) {
        for field in line.split(',') {
            let x: f64 = field.parse().unwrap();
            assert_eq!(x.to_string(), field);
        }
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_config_and_mission_print_the_error_and_exit_2() {
    let dir = common::temp_dir("bad");
    let config = dir.join("bad.toml");
    std::fs::write(&config, "[position]\nMPC_XY_P = 3.5\n").unwrap();
    let out = rtflight()
        .arg("sim")
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml: [position] MPC_XY_P = 3.5 is outside [0, 2]"),
        "{err}"
    );
    let out = rtflight()
        .arg("check-config")
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = rtflight()
        .arg("check-config")
        .arg(common::repo("config/default.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
    // Valid but suspect: an ideal plant with the EKF expecting a lagging, wandering fix.
    let ideal = dir.join("ideal.toml");
    std::fs::write(&ideal, "[plant]\nnoise = false\n").unwrap();
    let out = rtflight().arg("check-config").arg(&ideal).output().unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ideal.toml: warning: [estimator] EKF2_GPS_DELAY = 110 ms")
            && err.contains("gps_correlated_error_horizontal"),
        "{err}"
    );
    let mission = dir.join("m.toml");
    std::fs::write(
        &mission,
        "[[item]]\ntype = \"waypoint\"\nlat = 95.0\nlon = 8.0\naltitude = 5\n",
    )
    .unwrap();
    let out = rtflight()
        .arg("sim")
        .arg("--mission")
        .arg(&mission)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("item 1 field `lat`"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn check_config_prints_every_key_and_an_empty_file_prints_the_default() {
    let dir = common::temp_dir("print");
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let print = |file: Option<&std::path::Path>| {
        let mut cmd = rtflight();
        cmd.args(["check-config", "--print"]);
        if let Some(f) = file {
            cmd.arg(f);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let default = print(Some(&common::repo("config/default.toml")));
    assert_eq!(print(Some(&empty)), default);
    assert_eq!(print(None), default, "no file: the embedded configuration");
    for key in [
        "MPC_THR_HOVER = 0.6\n",
        "[runtime.actuator]\ncore = 0\npriority = 82\n",
    ] {
        assert!(default.contains(key), "{key:?} in {default}");
    }
    // What it prints is a configuration that checks.
    let printed = dir.join("printed.toml");
    std::fs::write(&printed, &default).unwrap();
    assert!(
        rtflight()
            .arg("check-config")
            .arg(&printed)
            .status()
            .unwrap()
            .success()
    );
    // The logger's topic names are checked too.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[logger.interval_ms]\nvehicle_atitude = 20\n").unwrap();
    let out = rtflight().arg("check-config").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("[logger.interval_ms] vehicle_atitude is not a logged topic"),
        "{stderr}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn embedded_config_matches_the_shipped_file() {
    let shipped = std::fs::read_to_string(common::repo("config/default.toml")).unwrap();
    assert_eq!(shipped, rtflight_config::DEFAULT_CONFIG);
}

#[test]
fn a_mission_that_names_its_trajectory_flies_with_it() {
    let dir = common::temp_dir("mission-trajectory");
    let survey = std::fs::read_to_string(common::repo("config/missions/survey.toml")).unwrap();
    let sim = |mission: &std::path::Path, config: Option<&std::path::Path>| {
        let mut cmd = rtflight();
        cmd.args(["sim", "--json", "--mission"]).arg(mission);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        cmd.output().unwrap()
    };
    let json = |out: &std::process::Output| -> serde_json::Value {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    // The survey naming "step" flies as the survey under a "step" configuration, and not as
    // the default ("px4") one.
    let step_mission = dir.join("survey-step.toml");
    std::fs::write(&step_mission, format!("trajectory = \"step\"\n{survey}")).unwrap();
    let step_config = dir.join("step.toml");
    let default_config = rtflight_config::DEFAULT_CONFIG;
    assert!(default_config.contains("trajectory = \"px4\""));
    std::fs::write(
        &step_config,
        default_config.replace("trajectory = \"px4\"", "trajectory = \"step\""),
    )
    .unwrap();
    let plain = dir.join("survey.toml");
    std::fs::write(&plain, &survey).unwrap();
    let by_mission = json(&sim(&step_mission, None));
    let by_config = json(&sim(&plain, Some(&step_config)));
    let default = json(&sim(&plain, None));
    assert_eq!(by_mission["max_tilt_deg"], by_config["max_tilt_deg"]);
    assert_eq!(by_mission["sim_time_s"], by_config["sim_time_s"]);
    assert_ne!(by_mission["max_tilt_deg"], default["max_tilt_deg"]);
    // An unknown generator is refused with the field and the choices.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, format!("trajectory = \"v9\"\n{survey}")).unwrap();
    let out = sim(&bad, None);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("field `trajectory`") && stderr.contains("\"v1.6.5\""),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_config_lists_every_error_and_refuses_a_core_this_machine_does_not_have() {
    let dir = common::temp_dir("every-error");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[position]\nMPC_XY_P = 3.5\n[attitude]\nMC_ROLL_PP = 6.5\n\
         [logger.interval_ms]\nvehicle_atitude = 20\nsensor_combined = 10\nvehicle_atitud = 5\n",
    )
    .unwrap();
    let before = std::fs::read(&bad).unwrap();
    let out = rtflight().arg("check-config").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for expected in [
        "bad.toml: [position] MPC_XY_P = 3.5 is outside [0, 2]",
        "bad.toml: [attitude] MC_ROLL_PP is not a known key",
        "bad.toml: [logger.interval_ms] vehicle_atitude is not a logged topic",
        "bad.toml: [logger.interval_ms] vehicle_atitud is not a logged topic",
        "bad.toml: 4 errors",
    ] {
        assert!(err.contains(expected), "{expected:?} in {err}");
    }
    assert!(!String::from_utf8_lossy(&out.stdout).contains("ok"));
    assert_eq!(
        std::fs::read(&bad).unwrap(),
        before,
        "the file is only read"
    );
    // A core the configuration names but this machine does not have.
    let cores = dir.join("cores.toml");
    std::fs::write(&cores, "[runtime.mixer]\ncore = 1000\n").unwrap();
    let out = rtflight().arg("check-config").arg(&cores).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("[runtime.mixer] core = 1000 not online here")
            && err.contains("on this machine")
            && err.contains("cores.toml: 1 error"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).ok();
}
