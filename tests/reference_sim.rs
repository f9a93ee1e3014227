//! The in-process reference simulation flying the project's missions with the estimator in
//! the loop (issue 2's acceptance scenarios).

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use rtflight_laws::control::control_math::AttitudeSetpointConversion::{
    self, Geometric, Linearized,
};

/// The paper's scenario as `rtflight sim` flies it ("v1.6.5"), without sensor noise, and
/// the EKF told so: an ideal receiver has no lag and no wander (what `check-config` asks).
fn noiseless() -> rtflight_config::Config {
    let mut c = config_for("paper");
    c.plant.noise = false;
    c.estimator.EKF2_GPS_DELAY = 0.0;
    c.estimator.gps_correlated_error_horizontal = 0.0;
    c.estimator.gps_correlated_error_vertical = 0.0;
    assert!(c.advisories().is_empty(), "{:?}", c.advisories());
    c
}

#[test]
fn paper_scenario_without_noise_settles_within_10_cm_facing_the_direction_of_travel() {
    for conversion in [Geometric, Linearized] {
        let run = fly(&noiseless(), &mission("paper"), conversion, 120.0);
        assert!(
            run.status.mission_completed,
            "{conversion:?}: mission not completed"
        );
        let err = run.final_error();
        assert!(err < 0.1, "{conversion:?}: final error {err} m");
        // Travel from (0, 0) to (1, 1): bearing 45°.
        let yaw = run.final_yaw_deg();
        assert!((yaw - 45.0).abs() < 10.0, "{conversion:?}: yaw {yaw}°");
    }
}

/// With the plant's honest sensors the vehicle lands where its estimate says: within the
/// GPS's wandering error of the last waypoint. (Its heading is not checked here: the last
/// waypoint is 1.4 m from the first, and a bearing over 1.4 m measured by a GPS that wanders
/// 0.4 m is anything within some 30°; the noise-free test checks the bearing yaw.)
#[test]
fn paper_scenario_with_realistic_sensors_settles_within_the_gps_error() {
    for conversion in [Geometric, Linearized] {
        let run = fly(&config_for("paper"), &mission("paper"), conversion, 120.0);
        assert!(
            run.status.mission_completed,
            "{conversion:?}: mission not completed"
        );
        let err = run.final_error();
        assert!(
            err < common::LANDING_TOLERANCE_M,
            "{conversion:?}: final error {err} m"
        );
    }
}

#[test]
fn multi_waypoint_mission_takes_off_reaches_every_waypoint_and_lands_within_a_metre() {
    let m = mission("survey");
    let run = fly(&default_config(), &m, Geometric, 300.0);
    assert!(
        run.status.mission_completed,
        "mission not completed: {:?}",
        run.status.mission
    );
    assert_eq!(run.status.mission.reached, run.status.mission.count);
    assert!(!run.status.armed, "still armed after landing");
    assert!(run.last().on_ground);
    let max_alt = run.recorder.max_altitude;
    assert!(max_alt > 11.0, "never climbed to the 12 m leg: {max_alt}");
    let landing = run.last().position;
    let err = ((landing.x - run.target.x).powi(2) + (landing.y - run.target.y).powi(2)).sqrt();
    assert!(err < 1.0, "landed {err} m from the last waypoint");
}

