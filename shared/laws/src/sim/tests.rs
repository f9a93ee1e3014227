#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::*;
use crate::math::Quatd;

fn truth_at(position: Vec3d, attitude: Quatd) -> GroundTruth {
    GroundTruth {
        position,
        velocity: Vec3d::zeros(),
        attitude,
        angular_velocity: Vec3d::zeros(),
        acceleration: Vec3d::zeros(),
        on_ground: false,
        motor_command: [0.0; crate::model::MAX_ROTORS],
        motor_count: 4,
    }
}

#[test]
fn recorder_tracks_max_tilt_altitude_and_final_error() {
    let mut r = FlightRecorder::default();
    let tilt30 = Quatd::new(
        (15f64).to_radians().cos(),
        (15f64).to_radians().sin(),
        0.0,
        0.0,
    );
    r.observe(&truth_at(Vec3d::new(0.0, 0.0, -5.0), tilt30));
    r.observe(&truth_at(Vec3d::new(1.0, 1.0, -4.0), Quatd::identity()));
    assert!((r.max_tilt.to_degrees() - 30.0).abs() < 1e-9);
    assert_eq!(r.max_altitude, 5.0);
    assert!((r.final_error(&Vec3d::new(1.0, 1.0, -5.0)) - 1.0).abs() < 1e-12);
    assert_eq!(r.steps, 2);
}

#[test]
fn final_target_of_a_landing_mission_is_on_the_ground_below_the_last_position() {
    use crate::mission::MissionItem;
    let m = Mission::new(&[
        MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 10.0,
                east: -3.0,
            },
            5.0,
        ),
        MissionItem::new(ItemKind::Land, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    let t = mission_final_target(&m, 47.0, 8.0);
    assert!((t - Vec3d::new(10.0, -3.0, 0.0)).norm() < 1e-6);
    let m = Mission::new(&[MissionItem::new(
        ItemKind::Waypoint,
        Horizontal::Local {
            north: 1.0,
            east: 1.0,
        },
        5.0,
    )])
    .unwrap();
    assert!((mission_final_target(&m, 47.0, 8.0) - Vec3d::new(1.0, 1.0, -5.0)).norm() < 1e-6);
}

#[test]
fn a_mission_ending_with_a_return_ends_at_home() {
    let m = Mission::new(&[
        crate::mission::MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 5.0),
        crate::mission::MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 30.0,
                east: 0.0,
            },
            5.0,
        ),
        crate::mission::MissionItem::new(ItemKind::ReturnToLaunch, Horizontal::Here, f32::NAN),
    ])
    .unwrap();
    assert_eq!(mission_final_target(&m, 47.0, 8.0), Vec3d::zeros());
}

/// `rtflight bench soak` flies its mission over and over: a vehicle that completed its
/// mission, landed and disarmed arms and flies it again on the launcher's next
/// arm-and-start (a new sequence), and completes it again.
#[test]
fn a_landed_vehicle_flies_its_mission_again_on_a_new_arm_and_start() {
    let mut sim = ReferenceSim::new(&crate::stages::checkpoint_tests::survey_params()).unwrap();
    let completed = |sim: &ReferenceSim| sim.status().is_some_and(|s| s.mission_completed);
    let mut steps = 0u64;
    while !completed(&sim) {
        sim.step();
        steps += 1;
        assert!(steps < 800 * 300, "the first flight never completed");
    }
    let first = steps;
    sim.command(OperatorCommand {
        sequence: ARM_AND_START.sequence + 1,
        ..ARM_AND_START
    });
    let mut rearmed = false;
    for _ in 0..800 * 10 {
        sim.step();
        rearmed |= sim
            .status()
            .is_some_and(|s| s.armed && !s.mission_completed);
    }
    assert!(rearmed, "not re-armed: {:?}", sim.status());
    let mut again = 0u64;
    while !completed(&sim) {
        sim.step();
        again += 1;
        assert!(again < 800 * 300, "the second flight never completed");
    }
    // The same mission from the same place: about as long.
    let ratio = (again + 800 * 10) as f64 / first as f64;
    assert!((0.8..1.2).contains(&ratio), "{first} steps, then {again}");
}
