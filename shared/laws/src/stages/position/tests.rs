//! The position stage across an estimator reset: a jump the estimate announces (its reset
//! counter moved) is followed, not flown as an error.

use super::*;
use crate::math::{Euler321, rotate_vector};
use crate::sim::ReferenceSim;
use crate::stages::checkpoint_tests::survey_params;

/// Local position period at the default 100 Hz [ns].
const PERIOD_NS: u64 = 10_000_000;

/// The stage and its inputs 20 s into the survey (flying a leg), and the input the next
/// step would get.
fn flying(trajectory: MissionTrajectory) -> (PositionStage, PositionInputs) {
    let mut params = survey_params();
    params.position.mission.trajectory = trajectory;
    let mut sim = ReferenceSim::new(&params).unwrap();
    for _ in 0..20 * 800 {
        sim.step();
    }
    let stage = sim.stages_mut().position.clone();
    assert_eq!(
        sim.store().setpoint.map(|s| s.value.current.kind),
        Some(crate::mission::SetpointKind::Position),
        "not on a leg"
    );
    let st = sim.store();
    let inputs = PositionInputs {
        local_position: st.local_position.unwrap(),
        setpoint: st.setpoint,
        status: st.status,
        offboard: None,
    };
    (stage, inputs)
}

/// The attitude setpoints of `steps` steps from `inputs`, the estimate moved by `jump`
/// (position, velocity, heading) from the first, and `resets` announcing it or not.
fn fly(
    mut stage: PositionStage,
    inputs: PositionInputs,
    jump: (Vec3, Vec3, f32),
    announce: bool,
    steps: u64,
) -> Vec<AttitudeSetpoint> {
    let mut lp = inputs.local_position;
    lp.value.position += jump.0;
    lp.value.velocity += jump.1;
    lp.value.heading = crate::math::wrap_pi(lp.value.heading + jump.2);
    if announce {
        let r = &mut lp.value.resets;
        r.reset_xy([jump.0.x, jump.0.y]);
        r.reset_vxy([jump.1.x, jump.1.y]);
        r.z_counter = r.z_counter.wrapping_add(1);
        r.delta_z = jump.0.z;
        r.vz_counter = r.vz_counter.wrapping_add(1);
        r.delta_vz = jump.1.z;
        r.reset_heading(jump.2);
    }
    (1..=steps)
        .map(|k| {
            let mut now = lp;
            now.timestamp_ns += k * PERIOD_NS;
            now.value.position += lp.value.velocity * (k as f32 * 0.01);
            let o = stage.step(&PositionInputs {
                local_position: now,
                ..inputs
            });
            o.attitude_setpoint
        })
        .collect()
}

/// The largest difference between two runs' setpoints, `b`'s heading taken back by
/// `heading`: the thrust vector in NED, and the heading [rad]. (A heading reset turns the
/// estimate's heading, not NED: the thrust stays, the heading setpoint turns with it.)
fn largest_difference(a: &[AttitudeSetpoint], b: &[AttitudeSetpoint], heading: f32) -> (f32, f32) {
    let thrust = |s: &AttitudeSetpoint| rotate_vector(&s.q_d, &s.thrust_body);
    let yaw = |s: &AttitudeSetpoint| Euler321::from_quat(&s.q_d).yaw;
    a.iter().zip(b).fold((0.0f32, 0.0f32), |(t, r), (x, y)| {
        (
            t.max((thrust(x) - thrust(y)).norm()),
            r.max(crate::math::wrap_pi(yaw(y) - heading - yaw(x)).abs()),
        )
    })
}

#[test]
fn an_announced_reset_moves_the_setpoints_with_the_estimate() {
    for trajectory in [MissionTrajectory::Px4, MissionTrajectory::V165] {
        reset_followed(trajectory);
    }
}

fn reset_followed(trajectory: MissionTrajectory) {
    let (stage, inputs) = flying(trajectory);
    let jump = (Vec3::new(6.0, -4.0, 1.5), Vec3::new(0.8, -0.5, 0.3), 0.4);
    let nothing = (Vec3::zeros(), Vec3::zeros(), 0.0);
    // The step after the reset sets what the step without one would have. (Later steps part
    // as they should: the mission's waypoints are global, and the reset moved the vehicle
    // against them; the heading turns back to the bearing at MPC_YAWRAUTO_MAX.) v1.6.5's
    // carrot lies on the leg between the global waypoints, so it moves at once; its velocity
    // slew (MPC_ACC_HOR_MAX) bounds what that does to the setpoint.
    let tolerance = match trajectory {
        MissionTrajectory::V165 => 0.03,
        _ => 1e-4,
    };
    let steady = fly(stage.clone(), inputs, nothing, false, 1);
    let followed = fly(stage.clone(), inputs, jump, true, 1);
    let (thrust, angle) = largest_difference(&steady, &followed, jump.2);
    let followed_thrust = thrust;
    assert!(
        thrust < tolerance && angle.to_degrees() < 1.0,
        "{trajectory}: a reset changed the setpoint by {thrust:.4} thrust, {:.2}°",
        angle.to_degrees()
    );
    // The same jump unannounced is flown as the error it looks like: the test can tell.
    let flown = fly(stage, inputs, jump, false, 1);
    let (thrust, angle) = largest_difference(&steady, &flown, 0.0);
    assert!(
        thrust > (5.0 * followed_thrust).max(0.05) || angle.to_degrees() > 5.0,
        "{trajectory}: an unannounced jump barely moved the setpoint ({thrust:.4}, {:.2}°)",
        angle.to_degrees()
    );
}

#[test]
fn a_rejected_estimate_is_a_failsafe_only_while_armed() {
    let (stage, inputs) = flying(MissionTrajectory::Px4);
    let mut lost = inputs;
    lost.local_position.timestamp_ns += PERIOD_NS;
    lost.local_position.value.position = Vec3::repeat(f32::NAN);
    lost.local_position.value.velocity = Vec3::repeat(f32::NAN);
    assert!(
        stage.clone().step(&lost).failsafe,
        "flying on a rejected estimate is the fallback ladder"
    );
    // On the ground, disarmed, before the first valid estimate: nothing flies.
    let mut status = lost.status.unwrap();
    status.value.armed = false;
    lost.status = Some(status);
    assert!(!stage.clone().step(&lost).failsafe);
}