/// A 30 m diagonal leg at 12 m/s with the heading held north, so that roll and pitch are both
/// large: the linearised attitude setpoint (paper Eq. 14) tilts by a/g rad instead of
/// atan(a/g), composes roll and pitch as if they were independent and does not compensate
/// thrust for tilt, so it loses more altitude and leaves the straight path further (the
/// paper's Fig. 16 finding, at a large manoeuvre).
#[test]
fn large_manoeuvre_linearized_conversion_loses_altitude_and_tracking() {
    let text = "name = \"dash\"\n\
        [[item]]\ntype = \"takeoff\"\naltitude = 10\n\
        [[item]]\ntype = \"loiter\"\ntime = 3\n\
        [[item]]\ntype = \"waypoint\"\nnorth = 21.2132\neast = 21.2132\naltitude = 10\ncruise_speed = 12\nyaw_deg = 0\nacceptance_radius = 0.5\n\
        [[item]]\ntype = \"loiter\"\ntime = 8\n";
    let m = rtflight_config::parse_mission(text, "dash")
        .unwrap()
        .mission;
    // The waypoint as the setpoint: the largest accelerations, which is the point here.
    let mut config = noiseless();
    config.position.trajectory = rtflight_laws::stages::position::MissionTrajectory::Step;
    let metrics = |c: AttitudeSetpointConversion| {
        let run = fly(&config, &m, c, 120.0);
        assert!(run.status.mission_completed, "{c:?}");
        // The leg starts when the vehicle first moves 0.5 m along it.
        let along =
            |t: &rtflight_laws::stages::GroundTruth| (t.position.x + t.position.y) / 2f64.sqrt();
        let start = run.truth.iter().position(|t| along(t) > 0.5).unwrap();
        let leg = &run.truth[start..];
        // Altitude lost: how far the vehicle sinks below the leg's 10 m (the geometric
        // conversion's thrust compensation may instead lift it a little as it tilts).
        let altitude_loss = leg.iter().map(|t| 10.0 + t.position.z).fold(0.0, f64::max);
        let cross_track = leg
            .iter()
            .map(|t| ((t.position.x - t.position.y) / 2f64.sqrt()).abs())
            .fold(0.0, f64::max);
        let overshoot = leg.iter().map(|t| along(t) - 30.0).fold(0.0, f64::max);
        (
            altitude_loss,
            cross_track,
            overshoot,
            run.recorder.max_tilt.to_degrees(),
        )
    };
    let (g_alt, g_xt, g_over, g_tilt) = metrics(Geometric);
    let (l_alt, l_xt, l_over, l_tilt) = metrics(Linearized);
    println!(
        "30 m diagonal leg at 12 m/s, heading north: geometric: max altitude loss {g_alt:.3} m, max cross-track {g_xt:.3} m, \
         overshoot {g_over:.3} m, max tilt {g_tilt:.1}°; linearized: {l_alt:.3} m, {l_xt:.3} m, {l_over:.3} m, {l_tilt:.1}°"
    );
    assert!(
        l_alt > 1.2 * g_alt,
        "altitude loss: linearized {l_alt} vs geometric {g_alt}"
    );
    assert!(
        l_xt > 1.2 * g_xt,
        "cross-track: linearized {l_xt} vs geometric {g_xt}"
    );
}

#[test]
fn the_same_seed_gives_an_identical_trajectory_and_another_seed_does_not() {
    let m = mission("paper");
    // Long enough to be in the air: the EKF takes off EKF2_REQ_GPS_H (10 s) after the fix.
    let a = fly(&default_config(), &m, Geometric, 25.0);
    let b = fly(&default_config(), &m, Geometric, 25.0);
    assert_eq!(a.truth.len(), b.truth.len());
    if let Some(i) = a.truth.iter().zip(&b.truth).position(|(x, y)| x != y) {
        panic!(
            "runs differ first at step {i}: {:?} vs {:?}",
            a.truth[i], b.truth[i]
        );
    }
    let mut other = default_config();
    other.plant.seed = 2;
    let c = fly(&other, &m, Geometric, 25.0);
    assert!(
        a.truth.iter().zip(&c.truth).any(|(x, y)| x != y),
        "seed has no effect"
    );
}

#[test]
fn iris_and_sih_presets_fly_the_paper_scenario() {
    for model in [
        rtflight_config::Airframe::Iris,
        rtflight_config::Airframe::SihQuadx,
    ] {
        let mut c = noiseless();
        c.plant.model = model;
        // Their hover thrust differs from the x500's; the estimator learns it.
        let run = fly(&c, &mission("paper"), Geometric, 120.0);
        assert!(run.status.mission_completed, "{model}");
        assert!(run.final_error() < 0.2, "{model}: {}", run.final_error());
    }
}

/// `mission` flown with `[position] trajectory = <trajectory>`.
fn with_trajectory(trajectory: &str, mission_name: &str) -> (rtflight_config::Config, Run) {
    let text = rtflight_config::DEFAULT_CONFIG.replace(
        "trajectory = \"px4\"",
        &format!("trajectory = \"{trajectory}\""),
    );
    let config = rtflight_config::Config::parse(&text, "trajectory.toml").expect("config");
    assert_eq!(config.position.trajectory.name(), trajectory);
    let run = fly(&config, &mission(mission_name), Geometric, 120.0);
    (config, run)
}

/// The survey flown with `[position] trajectory = "px4"`.
fn px4_trajectory_survey() -> (rtflight_config::Config, Run) {
    with_trajectory("px4", "survey")
}

