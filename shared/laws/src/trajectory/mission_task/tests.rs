//! The mission flight task's own tests (the stage's closed-loop ones are in
//! `crate::stages::checkpoint_tests` and the integration tests).
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
)]

use super::*;

#[test]
fn land_speed_follows_land_alt1_and_alt2() {
    assert_eq!(land_speed(20.0, 0.7, 1.5, 10.0, 5.0), 1.5);
    assert_eq!(land_speed(3.0, 0.7, 1.5, 10.0, 5.0), 0.7);
    assert!((land_speed(7.5, 0.7, 1.5, 10.0, 5.0) - 1.1).abs() < 1e-6);
    assert_eq!(land_speed(f32::NAN, 0.7, 1.5, 10.0, 5.0), 0.7);
}

fn v165_params() -> MissionTaskParams {
    MissionTaskParams {
        trajectory: MissionTrajectory::V165,
        ..crate::stages::checkpoint_tests::survey_params()
            .position
            .mission
    }
}

/// 20 "v1.6.5" mission steps of 10 ms with the vehicle at rest at the origin, heading
/// north, towards a waypoint 30 m north with the heading setpoint `yaw`; the horizontal
/// velocity setpoint after them.
fn v165_velocity_after_200_ms(yaw: f32) -> f32 {
    let mut task = MissionTask::new(v165_params());
    let lp = LocalPosition {
        position: Vec3::new(0.0, 0.0, -10.0),
        velocity: Vec3::zeros(),
        acceleration: Vec3::zeros(),
        heading: 0.0,
        xy_valid: true,
        z_valid: true,
        v_xy_valid: true,
        v_z_valid: true,
        ..LocalPosition::default()
    };
    let at = |x: f32| crate::mission::PositionSetpoint {
        valid: true,
        kind: SetpointKind::Position,
        position: Vec3::new(x, 0.0, -10.0),
        yaw,
        acceptance_radius: 2.0,
        ..crate::mission::PositionSetpoint::INVALID
    };
    let triplet = PositionSetpointTriplet {
        previous: at(0.0),
        current: at(30.0),
        next: crate::mission::PositionSetpoint::INVALID,
    };
    let mut v = 0.0;
    for _ in 0..20 {
        v = task.update(&triplet, &lp, 0.01).0.velocity.xy().norm();
    }
    v
}

#[test]
fn the_v1_6_5_trajectory_speeds_up_at_half_a_metre_per_second_squared_while_the_heading_is_off() {
    // Heading on the leg: the carrot (cruise · dt a step, times MPC_XY_P) sets the pace,
    // under the slew's MPC_ACC_HOR_MAX = 5 m/s²: 0.95 m/s after 200 ms.
    let aligned = v165_velocity_after_200_ms(0.0);
    assert!((aligned - 0.95).abs() < 1e-4, "{aligned}");
    // 5° off (under MIS_YAW_ERR = 12°): the same.
    assert_eq!(v165_velocity_after_200_ms(5f32.to_radians()), aligned);
    // 90° off: 0.5 m/s² until the vehicle has turned, 0.1 m/s after 200 ms.
    let off = v165_velocity_after_200_ms(90f32.to_radians());
    assert!((off - 0.1).abs() < 1e-5, "{off}");
}
