//! `rtflight compare`: the mission setpoint generations flown side by side, as a user runs it.
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a zero, a copy, a parsed or decoded literal); a tolerance would hide a changed result"
)]
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use std::process::Command;

fn rtflight() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rtflight"))
}

/// The run of `mission` with `trajectory` and `attitude` in a report.
fn run<'a>(
    report: &'a serde_json::Value,
    mission: &str,
    trajectory: &str,
    attitude: &str,
) -> &'a serde_json::Value {
    report["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["mission"] == mission
                && r["trajectory"] == trajectory
                && r["attitude_setpoint"] == attitude
        })
        .unwrap_or_else(|| panic!("no {mission} {trajectory} {attitude} run in {report}"))
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

#[test]
fn compare_flies_both_missions_with_every_generation_and_draws_the_papers_figures() {
    // The figures compare setpoint generations: flown on ideal sensors, so that what they
    // measure against the truth is the control, not the estimator's GPS error. The EKF is
    // told so: an ideal receiver has no lag and no wander.
    let (_, config) = common::unique_config(
        "compare",
        &[
            ("[plant] noise", "false"),
            ("EKF2_GPS_DELAY", "0.0"),
            ("gps_correlated_error_horizontal", "0.0"),
            ("gps_correlated_error_vertical", "0.0"),
        ],
    );
    let dir = common::temp_dir("compare");
    let out = rtflight()
        .args(["compare", "--json", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let report = common::succeeded_json(&out);
    // report.json holds what was printed.
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(written, report);
    // The paper's scenario with each generation and both conversions, the survey with each.
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 9, "{report}");
    for r in runs {
        assert_eq!(r["completed"], true, "{r}");
        for key in [
            "time_s",
            "max_tilt_deg",
            "max_speed_m_s",
            "cross_track_max_m",
            "cross_track_rms_m",
            "overshoot_max_m",
        ] {
            assert!(f(r, key) >= 0.0, "{key} in {r}");
        }
        let legs = r["legs"].as_array().unwrap().len();
        let expected = if r["mission"] == "paper" { 1 } else { 4 };
        assert_eq!(legs, expected, "{r}");
    }
    // The table's numbers are the reference's: the paper as `rtflight sim` flies it
    // ("v1.6.5", its own generation).
    let sim = rtflight()
        .args(["sim", "--json", "--config"])
        .arg(&config)
        .arg("--mission")
        .arg(common::repo("config/missions/paper.toml"))
        .output()
        .unwrap();
    let sim: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    let paper = run(&report, "paper", "v1.6.5", "geometric");
    assert!(
        (f(paper, "time_s") - f(&sim, "sim_time_s")).abs() < 1e-3,
        "{paper}\n{sim}"
    );
    assert!((f(paper, "max_tilt_deg") - f(&sim, "max_tilt_deg")).abs() < 1e-3);
    // v1.6.5 approaches the paper's target, 1.4 m away inside MPC_TARGET_THRE, on steps
    // II–III's ramp: under (5 − 0.01)/15 · 1.42 + 0.01 = 0.48 m/s.
    assert!(f(paper, "max_speed_m_s") < 0.5, "{paper}");
    // The step setpoint has no ramp: at least twice as fast.
    let step_speed = f(run(&report, "paper", "step", "geometric"), "max_speed_m_s");
    assert!(step_speed > 2.0 * f(paper, "max_speed_m_s"), "{step_speed}");
    // The survey: the step setpoint reaches the 45° tilt limit; both PX4 generations stay
    // well under it, and the planner stops without overshooting.
    let step = run(&report, "survey", "step", "geometric");
    let px4 = run(&report, "survey", "px4", "geometric");
    let v165 = run(&report, "survey", "v1.6.5", "geometric");
    assert!(f(step, "max_tilt_deg") > 40.0, "{step}");
    assert!(f(px4, "max_tilt_deg") < 30.0, "{px4}");
    assert!(f(v165, "max_tilt_deg") < 30.0, "{v165}");
    assert!(f(px4, "overshoot_max_m") < 0.1, "{px4}");
    assert!(f(px4, "overshoot_max_m") < f(step, "overshoot_max_m"));
    // Every plot was written, as SVG.
    let files: Vec<String> = report["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap().to_owned())
        .collect();
    let mut names: Vec<String> = files
        .iter()
        .map(|p| {
            std::path::Path::new(p)
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    names.sort();
    let mut expected: Vec<String> = [
        "fig14_attitude.svg",
        "fig14_position.svg",
        "fig15_line_of_sight.svg",
        "fig16_attitude.svg",
        "fig16_position.svg",
        "speed_vs_distance_paper_leg1.svg",
        "speed_vs_distance_survey_leg1.svg",
        "speed_vs_distance_survey_leg2.svg",
        "speed_vs_distance_survey_leg3.svg",
        "speed_vs_distance_survey_leg4.svg",
        "tilt_paper.svg",
        "tilt_survey.svg",
    ]
    .map(str::to_owned)
    .to_vec();
    expected.sort();
    assert_eq!(names, expected);
    for p in &files {
        let svg = std::fs::read_to_string(p).unwrap();
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{p}"
        );
        // Each plot draws lines (polyline elements from the runs), not just axes.
        assert!(svg.matches("<polyline").count() >= 2, "{p}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_refuses_a_bad_output_directory_a_missing_mission_and_no_duration() {
    let dir = common::temp_dir("compare-bad");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let out = rtflight()
        .args(["compare", "--out"])
        .arg(file.join("plots"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cannot create"), "{stderr}");
    let out = rtflight()
        .args(["compare", "--out"])
        .arg(dir.join("plots"))
        .arg("--mission")
        .arg(dir.join("no-such-mission.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no-such-mission.toml"), "{stderr}");
    let out = rtflight()
        .args(["compare", "--duration", "0", "--out"])
        .arg(dir.join("plots"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--duration 0"), "{stderr}");
    // Nothing was written for the refused runs.
    assert!(!dir.join("plots").exists());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a directory");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_mission_without_a_leg_is_compared_without_the_line_of_sight_figure() {
    let dir = common::temp_dir("compare-hover");
    let mission = dir.join("hover.toml");
    std::fs::write(
        &mission,
        "name = \"hover\"\n[[item]]\ntype = \"takeoff\"\naltitude = 3\n\
         [[item]]\ntype = \"loiter\"\ntime = 2\n[[item]]\ntype = \"land\"\n",
    )
    .unwrap();
    let out = rtflight()
        .args(["compare", "--json", "--mission"])
        .arg(&mission)
        .arg("--out")
        .arg(dir.join("plots"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("no Fig. 15"), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Three generations, both conversions; no legs to measure.
    assert_eq!(report["runs"].as_array().unwrap().len(), 6);
    for r in report["runs"].as_array().unwrap() {
        assert_eq!(r["legs"].as_array().unwrap().len(), 0, "{r}");
        assert_eq!(f(r, "overshoot_max_m"), 0.0);
    }
    assert!(dir.join("plots/fig14_position.svg").exists());
    assert!(!dir.join("plots/fig15_line_of_sight.svg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_estimators_flies_both_filters_on_the_same_seed_and_judges_every_figure() {
    let out = rtflight()
        .args(["compare", "--estimators", "--json", "--mission"])
        .arg(common::repo("config/missions/survey.toml"))
        .output()
        .unwrap();
    let report = common::succeeded_json(&out);
    let missions = report["missions"].as_array().unwrap();
    assert_eq!(missions.len(), 1);
    let survey = &missions[0];
    assert_eq!(survey["mission"], "survey");
    // Each filter's figures are what `sim --json` prints for that filter.
    for filter in ["complementary", "ekf"] {
        let (_, config) = common::unique_config(
            &format!("compare-{filter}"),
            &[("[estimator] filter", &format!("{filter:?}"))],
        );
        let sim = rtflight()
            .args(["sim", "--json", "--config"])
            .arg(&config)
            .output()
            .unwrap();
        let sim = common::succeeded_json(&sim);
        for k in [
            "position_rmse_m",
            "yaw_rmse_deg",
            "nees_mean",
            "accel_bias_rmse_mps2",
        ] {
            assert_eq!(survey[filter][k], sim["estimation"][k], "{filter} {k}");
        }
        let _ = std::fs::remove_dir_all(config.parent().unwrap());
    }
    // The verdicts follow the figures; with its model of the GPS's wander
    // (gps_correlated_error_*) the EKF is about consistent: NEES near 6.
    let better = &survey["ekf_better"];
    for k in [
        "position_rmse_m",
        "attitude_rmse_deg",
        "yaw_rmse_deg",
        "velocity_rmse_mps",
    ] {
        let (c, e) = (f(&survey["complementary"], k), f(&survey["ekf"], k));
        assert_eq!(better[k], e <= c, "{k}: {c} {e}");
        assert!((f(&survey["ekf_over_complementary"], k) - e / c).abs() < 1e-9);
    }
    assert_eq!(better["nees_mean"], true);
    let nees = f(&survey["ekf"], "nees_mean");
    assert!((3.0..12.0).contains(&nees), "EKF NEES {nees}");
    // Not surer than its errors: few samples above the band (2.5 % for a consistent filter).
    let above = f(&survey["ekf"], "nees_above_band_fraction");
    assert!(above < 0.1, "EKF NEES above its band {above}");
    assert_eq!(better["nees_above_band_fraction"], true);
    assert!(
        f(&survey["complementary"], "nees_mean") > 20.0,
        "the legacy pair is overconfident"
    );
    assert_eq!(
        report["ekf_better_in_own_flights"],
        better.as_object().unwrap().values().all(|v| v != false)
    );
    // Like for like: each flight judges both filters on the very same samples, and the
    // verdict is theirs.
    let mut everywhere = true;
    for flight in ["flown_by_complementary", "flown_by_ekf"] {
        let pair = &survey["same_samples"][flight];
        assert_eq!(
            pair["complementary"]["position_samples"], pair["ekf"]["position_samples"],
            "{flight}: the same samples"
        );
        assert!(pair["ekf"]["position_samples"].as_u64().unwrap() > 1000);
        for (k, wins) in pair["ekf_better"].as_object().unwrap() {
            if k == "position_rmse_m" {
                let (c, e) = (f(&pair["complementary"], k), f(&pair["ekf"], k));
                assert_eq!(wins.as_bool().unwrap(), e <= c, "{flight} {k}");
            }
            everywhere &= wins != false;
        }
    }
    // The flight the EKF flew is its own flight: the same figures where both are valid
    // from the start (attitude).
    assert_eq!(
        survey["same_samples"]["flown_by_ekf"]["ekf"]["attitude_rmse_deg"],
        survey["ekf"]["attitude_rmse_deg"]
    );
    assert_eq!(report["ekf_better_on_every_figure"], everywhere);
    assert_eq!(survey["seeds"]["count"], 1);
}

#[test]
fn compare_estimators_pools_several_seeds_and_refuses_a_bad_count() {
    let run = |seeds: &str| {
        rtflight()
            .args([
                "compare",
                "--estimators",
                "--json",
                "--seeds",
                seeds,
                "--mission",
            ])
            .arg(common::repo("config/missions/paper.toml"))
            .output()
            .unwrap()
    };
    let one = common::succeeded_json(&run("1"));
    let three = common::succeeded_json(&run("3"));
    let samples = |r: &serde_json::Value| {
        r["missions"][0]["same_samples"]["flown_by_ekf"]["ekf"]["position_samples"]
            .as_u64()
            .unwrap()
    };
    // Three flights pooled: about three times the samples, and other figures.
    assert!(
        samples(&three) > 2 * samples(&one),
        "{} {}",
        samples(&three),
        samples(&one)
    );
    assert_eq!(three["missions"][0]["seeds"]["count"], 3);
    assert_ne!(
        three["missions"][0]["ekf"]["position_rmse_m"],
        one["missions"][0]["ekf"]["position_rmse_m"]
    );
    for (args, expect) in [
        (&["compare", "--estimators", "--seeds", "0"][..], "0"),
        (&["compare", "--seeds", "2"][..], "--estimators"),
    ] {
        let out = rtflight().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}
