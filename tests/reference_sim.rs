//! The in-process reference simulation flying the project's missions with the estimator in
//! the loop (issue 2's acceptance scenarios).

mod common;

use common::*;
use rtflight_laws::control::control_math::AttitudeSetpointConversion::{
    self, Geometric, Linearized,
};

fn noiseless() -> rtflight_config::Config {
    let mut c = default_config();
    c.plant.noise = false;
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

#[test]
fn paper_scenario_with_realistic_noise_settles_within_half_a_metre() {
    for conversion in [Geometric, Linearized] {
        let run = fly(&default_config(), &mission("paper"), conversion, 120.0);
        assert!(
            run.status.mission_completed,
            "{conversion:?}: mission not completed"
        );
        let err = run.final_error();
        assert!(err < 0.5, "{conversion:?}: final error {err} m");
        let yaw = run.final_yaw_deg();
        assert!((yaw - 45.0).abs() < 15.0, "{conversion:?}: yaw {yaw}°");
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
    let metrics = |c: AttitudeSetpointConversion| {
        let run = fly(&noiseless(), &m, c, 120.0);
        assert!(run.status.mission_completed, "{c:?}");
        // The leg starts when the vehicle first moves 0.5 m along it.
        let along =
            |t: &rtflight_laws::stages::GroundTruth| (t.position.x + t.position.y) / 2f64.sqrt();
        let start = run.truth.iter().position(|t| along(t) > 0.5).unwrap();
        let leg = &run.truth[start..];
        let altitude_error = leg
            .iter()
            .map(|t| (-t.position.z - 10.0).abs())
            .fold(0.0, f64::max);
        let cross_track = leg
            .iter()
            .map(|t| ((t.position.x - t.position.y) / 2f64.sqrt()).abs())
            .fold(0.0, f64::max);
        let overshoot = leg.iter().map(|t| along(t) - 30.0).fold(0.0, f64::max);
        (
            altitude_error,
            cross_track,
            overshoot,
            run.recorder.max_tilt.to_degrees(),
        )
    };
    let (g_alt, g_xt, g_over, g_tilt) = metrics(Geometric);
    let (l_alt, l_xt, l_over, l_tilt) = metrics(Linearized);
    println!(
        "30 m diagonal leg at 12 m/s, heading north: geometric: max altitude error {g_alt:.3} m, max cross-track {g_xt:.3} m, \
         overshoot {g_over:.3} m, max tilt {g_tilt:.1}°; linearized: {l_alt:.3} m, {l_xt:.3} m, {l_over:.3} m, {l_tilt:.1}°"
    );
    assert!(
        l_alt > 1.2 * g_alt,
        "altitude error: linearized {l_alt} vs geometric {g_alt}"
    );
    assert!(
        l_xt > 1.2 * g_xt,
        "cross-track: linearized {l_xt} vs geometric {g_xt}"
    );
}

#[test]
fn the_same_seed_gives_an_identical_trajectory_and_another_seed_does_not() {
    let m = mission("paper");
    let a = fly(&default_config(), &m, Geometric, 10.0);
    let b = fly(&default_config(), &m, Geometric, 10.0);
    assert_eq!(a.truth.len(), b.truth.len());
    if let Some(i) = a.truth.iter().zip(&b.truth).position(|(x, y)| x != y) {
        panic!(
            "runs differ first at step {i}: {:?} vs {:?}",
            a.truth[i], b.truth[i]
        );
    }
    let mut other = default_config();
    other.plant.seed = 2;
    let c = fly(&other, &m, Geometric, 10.0);
    assert!(
        a.truth.iter().zip(&c.truth).any(|(x, y)| x != y),
        "seed has no effect"
    );
}

#[test]
fn iris_and_sih_presets_fly_the_paper_scenario() {
    for model in ["iris", "sih_quadx"] {
        let mut c = noiseless();
        c.plant.model = model.to_owned();
        // Their hover thrust differs from the x500's; the estimator learns it.
        let run = fly(&c, &mission("paper"), Geometric, 120.0);
        assert!(run.status.mission_completed, "{model}");
        assert!(run.final_error() < 0.2, "{model}: {}", run.final_error());
    }
}