#[test]
fn with_the_v1_6_5_trajectory_the_slew_keeps_the_survey_tilt_under_35_degrees() {
    let (_, run) = with_trajectory("v1.6.5", "survey");
    assert!(run.status.mission_completed, "not completed");
    // The velocity setpoint slews at MPC_ACC_HOR_MAX = 5 m/s² (27° of steady tilt); the step
    // setpoint reaches the 45° limit on the same survey.
    let tilt = run.recorder.max_tilt.to_degrees();
    assert!(tilt < 35.0, "max tilt {tilt:.1}°");
    assert!(
        run.final_error() < common::LANDING_TOLERANCE_M,
        "{}",
        run.final_error()
    );
    // The seed paper's scenario still settles on its last waypoint (within the GPS error).
    let (_, paper) = with_trajectory("v1.6.5", "paper");
    assert!(paper.status.mission_completed);
    assert!(
        paper.final_error() < common::LANDING_TOLERANCE_M,
        "{}",
        paper.final_error()
    );
}

#[test]
fn with_the_v1_6_5_trajectory_every_corner_is_passed_at_its_close_in_speed() {
    use rtflight_laws::trajectory::legacy::get_vel_close;
    let text =
        rtflight_config::DEFAULT_CONFIG.replace("trajectory = \"px4\"", "trajectory = \"v1.6.5\"");
    let config = rtflight_config::Config::parse(&text, "v165.toml").expect("config");
    let home = (config.plant.home_lat, config.plant.home_lon);
    let local = |lat: f64, lon: f64| rtflight_laws::geo::vector_to(home.0, home.1, lat, lon);
    // The survey's horizontal path: home, three corners passed on to the next leg, the last
    // waypoint (where it lands).
    let path = [
        (0.0, 0.0),
        local(47.3980118, 8.5455940),
        local(47.3980118, 8.5459927),
        local(47.3977420, 8.5459927),
        local(47.3978769, 8.5457933),
    ];
    let unit = |a: (f64, f64), b: (f64, f64)| {
        let (x, y) = (b.0 - a.0, b.1 - a.1);
        let l = x.hypot(y);
        [(x / l) as f32, (y / l) as f32]
    };
    let r = f64::from(config.commander.NAV_ACC_RAD);
    let p = &config.position;
    // Fly it, keeping the vehicle's and the velocity setpoint's horizontal speed where the
    // vehicle first enters each corner's acceptance radius, as the planner sees it: by the
    // estimate (the truth is a GPS error away).
    let params = config
        .stack_params(&mission("survey").into())
        .expect("params");
    let mut sim = rtflight_laws::sim::ReferenceSim::new(&params).expect("sim");
    let mut entered = [None; 4];
    for _ in 0..120 * 800 {
        let t = sim.step();
        let setpoint = sim
            .store()
            .local_setpoint
            .expect("a setpoint")
            .value
            .velocity;
        let Some(estimate) = sim.store().local_position.map(|l| l.value) else {
            continue;
        };
        // The estimate in home's frame (its origin is the averaged first fixes).
        let (lat, lon) = rtflight_laws::geo::MapProjection::new(estimate.ref_lat, estimate.ref_lon)
            .reproject(
                f64::from(estimate.position.x),
                f64::from(estimate.position.y),
            );
        let (north, east) = rtflight_laws::geo::vector_to(home.0, home.1, lat, lon);
        for i in 1..4 {
            let wp = path[i];
            if entered[i].is_none() && (north - wp.0).hypot(east - wp.1) < r {
                let v = t.velocity.x.hypot(t.velocity.y) as f32;
                entered[i] = Some((v, setpoint.xy().norm()));
            }
        }
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    for i in 1..4 {
        let v_close = get_vel_close(
            p.MPC_XY_CRUISE,
            p.MPC_CRUISE_90,
            unit(path[i - 1], path[i]),
            unit(path[i], path[i + 1]),
        );
        let (v, v_sp) = entered[i].expect("reached the corner");
        eprintln!(
            "corner {i}: vehicle {v:.3} m/s, setpoint {v_sp:.3}, close-in speed {v_close:.3}"
        );
        // The setpoint has ramped down to the close-in speed.
        // (Within 0.1 m/s: the corner is entered by the estimate, which the EKF's output
        // predictor updates at IMU rate, between two setpoints of the 100 Hz ramp.)
        assert!(
            (v_sp - v_close).abs() < 0.1,
            "corner {i}: setpoint {v_sp:.2} m/s, close-in speed {v_close:.2}"
        );
        // The velocity loop (MPC_XY_VEL_P_ACC = 1.8/s, and v1.6.5 has no acceleration
        // feed-forward) lags the ramp by about 1 m/s, more at a sharper corner (1.6 m/s at
        // the last, entered by an estimate a GPS error from the truth); the vehicle has still
        // slowed from the cruise speed.
        assert!(
            v >= v_close - 0.2 && v < v_close + 1.8 && v < p.MPC_XY_CRUISE - 0.75,
            "corner {i}: {v:.2} m/s, close-in speed {v_close:.2}"
        );
    }
}

#[test]
fn with_the_px4_trajectory_the_survey_keeps_its_tilt_well_under_the_limit() {
    let (_, run) = px4_trajectory_survey();
    assert!(run.status.mission_completed, "not completed");
    // PX4's default accelerations (MPC_ACC_HOR 3 m/s², jerk 4) ask for about 17° of tilt;
    // the step setpoint drives the same survey to the 45° limit.
    let tilt = run.recorder.max_tilt.to_degrees();
    assert!(tilt < 30.0, "max tilt {tilt:.1}°");
    let (_, step) = with_trajectory("step", "survey");
    assert!(step.recorder.max_tilt.to_degrees() > 40.0);
    assert!(run.final_error() < 1.0, "{}", run.final_error());
}

#[test]
fn with_the_px4_trajectory_every_corner_is_taken_at_its_corner_speed() {
    use rtflight_laws::trajectory::max_speed_in_waypoint;
    let (config, run) = px4_trajectory_survey();
    let home = (config.plant.home_lat, config.plant.home_lon);
    let local = |lat: f64, lon: f64| rtflight_laws::geo::vector_to(home.0, home.1, lat, lon);
    // The survey's waypoints (north, east, altitude): the corner at (30 N, 30 E) joins two legs
    // at 12 m, a 90° turn; the others change altitude into the next leg (more than
    // NAV_MC_ALT_RAD), where PX4 stops.
    let corner = local(47.3980118, 8.5459927);
    let r = config.commander.NAV_ACC_RAD;
    let p = &config.position;
    let v_turn = max_speed_in_waypoint(90f32.to_radians(), p.MPC_XY_TRAJ_P * p.MPC_ACC_HOR, r);
    assert!((v_turn - 1.732).abs() < 1e-3);
    let horizontal = |t: &rtflight_laws::stages::GroundTruth| {
        (t.velocity.x * t.velocity.x + t.velocity.y * t.velocity.y).sqrt() as f32
    };
    let near = |t: &&rtflight_laws::stages::GroundTruth, wp: (f64, f64)| {
        ((t.position.x - wp.0).powi(2) + (t.position.y - wp.1).powi(2)).sqrt() < f64::from(r)
    };
    let at_corner = run
        .truth
        .iter()
        .find(|t| near(t, corner))
        .expect("the vehicle reached the corner");
    let v = horizontal(at_corner);
    // Entering the acceptance radius, the vehicle flies the corner speed; it lags its
    // trajectory by up to a few tenths of a m/s.
    assert!(
        (v - v_turn).abs() < 0.35,
        "{v:.2} m/s at the corner, corner speed {v_turn:.2}"
    );
    eprintln!("corner: {v:.3} m/s, corner speed {v_turn:.3}");
    // Where it stops, it enters the radius at the speed from which it can stop within it.
    let v_stop =
        rtflight_laws::trajectory::max_speed_from_distance(p.MPC_JERK_AUTO, p.MPC_ACC_HOR, r, 0.0);
    for wp in [local(47.3980118, 8.5455940), local(47.3977420, 8.5459927)] {
        let at = run.truth.iter().find(|t| near(t, wp)).expect("reached");
        let v = horizontal(at);
        eprintln!("stop: {v:.3} m/s, planned {v_stop:.3}");
        assert!(
            (v - v_stop).abs() < 0.35,
            "{v:.2} m/s at a stop, planned {v_stop:.2}"
        );
    }
}

/// The reference ready to fly the survey under `config`, and the truth's origin (home).
fn survey_sim(
    config: &rtflight_config::Config,
) -> (rtflight_laws::sim::ReferenceSim, (f64, f64, f64)) {
    let params = config
        .stack_params(&mission("survey").into())
        .expect("params");
    let sim = rtflight_laws::sim::ReferenceSim::new(&params).expect("sim");
    let p = &config.plant;
    (sim, (p.home_lat, p.home_lon, p.home_alt))
}

/// Flies the survey with `filter`; its accuracy against the truth.
fn survey_accuracy(
    filter: rtflight_laws::estimation::EstimatorFilter,
) -> (bool, rtflight_laws::estimation::accuracy::AccuracyReport) {
    let mut config = default_config();
    config.estimator.filter = filter;
    let (mut sim, home) = survey_sim(&config);
    let mut accuracy = rtflight_laws::estimation::accuracy::EstimationAccuracy::default();
    for _ in 0..150 * 800 {
        let step = sim.next_step();
        let truth = sim.step();
        let store = sim.store();
        if let Some(l) = store.local_position.filter(|l| l.step == step) {
            accuracy.observe_position(&truth, &l.value, home);
        }
        if let Some(a) = store.attitude.filter(|a| a.step == step) {
            accuracy.observe_attitude(&truth, &a.value);
        }
        if sim.status().is_some_and(|s| s.mission_completed) {
            return (true, accuracy.report());
        }
    }
    (false, accuracy.report())
}

/// With the plant's honest sensors (constant biases, scale errors, hard iron, a GPS that lags
/// 110 ms and wanders), the EKF (`[estimator] filter = "ekf"`) flies the survey to the landing
/// in the closed loop with every estimate closer to the truth than the complementary pair's,
/// which knows nothing of the lag or of the accelerometer's bias in the body frame.
#[test]
fn the_ekf_flies_the_survey_with_every_estimate_closer_to_the_truth() {
    use rtflight_laws::estimation::EstimatorFilter::{Complementary, Ekf};
    let (done, ekf) = survey_accuracy(Ekf);
    let (_, complementary) = survey_accuracy(Complementary);
    eprintln!("ekf: {ekf:?}\ncomplementary: {complementary:?}");
    assert!(done, "the EKF did not complete the survey");
    let figures = |r: &rtflight_laws::estimation::accuracy::AccuracyReport| {
        [
            ("position", r.position_rmse_m),
            ("vertical", r.vertical_rmse_m),
            ("velocity", r.velocity_rmse_mps),
            ("attitude", r.attitude_rmse_deg),
            ("yaw", r.yaw_rmse_deg),
            ("worst position", r.max_position_error_m),
        ]
    };
    for ((name, e), (_, c)) in figures(&ekf).into_iter().zip(figures(&complementary)) {
        assert!(e < c, "{name}: EKF {e} against {c}");
    }
    // The GPS's own wandering error (0.4 m horizontal, 0.6 m vertical) bounds both.
    assert!(ekf.position_rmse_m < 1.0, "{ekf:?}");
    assert!(ekf.position_samples > 1000, "{ekf:?}");
}

/// The goal, on the in-process reference: GPS off for 5 s mid-survey (30 s to 35 s),
/// and the EKF dead-reckons on its estimated accelerometer bias: the vehicle flies the survey
/// to its end with no failsafe, its valid estimate never more than 2 m from the truth. The
/// complementary pair, which knows no accelerometer bias in the body, strays further.
#[test]
fn the_ekf_flies_on_through_five_seconds_without_gps_within_two_metres_of_the_truth() {
    use rtflight_config::faults::SensorFaultSpec;
    use rtflight_laws::estimation::EstimatorFilter::{Complementary, Ekf};
    use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
    let fly = |filter| {
        let mut config = default_config();
        config.estimator.filter = filter;
        config.sensor_faults.push(SensorFaultSpec {
            sensor: FaultySensor::Gps,
            instance: 0,
            failure: Failure::Off,
            start_s: 30.0,
            duration_s: 5.0,
        });
        let (mut sim, home) = survey_sim(&config);
        let (mut worst, mut failsafe) = (0.0f64, false);
        for k in 0..150 * 800u64 {
            let step = sim.next_step();
            let truth = sim.step();
            let t = k as f64 / 800.0;
            if let Some(l) = sim.store().local_position.filter(|l| l.step == step)
                && (30.0..=37.0).contains(&t)
                && let Some(e) =
                    rtflight_laws::estimation::accuracy::position_error(&truth, &l.value, home)
            {
                worst = worst.max(e.iter().map(|x| x * x).sum::<f64>().sqrt());
            }
            failsafe |= sim.status().is_some_and(|s| s.failsafe);
            if sim.status().is_some_and(|s| s.mission_completed) {
                return (true, worst, failsafe);
            }
        }
        (false, worst, failsafe)
    };
    let (done, worst, failsafe) = fly(Ekf);
    let (_, complementary_worst, _) = fly(Complementary);
    eprintln!("worst estimate error: EKF {worst:.2} m, complementary {complementary_worst:.2} m");
    assert!(done && !failsafe, "the EKF's flight did not fly on");
    assert!(worst < 2.0, "{worst}");
    assert!(worst < complementary_worst, "{worst} {complementary_worst}");
}
