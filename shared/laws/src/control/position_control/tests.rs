//! Ports of PX4 `src/modules/mc_pos_control/PositionControl/PositionControlTest.cpp`
//! (`PositionControlTest.*`, `PositionControlBasicTest.*`, `PositionControlBasicDirectionTest.*`,
//! every TEST/TEST_F, from the revision that takes a `trajectory_setpoint` and reads Euler
//! angles from `q_d`), then rtflight's own checks: ordering details of §1.4, NaN/∞ in every
//! input field, saturation invariants over random inputs, and closed-loop convergence.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use crate::control::control_math::{thrust_to_attitude, thrust_to_attitude_linearized};
use crate::math::{Euler321, dcm_z, rotate_vector};
use core::f32::consts::FRAC_PI_2;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// `EXPECT_FLOAT_EQ` for an f32 port (px4-reference.md §0.3): 1e-5 absolute or relative.
#[track_caller]
fn float_eq(a: f32, b: f32) {
    let tol = 1e-5 * a.abs().max(b.abs()).max(1.0);
    assert!((a - b).abs() <= tol, "{a} != {b}");
}

/// `EXPECT_EQ` on matrix types: element-wise |a − b| ≤ 1e-4, NaN == NaN.
#[track_caller]
fn vec_eq(a: &Vec3, b: &Vec3) {
    for i in 0..3 {
        let ok = (a[i].is_nan() && b[i].is_nan()) || (a[i] - b[i]).abs() <= 1e-4;
        assert!(ok, "{a:?} != {b:?}");
    }
}

fn tilt_of(q: &crate::math::Quat) -> f32 {
    dcm_z(q).z.clamp(-1.0, 1.0).acos()
}

/// Tiny deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let u = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * u
    }
    fn vec3(&mut self, r: f32) -> Vec3 {
        Vec3::new(
            self.uniform(-r, r),
            self.uniform(-r, r),
            self.uniform(-r, r),
        )
    }
    fn chance(&mut self, p: f32) -> bool {
        self.uniform(0.0, 1.0) < p
    }
}

const MAXIMUM_THRUST: f32 = 0.9;
const HORIZONTAL_THRUST_MARGIN: f32 = 0.3;

/// The `PositionControlBasicTest` fixture's tuning.
fn basic_params() -> PositionControlParams {
    PositionControlParams {
        gain_pos_p: Vec3::new(1.0, 1.0, 1.0),
        gain_vel_p: Vec3::new(20.0, 20.0, 20.0),
        gain_vel_i: Vec3::new(20.0, 20.0, 20.0),
        gain_vel_d: Vec3::new(20.0, 20.0, 20.0),
        lim_thr_xy_margin: HORIZONTAL_THRUST_MARGIN,
        decouple_horizontal_and_vertical_acceleration: true,
        hover_thrust: 0.5,
        attitude_setpoint_conversion: AttitudeSetpointConversion::Geometric,
    }
}

/// The fixture's limits: 1 m/s everywhere, thrust [0.1, 0.9], tilt 1 rad.
fn basic_limits() -> PositionControlLimits {
    PositionControlLimits {
        vel_horizontal: 1.0,
        vel_up: 1.0,
        vel_down: 1.0,
        thr_min: 0.1,
        thr_max: MAXIMUM_THRUST,
        tilt: 1.0,
    }
}

/// PX4's `PositionControlBasicTest` fixture: controller, input setpoint, outputs; `run()` is
/// `runController()` (update with dt = 0.1 s, then read both setpoints).
struct Basic {
    ctl: PositionControl,
    input: PositionControlInput,
    out: LocalPositionSetpoint,
    att: AttitudeSetpoint,
}

impl Basic {
    fn new() -> Self {
        let ctl = PositionControl::new(&basic_params());
        Self {
            out: ctl.local_position_setpoint(),
            att: ctl.attitude_setpoint(AttitudeSetpointConversion::Geometric),
            ctl,
            input: PositionControlInput {
                setpoint: TrajectorySetpoint::empty(),
                states: PositionControlStates::default(),
                limits: basic_limits(),
            },
        }
    }

    fn run(&mut self) -> bool {
        let r = self.ctl.update(&self.input, 0.1);
        self.out = self.ctl.local_position_setpoint();
        self.att = self
            .ctl
            .attitude_setpoint(AttitudeSetpointConversion::Geometric);
        r.is_ok()
    }

    fn euler(&self) -> Euler321 {
        Euler321::from_quat(&self.att.q_d)
    }

    /// `PositionControlBasicDirectionTest::checkDirection`.
    fn check_direction(&self) {
        let thrust = self.out.thrust;
        assert!(
            thrust.x > 0.0 && thrust.y > 0.0 && thrust.z < 0.0,
            "{thrust:?}"
        );
        let body_z = dcm_z(&self.att.q_d);
        assert!(
            body_z.x < 0.0 && body_z.y < 0.0 && body_z.z > 0.0,
            "{body_z:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// PositionControlTest.cpp
// ---------------------------------------------------------------------------------------------

/// PositionControlTest.cpp, PositionControlTest.EmptySetpoint
#[test]
fn empty_setpoint() {
    // PX4 default-constructs the controller; ours needs params, which do not affect the outputs.
    let ctl = PositionControl::new(&basic_params());
    let out = ctl.local_position_setpoint();
    vec_eq(&out.position, &Vec3::zeros());
    float_eq(out.yaw, 0.0);
    float_eq(out.yawspeed, 0.0);
    vec_eq(&out.velocity, &Vec3::zeros());
    vec_eq(&out.acceleration, &Vec3::zeros());
    vec_eq(&out.thrust, &Vec3::zeros());

    let att = ctl.attitude_setpoint(AttitudeSetpointConversion::Geometric);
    let e = Euler321::from_quat(&att.q_d);
    float_eq(e.roll, 0.0);
    float_eq(e.pitch, 0.0);
    float_eq(e.yaw, 0.0);
    float_eq(att.yaw_sp_move_rate, 0.0);
    assert!(
        (att.q_d.coords - crate::math::Quat::identity().coords)
            .abs()
            .max()
            <= 1e-4
    );
    vec_eq(&att.thrust_body, &Vec3::zeros());
    // PX4 also checks reset_integral and fw_control_yaw_wheel are false: rtflight's
    // AttitudeSetpoint has no such fields.
}

/// PositionControlTest.cpp, PositionControlBasicDirectionTest.PositionDirection
#[test]
fn position_direction() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(0.1, 0.1, -0.1);
    assert!(t.run());
    t.check_direction();
}

/// PositionControlTest.cpp, PositionControlBasicDirectionTest.VelocityDirection
#[test]
fn velocity_direction() {
    let mut t = Basic::new();
    t.input.setpoint.velocity = Vec3::new(0.1, 0.1, -0.1);
    assert!(t.run());
    t.check_direction();
}

/// PositionControlTest.cpp, PositionControlBasicTest.TiltLimit
#[test]
fn tilt_limit() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(10.0, 10.0, 0.0);
    assert!(t.run());
    let angle = tilt_of(&t.att.q_d);
    assert!(angle > 0.0 && angle <= 1.0, "{angle}");

    // PX4 calls setTiltLimit(0.5); here the limit is part of the step's input.
    t.input.limits.tilt = 0.5;
    assert!(t.run());
    let angle = tilt_of(&t.att.q_d);
    assert!(angle > 0.0 && angle <= 0.50001, "{angle}");
}

/// PositionControlTest.cpp, PositionControlBasicTest.VelocityLimit
#[test]
fn velocity_limit() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(10.0, 10.0, -10.0);
    assert!(t.run());
    assert!(t.out.velocity.xy().norm() <= 1.0);
    assert!(t.out.velocity.z.abs() <= 1.0);
}

/// PositionControlTest.cpp, PositionControlBasicTest.PositionControlMaxThrustLimit
///
/// An older stored revision expected thrust_xy = 0 and a level attitude here; current `main`
/// (px4-reference.md §1.4 step 6) keeps min(|thr_xy|, margin) horizontally, as asserted below.
#[test]
fn position_control_max_thrust_limit() {
    // Given a setpoint that drives the controller into vertical and horizontal saturation,
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(10.0, 10.0, -10.0);
    // when it runs for one iteration,
    t.run();
    let thrust = t.out.thrust;
    // then the thrust vector length is limited by the maximum,
    float_eq(thrust.norm(), MAXIMUM_THRUST);
    // the horizontal thrust by its margin,
    let m = HORIZONTAL_THRUST_MARGIN;
    float_eq(thrust.x, m / 2.0_f32.sqrt());
    float_eq(thrust.y, m / 2.0_f32.sqrt());
    float_eq(thrust.z, -(MAXIMUM_THRUST * MAXIMUM_THRUST - m * m).sqrt());
    // the collective thrust by the maximum,
    assert_eq!(t.att.thrust_body.x, 0.0);
    assert_eq!(t.att.thrust_body.y, 0.0);
    float_eq(t.att.thrust_body.z, -MAXIMUM_THRUST);
    // and the margin gives a roll of asin(margin/√2 / max). (PX4 leaves the pitch check
    // commented out: the heading-aligned construction couples it.)
    float_eq(
        t.euler().roll,
        ((m / 2.0_f32.sqrt()) / MAXIMUM_THRUST).asin(),
    );
}

/// PositionControlTest.cpp, PositionControlBasicTest.PositionControlMinThrustLimit
#[test]
fn position_control_min_thrust_limit() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(10.0, 0.0, 10.0);
    t.run();
    float_eq(t.out.thrust.norm(), 0.1);
    float_eq(t.att.thrust_body.z, -0.1);
    float_eq(t.euler().roll, 0.0);
    float_eq(t.euler().pitch, -1.0);
}

/// PositionControlTest.cpp, PositionControlBasicTest.FailsafeInput
#[test]
fn failsafe_input() {
    let mut t = Basic::new();
    t.input.setpoint.acceleration = Vec3::new(0.0, 0.0, f32::NAN);
    t.input.setpoint.velocity.z = 0.1;
    assert!(t.run());
    float_eq(t.att.thrust_body.x, 0.0);
    float_eq(t.att.thrust_body.y, 0.0);
    assert!(
        t.out.thrust.z < -0.1 && t.out.thrust.z > -0.5,
        "{:?}",
        t.out.thrust
    );
    assert!(t.att.thrust_body.z > -0.5 && t.att.thrust_body.z <= -0.1);
}

/// PositionControlTest.cpp, PositionControlBasicTest.IdleThrustInput
#[test]
fn idle_thrust_input() {
    // High downwards acceleration to make sure there's no thrust: minimum thrust.
    let mut t = Basic::new();
    t.input.setpoint.acceleration = Vec3::new(0.0, 0.0, 100.0);
    assert!(t.run());
    float_eq(t.out.thrust.x, 0.0);
    float_eq(t.out.thrust.y, 0.0);
    float_eq(t.out.thrust.z, -0.1);
}

/// PositionControlTest.cpp, PositionControlBasicTest.InputCombinationsPosition
#[test]
fn input_combinations_position() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(0.1, 0.2, 0.3);
    assert!(t.run());
    float_eq(t.out.position.x, 0.1);
    float_eq(t.out.position.y, 0.2);
    float_eq(t.out.position.z, 0.3);
    assert!(t.out.velocity.iter().all(|v| !v.is_nan()));
    assert!(t.out.thrust.iter().all(|v| !v.is_nan()));
}

/// PositionControlTest.cpp, PositionControlBasicTest.InputCombinationsPositionVelocity
#[test]
fn input_combinations_position_velocity() {
    let mut t = Basic::new();
    t.input.setpoint.velocity.x = 0.1;
    t.input.setpoint.velocity.y = 0.2;
    t.input.setpoint.position.z = 0.3; // altitude
    assert!(t.run());
    assert!(t.out.position.x.is_nan());
    assert!(t.out.position.y.is_nan());
    float_eq(t.out.position.z, 0.3);
    float_eq(t.out.velocity.x, 0.1);
    float_eq(t.out.velocity.y, 0.2);
    assert!(!t.out.velocity.z.is_nan());
    assert!(t.out.thrust.iter().all(|v| !v.is_nan()));
}

/// PositionControlTest.cpp, PositionControlBasicTest.SetpointValiditySimple
#[test]
fn setpoint_validity_simple() {
    let mut t = Basic::new();
    assert!(!t.run());
    t.input.setpoint.position.x = 0.1;
    assert!(!t.run());
    t.input.setpoint.position.y = 0.2;
    assert!(!t.run());
    t.input.setpoint.acceleration.z = 0.3;
    assert!(t.run());
}

/// Setpoint field `j` in PX4's loop order: x: p, v, a; y: p, v, a; z: p, v, a.
fn setpoint_field(sp: &mut TrajectorySetpoint, j: usize) -> &mut f32 {
    let axis = j / 3;
    match j % 3 {
        0 => &mut sp.position[axis],
        1 => &mut sp.velocity[axis],
        _ => &mut sp.acceleration[axis],
    }
}

/// PositionControlTest.cpp, PositionControlBasicTest.SetpointValidityAllCombinations
#[test]
fn setpoint_validity_all_combinations() {
    // Every combination of set and unset (NaN) setpoints is accepted or rejected correctly.
    let mut t = Basic::new();
    for combination in 0u32..512 {
        t.input.setpoint = TrajectorySetpoint::empty();
        for j in 0..9 {
            if combination & (1 << j) != 0 {
                // Arbitrary finite values; some clearly hit the limits.
                *setpoint_field(&mut t.input.setpoint, j as usize) =
                    combination as f32 / (j + 1) as f32;
            }
        }
        // At least one setpoint per axis, and xy setpoints in pairs.
        let has_x = combination & 7 != 0;
        let has_y = (combination >> 3) & 7 != 0;
        let has_z = (combination >> 6) & 7 != 0;
        let has_xy_pairs = (combination & 7) == ((combination >> 3) & 7);
        let expected = has_x && has_y && has_z && has_xy_pairs;
        assert_eq!(
            t.run(),
            expected,
            "combination {combination}: {:?} → {:?}",
            t.input.setpoint,
            t.out
        );
    }
}

/// PositionControlTest.cpp, PositionControlBasicTest.InvalidState
#[test]
fn invalid_state() {
    let mut t = Basic::new();
    t.input.setpoint.position = Vec3::new(0.1, 0.2, 0.3);

    let mut states = PositionControlStates::default();
    states.position.x = f32::NAN;
    t.input.states = states;
    assert!(!t.run());

    states.velocity.x = f32::NAN;
    t.input.states = states;
    assert!(!t.run());

    states.position.x = 0.0;
    t.input.states = states;
    assert!(!t.run());

    states.velocity.x = 0.0;
    states.acceleration.y = f32::NAN;
    t.input.states = states;
    assert!(!t.run());
}

/// PositionControlTest.cpp, PositionControlBasicTest.UpdateHoverThrust
#[test]
fn update_hover_thrust() {
    // Given some hover thrust and zero velocity change,
    let mut t = Basic::new();
    let hover_thrust = 0.6;
    t.ctl.set_params(&PositionControlParams {
        hover_thrust,
        ..basic_params()
    });
    t.input.setpoint.velocity = Vec3::zeros();
    // when the controller runs, the output thrust equals the hover thrust.
    assert!(t.run());
    assert!(
        (t.out.thrust.z + hover_thrust).abs() <= 1e-6,
        "{}",
        t.out.thrust.z
    );
    // When a new hover thrust arrives through the update function,
    t.ctl.update_hover_thrust(0.7);
    assert!(t.run());
    // the integral absorbs it and the output is still the same.
    assert!(
        (t.out.thrust.z + hover_thrust).abs() <= 1e-6,
        "{}",
        t.out.thrust.z
    );
}

/// PositionControlTest.cpp, PositionControlBasicTest.IntegratorWindupWithInvalidSetpoint
#[test]
fn integrator_windup_with_invalid_setpoint() {
    // Given a run with an invalid setpoint containing some valid values (z all NaN),
    let mut t = Basic::new();
    t.input.setpoint.position.x = 0.1;
    t.input.setpoint.position.y = 0.2;
    assert!(!t.run());
    // when the controller then runs with a valid setpoint,
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::zeros(), f32::NAN);
    assert!(t.run());
    // the integral did not wind up and produce a deviation.
    float_eq(t.euler().roll, 0.0);
    float_eq(t.euler().pitch, 0.0);
}

// ---------------------------------------------------------------------------------------------
// rtflight: ordering details of px4-reference.md §1
// ---------------------------------------------------------------------------------------------

#[test]
fn yaw_nan_holds_current_yaw_and_yawspeed_nan_is_zero() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::zeros(), f32::NAN);
    t.input.states.yaw = 1.2;
    assert!(t.run());
    float_eq(t.out.yaw, 1.2);
    float_eq(t.out.yawspeed, 0.0);
    float_eq(t.euler().yaw, 1.2);
    float_eq(t.att.yaw_sp_move_rate, 0.0);
    // Committed values pass through; ∞ is uncommitted too (PX4_ISFINITE).
    t.input.setpoint.yaw = -0.4;
    t.input.setpoint.yawspeed = 0.3;
    assert!(t.run());
    float_eq(t.euler().yaw, -0.4);
    float_eq(t.att.yaw_sp_move_rate, 0.3);
    t.input.setpoint.yaw = f32::INFINITY;
    t.input.setpoint.yawspeed = f32::NEG_INFINITY;
    assert!(t.run());
    float_eq(t.out.yaw, 1.2);
    float_eq(t.out.yawspeed, 0.0);
}

#[test]
fn invalid_input_leaves_state_untouched_and_echoes_inputs() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::position(Vec3::new(1.0, -1.0, -2.0), 0.3);
    for _ in 0..3 {
        assert!(t.run());
    }
    let integral = t.ctl.integral();
    let thrust = t.out.thrust;
    assert!(integral.norm() > 0.0);
    // Velocity setpoint without a velocity estimate: invalid.
    t.input.setpoint = TrajectorySetpoint::position_velocity(
        Vec3::new(1.0, -1.0, -2.0),
        Vec3::new(0.5, 0.5, f32::NAN),
        f32::NAN,
    );
    t.input.states.velocity.y = f32::NAN;
    let r = t.ctl.update(&t.input, 0.1);
    assert_eq!(r, Err(PositionControlError::InvalidInput));
    assert_eq!(t.ctl.integral(), integral);
    let out = t.ctl.local_position_setpoint();
    assert_eq!(out.thrust, thrust);
    vec_eq(&out.velocity, &Vec3::new(0.5, 0.5, f32::NAN));
    assert!(out.yaw.is_nan() && out.yawspeed.is_nan());
}

#[test]
fn invalid_dt_is_rejected_before_running() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::new(0.3, 0.0, 0.0), 0.0);
    for dt in [f32::NAN, f32::INFINITY, -0.01] {
        assert_eq!(
            t.ctl.update(&t.input, dt),
            Err(PositionControlError::InvalidDt)
        );
        assert_eq!(t.ctl.integral(), Vec3::zeros());
        assert_eq!(t.ctl.local_position_setpoint().thrust, Vec3::zeros());
    }
    assert!(t.ctl.update(&t.input, 0.0).is_ok());
    assert_eq!(t.ctl.integral(), Vec3::zeros());
}

#[test]
fn nan_velocity_derivative_passes_validity_but_not_the_final_check() {
    // §1.2: v̇ is only required where a velocity setpoint is given; with a position-only
    // setpoint a NaN v̇ reaches the PID and the final finiteness check fails.
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::position(Vec3::new(1.0, 0.0, 0.0), 0.0);
    t.input.states.acceleration.x = f32::NAN;
    assert_eq!(
        t.ctl.update(&t.input, 0.1),
        Err(PositionControlError::NonFiniteOutput)
    );
    // PX4 advanced the integrator on that run (the computation ran); it stays finite.
    assert!(crate::math::all_finite(&t.ctl.integral()));
    // With an acceleration feed-forward on that axis the NaN PID term is ignored: valid.
    t.input.setpoint.acceleration = Vec3::new(0.5, 0.0, f32::NAN);
    assert!(t.ctl.update(&t.input, 0.1).is_ok());
    float_eq(t.ctl.local_position_setpoint().acceleration.x, 0.5);
}

#[test]
fn nan_yaw_setpoint_and_nan_yaw_estimate_fail_the_final_check() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::zeros(), f32::NAN);
    t.input.states.yaw = f32::NAN;
    assert_eq!(
        t.ctl.update(&t.input, 0.1),
        Err(PositionControlError::NonFiniteOutput)
    );
    t.input.setpoint.yaw = 0.2;
    assert!(t.ctl.update(&t.input, 0.1).is_ok());
}

#[test]
fn vertical_integral_is_clamped_before_use_not_after() {
    // K_vi,z large so one step winds I_z past g while the thrust is not saturated.
    let params = PositionControlParams {
        gain_vel_p: Vec3::new(1.0, 1.0, 1.0),
        gain_vel_i: Vec3::new(1.0, 1.0, 200.0),
        gain_vel_d: Vec3::zeros(),
        ..basic_params()
    };
    let mut ctl = PositionControl::new(&params);
    let input = PositionControlInput {
        setpoint: TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, 1.0), 0.0),
        states: PositionControlStates::default(),
        limits: basic_limits(),
    };
    ctl.update(&input, 0.1).unwrap();
    // e_z = 1: a_z = 1, thrust −h·(1 − 1/g) is above T_min, so I_z = 200·1·0.1 = 20 > g.
    float_eq(ctl.integral().z, 20.0);
    ctl.update(&input, 0.1).unwrap();
    // Next step uses the clamped I_z = g: a_z = 1 + g, and the thrust is now at the minimum
    // with e_z ≥ 0, so the vertical anti-windup freezes I_z at the clamped value.
    float_eq(ctl.local_position_setpoint().acceleration.z, 1.0 + ONE_G);
    float_eq(ctl.local_position_setpoint().thrust.z, -0.1);
    float_eq(ctl.integral().z, ONE_G);
}

#[test]
fn vertical_anti_windup_at_both_thrust_limits() {
    let mut t = Basic::new();
    // Descend demand at minimum thrust (e_z ≥ 0, thr_z ≥ −T_min): I_z frozen.
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, 1.0), 0.0);
    t.input.states.velocity.z = -1.0;
    assert!(t.run());
    float_eq(t.out.thrust.z, -0.1);
    assert_eq!(t.ctl.integral().z, 0.0);
    // Climb demand beyond maximum thrust (e_z ≤ 0, thr_z ≤ −T_max before saturation): frozen.
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, -1.0), 0.0);
    t.input.states.velocity.z = 1.0;
    assert!(t.run());
    float_eq(t.out.thrust.z, -MAXIMUM_THRUST);
    assert_eq!(t.ctl.integral().z, 0.0);
    // Unsaturated: integrates e_z·K_vi·dt.
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, -0.01), 0.0);
    t.input.states.velocity.z = 0.0;
    assert!(t.run());
    float_eq(t.ctl.integral().z, -0.01 * 20.0 * 0.1);
}

#[test]
fn horizontal_tracking_anti_windup_only_when_saturated() {
    let params = PositionControlParams {
        gain_vel_p: Vec3::new(2.0, 2.0, 4.0),
        gain_vel_i: Vec3::new(0.5, 0.5, 1.0),
        gain_vel_d: Vec3::zeros(),
        ..basic_params()
    };
    let dt = 0.02;
    let limits = PositionControlLimits {
        vel_horizontal: 10.0,
        ..basic_limits()
    };
    // Unsaturated: plain integration of the error.
    let mut ctl = PositionControl::new(&params);
    let sp = TrajectorySetpoint::velocity(Vec3::new(0.3, -0.2, 0.0), 0.0);
    let input = PositionControlInput {
        setpoint: sp,
        states: PositionControlStates::default(),
        limits,
    };
    ctl.update(&input, dt).unwrap();
    let i = ctl.integral();
    float_eq(i.x, 0.3 * 0.5 * dt);
    float_eq(i.y, -0.2 * 0.5 * dt);
    // Saturated (large error, tilt limit): e_xy − (2/K_vp,x)(a_sp,xy − a_produced,xy).
    let mut ctl = PositionControl::new(&params);
    let sp = TrajectorySetpoint::velocity(Vec3::new(8.0, 6.0, 0.0), 0.0);
    let input = PositionControlInput {
        setpoint: sp,
        states: PositionControlStates::default(),
        limits,
    };
    ctl.update(&input, dt).unwrap();
    let out = ctl.local_position_setpoint();
    let produced = out.thrust.xy() * (ONE_G / 0.5);
    assert!(out.acceleration.xy().norm() > produced.norm());
    let e = Vec2::new(8.0, 6.0) - (out.acceleration.xy() - produced) * (2.0 / 2.0);
    let i = ctl.integral();
    float_eq(i.x, e.x * 0.5 * dt);
    float_eq(i.y, e.y * 0.5 * dt);
    // The correction opposes the windup: smaller than the raw error integral.
    assert!(i.xy().norm() < Vec2::new(8.0, 6.0).norm() * 0.5 * dt);
}

#[test]
fn uncommitted_error_components_are_not_integrated() {
    // z velocity only, xy acceleration feed-forward: e_xy is NaN and must not reach I_xy.
    let mut t = Basic::new();
    t.input.setpoint.velocity.z = -0.01;
    t.input.setpoint.acceleration = Vec3::new(0.5, -0.5, f32::NAN);
    assert!(t.run());
    let i = t.ctl.integral();
    assert_eq!((i.x, i.y), (0.0, 0.0));
    assert!(i.z != 0.0);
}

#[test]
fn minimum_thrust_floor_is_0_001() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::idle();
    for thr_min in [0.0, -1.0, f32::NAN] {
        t.input.limits.thr_min = thr_min;
        assert!(t.run());
        vec_eq(&t.out.thrust, &Vec3::new(0.0, 0.0, -0.001));
        // Still enough to derive a level attitude.
        float_eq(tilt_of(&t.att.q_d), 0.0);
    }
}

#[test]
fn hover_thrust_is_clamped_and_bad_estimates_ignored() {
    let ctl = PositionControl::new(&PositionControlParams {
        hover_thrust: 0.95,
        ..basic_params()
    });
    float_eq(ctl.hover_thrust(), 0.9);
    let mut t = Basic::new();
    t.ctl.set_params(&PositionControlParams {
        hover_thrust: 0.01,
        ..basic_params()
    });
    float_eq(t.ctl.hover_thrust(), 0.05);
    t.ctl.set_params(&basic_params());
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::zeros(), 0.0);
    assert!(t.run());
    let thrust_z = t.out.thrust.z;
    // Clamped estimate: the bump uses the clamped value, so the thrust is still continuous.
    t.ctl.update_hover_thrust(1.5);
    float_eq(t.ctl.hover_thrust(), 0.9);
    assert!(t.run());
    float_eq(t.out.thrust.z, thrust_z);
    // NaN and ∞ estimates are ignored.
    let i = t.ctl.integral();
    t.ctl.update_hover_thrust(f32::NAN);
    t.ctl.update_hover_thrust(f32::INFINITY);
    float_eq(t.ctl.hover_thrust(), 0.9);
    assert_eq!(t.ctl.integral(), i);
}

#[test]
fn hover_thrust_update_skips_the_bump_without_an_acceleration_setpoint() {
    // After an invalid step a_sp echoes the NaN input: no bump, no NaN integrator.
    let mut t = Basic::new();
    assert!(!t.run());
    t.ctl.update_hover_thrust(0.7);
    assert_eq!(t.ctl.integral(), Vec3::zeros());
    float_eq(t.ctl.hover_thrust(), 0.7);
}

#[test]
fn margin_larger_than_max_thrust_is_non_finite() {
    // PX4 quirk kept: with M_xy > T_max and |thr_xy| > T_max the vertical cap is
    // −sqrt(T_max² − M²) = NaN; the final check reports it (config validation must prevent it).
    let params = PositionControlParams {
        lim_thr_xy_margin: 0.5,
        ..basic_params()
    };
    let mut ctl = PositionControl::new(&params);
    let input = PositionControlInput {
        setpoint: TrajectorySetpoint::position(Vec3::new(10.0, 10.0, -10.0), 0.0),
        states: PositionControlStates::default(),
        limits: PositionControlLimits {
            thr_max: 0.4,
            ..basic_limits()
        },
    };
    assert_eq!(
        ctl.update(&input, 0.1),
        Err(PositionControlError::NonFiniteOutput)
    );
}

#[test]
fn acc_decouple_option() {
    // a_sp = (3, 0, −4): decoupled tilt atan(3/g), coupled atan(3/(g + 4)); the vertical
    // thrust is the same because the collective is projected on the tilted axis.
    let sp = TrajectorySetpoint::acceleration(Vec3::new(3.0, 0.0, -4.0), 0.0);
    let mut results = [Vec3::zeros(); 2];
    for (k, decouple) in [true, false].into_iter().enumerate() {
        let params = PositionControlParams {
            decouple_horizontal_and_vertical_acceleration: decouple,
            ..basic_params()
        };
        let mut ctl = PositionControl::new(&params);
        let limits = PositionControlLimits {
            thr_max: 1.0,
            ..basic_limits()
        };
        let input = PositionControlInput {
            setpoint: sp,
            states: PositionControlStates::default(),
            limits,
        };
        let out = ctl.update(&input, 0.1).unwrap();
        results[k] = out.local_position_setpoint.thrust;
    }
    let tilt = |t: &Vec3| (t.xy().norm() / -t.z).atan();
    float_eq(tilt(&results[0]), (3.0 / ONE_G).atan());
    float_eq(tilt(&results[1]), (3.0 / (ONE_G + 4.0)).atan());
    float_eq(results[0].z, results[1].z);
    float_eq(results[0].z, -4.0 * 0.5 / ONE_G - 0.5);
}

#[test]
fn set_params_keeps_integrators_and_resets_are_explicit() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::new(0.2, -0.1, -0.05), 0.0);
    assert!(t.run());
    let i = t.ctl.integral();
    assert!(i.x != 0.0 && i.y != 0.0 && i.z != 0.0);
    t.ctl.set_params(&PositionControlParams {
        gain_pos_p: Vec3::new(2.0, 2.0, 2.0),
        ..basic_params()
    });
    assert_eq!(t.ctl.integral(), i);
    t.ctl.reset_integral_xy();
    assert_eq!(t.ctl.integral(), Vec3::new(0.0, 0.0, i.z));
    t.ctl.reset_integral();
    assert_eq!(t.ctl.integral(), Vec3::zeros());
}

#[test]
fn output_attitude_uses_the_configured_conversion() {
    for conversion in [
        AttitudeSetpointConversion::Geometric,
        AttitudeSetpointConversion::Linearized,
    ] {
        let params = PositionControlParams {
            attitude_setpoint_conversion: conversion,
            ..basic_params()
        };
        let mut ctl = PositionControl::new(&params);
        let input = PositionControlInput {
            setpoint: TrajectorySetpoint {
                yawspeed: 0.25,
                ..TrajectorySetpoint::velocity(Vec3::new(0.3, 0.2, 0.0), 0.5)
            },
            states: PositionControlStates::default(),
            limits: basic_limits(),
        };
        let out = ctl.update(&input, 0.1).unwrap();
        let thr = out.local_position_setpoint.thrust;
        let expected = match conversion {
            AttitudeSetpointConversion::Geometric => thrust_to_attitude(&thr, 0.5),
            AttitudeSetpointConversion::Linearized => thrust_to_attitude_linearized(&thr, 0.5),
        };
        assert_eq!(out.attitude_setpoint.q_d, expected.q_d);
        assert_eq!(out.attitude_setpoint.thrust_body, expected.thrust_body);
        assert_eq!(out.attitude_setpoint.yaw_sp_move_rate, 0.25);
        assert_eq!(ctl.attitude_setpoint(conversion), out.attitude_setpoint);
    }
}

// ---------------------------------------------------------------------------------------------
// rtflight: NaN and ∞ in every input field
// ---------------------------------------------------------------------------------------------

/// The 9 setpoint vector components, yaw, yawspeed, 10 state fields and 6 limits.
const N_FIELDS: usize = 27;

fn field(input: &mut PositionControlInput, k: usize) -> &mut f32 {
    match k {
        0..=8 => setpoint_field(&mut input.setpoint, k),
        9 => &mut input.setpoint.yaw,
        10 => &mut input.setpoint.yawspeed,
        11..=13 => &mut input.states.position[k - 11],
        14..=16 => &mut input.states.velocity[k - 14],
        17..=19 => &mut input.states.acceleration[k - 17],
        20 => &mut input.states.yaw,
        21 => &mut input.limits.vel_horizontal,
        22 => &mut input.limits.vel_up,
        23 => &mut input.limits.vel_down,
        24 => &mut input.limits.thr_min,
        25 => &mut input.limits.thr_max,
        _ => &mut input.limits.tilt,
    }
}

/// The §1.2 rules, written independently of the law.
fn oracle_valid(input: &PositionControlInput) -> bool {
    let sp = &input.setpoint;
    let st = &input.states;
    let f = |x: f32| x.is_finite();
    (0..3).all(|i| f(sp.position[i]) || f(sp.velocity[i]) || f(sp.acceleration[i]))
        && f(sp.position.x) == f(sp.position.y)
        && f(sp.velocity.x) == f(sp.velocity.y)
        && f(sp.acceleration.x) == f(sp.acceleration.y)
        && (0..3).all(|i| !f(sp.position[i]) || f(st.position[i]))
        && (0..3).all(|i| !f(sp.velocity[i]) || (f(st.velocity[i]) && f(st.acceleration[i])))
}

fn base_inputs() -> [PositionControlInput; 3] {
    let states = PositionControlStates {
        position: Vec3::new(0.5, -0.3, -2.0),
        velocity: Vec3::new(0.2, 0.1, -0.1),
        acceleration: Vec3::new(0.05, -0.02, 0.1),
        yaw: 0.4,
    };
    let limits = PositionControlLimits {
        vel_horizontal: 5.0,
        vel_up: 3.0,
        vel_down: 1.5,
        thr_min: 0.12,
        thr_max: 1.0,
        tilt: 0.78,
    };
    let full = TrajectorySetpoint {
        position: Vec3::new(1.0, 2.0, -3.0),
        velocity: Vec3::new(0.5, 0.4, -0.2),
        acceleration: Vec3::new(0.1, -0.1, 0.2),
        yaw: 0.1,
        yawspeed: 0.2,
    };
    [
        PositionControlInput {
            setpoint: full,
            states,
            limits,
        },
        PositionControlInput {
            setpoint: TrajectorySetpoint::position(Vec3::new(3.0, -2.0, -5.0), f32::NAN),
            states,
            limits,
        },
        PositionControlInput {
            setpoint: TrajectorySetpoint::velocity(Vec3::new(1.0, -1.0, 0.5), 0.0),
            states,
            limits,
        },
    ]
}

#[test]
fn nan_and_infinity_in_every_input_field() {
    let params = PositionControlParams {
        gain_pos_p: Vec3::new(0.95, 0.95, 1.0),
        gain_vel_p: Vec3::new(1.8, 1.8, 4.0),
        gain_vel_i: Vec3::new(0.4, 0.4, 2.0),
        gain_vel_d: Vec3::new(0.2, 0.2, 0.0),
        lim_thr_xy_margin: 0.3,
        decouple_horizontal_and_vertical_acceleration: true,
        hover_thrust: 0.5,
        attitude_setpoint_conversion: AttitudeSetpointConversion::Geometric,
    };
    let (mut invalid, mut ok, mut non_finite) = (0, 0, 0);
    for base in base_inputs() {
        for k in 0..N_FIELDS {
            for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                let mut ctl = PositionControl::new(&params);
                // Warm up so the integrators and thrust are non-trivial.
                for _ in 0..5 {
                    ctl.update(&base, 0.01).unwrap();
                }
                let (i0, thr0) = (ctl.integral(), ctl.local_position_setpoint().thrust);
                let mut input = base;
                *field(&mut input, k) = bad;
                let r = ctl.update(&input, 0.01);
                let i1 = ctl.integral();
                assert!(
                    crate::math::all_finite(&i1),
                    "field {k} = {bad}: integral {i1:?}"
                );
                if !oracle_valid(&input) {
                    invalid += 1;
                    assert_eq!(
                        r,
                        Err(PositionControlError::InvalidInput),
                        "field {k} = {bad}"
                    );
                    assert_eq!(i1, i0, "field {k} = {bad}: integrators touched");
                    assert_eq!(ctl.local_position_setpoint().thrust, thr0);
                    continue;
                }
                match r {
                    Ok(out) => {
                        ok += 1;
                        let sp = out.local_position_setpoint;
                        assert!(
                            crate::math::all_finite(&sp.acceleration)
                                && crate::math::all_finite(&sp.thrust)
                        );
                        assert!(sp.yaw.is_finite() && sp.yawspeed.is_finite());
                        let q = out.attitude_setpoint.q_d;
                        assert!(q.coords.iter().all(|c| c.is_finite()), "field {k} = {bad}");
                        assert!(
                            out.attitude_setpoint
                                .thrust_body
                                .iter()
                                .all(|c| c.is_finite())
                        );
                    }
                    Err(e) => {
                        non_finite += 1;
                        assert_eq!(
                            e,
                            PositionControlError::NonFiniteOutput,
                            "field {k} = {bad}"
                        );
                    }
                }
                // A non-finite setpoint component is uncommitted: ±∞ behaves exactly as NaN.
                if k <= 10 && bad.is_infinite() {
                    let mut ctl_nan = PositionControl::new(&params);
                    let mut ctl_inf = PositionControl::new(&params);
                    let mut input_nan = base;
                    *field(&mut input_nan, k) = f32::NAN;
                    let (a, b) = (
                        ctl_nan.update(&input_nan, 0.01),
                        ctl_inf.update(&input, 0.01),
                    );
                    assert_eq!(a.is_ok(), b.is_ok(), "field {k}");
                    assert_eq!(ctl_nan.integral(), ctl_inf.integral());
                    let (la, lb) = (
                        ctl_nan.local_position_setpoint(),
                        ctl_inf.local_position_setpoint(),
                    );
                    assert_eq!(la.thrust, lb.thrust, "field {k}");
                    assert_eq!(la.acceleration, lb.acceleration, "field {k}");
                }
            }
        }
    }
    // Each outcome is exercised.
    assert!(
        invalid > 0 && ok > 0 && non_finite > 0,
        "{invalid} {ok} {non_finite}"
    );
}

// ---------------------------------------------------------------------------------------------
// rtflight: invariants over random inputs
// ---------------------------------------------------------------------------------------------

/// A random valid setpoint: per axis a non-empty subset of {p, v, a}, x and y sharing theirs.
fn random_setpoint(rng: &mut Rng) -> TrajectorySetpoint {
    let mut sp = TrajectorySetpoint::empty();
    let pick = |rng: &mut Rng| loop {
        let m = (rng.next_u64() % 8) as u32;
        if m != 0 {
            break m;
        }
    };
    let (mxy, mz) = (pick(rng), pick(rng));
    for axis in 0..3 {
        let m = if axis < 2 { mxy } else { mz };
        if m & 1 != 0 {
            sp.position[axis] = rng.uniform(-50.0, 50.0);
        }
        if m & 2 != 0 {
            sp.velocity[axis] = rng.uniform(-15.0, 15.0);
        }
        if m & 4 != 0 {
            sp.acceleration[axis] = rng.uniform(-30.0, 30.0);
        }
    }
    sp.yaw = if rng.chance(0.3) {
        f32::NAN
    } else {
        rng.uniform(-4.0, 4.0)
    };
    sp.yawspeed = if rng.chance(0.3) {
        f32::NAN
    } else {
        rng.uniform(-2.0, 2.0)
    };
    sp
}

fn random_params(rng: &mut Rng) -> PositionControlParams {
    let xy = |rng: &mut Rng, lo, hi| {
        let g = rng.uniform(lo, hi);
        Vec3::new(g, g, rng.uniform(lo, hi))
    };
    PositionControlParams {
        gain_pos_p: xy(rng, 0.1, 3.0),
        gain_vel_p: xy(rng, 0.5, 20.0),
        gain_vel_i: xy(rng, 0.0, 5.0),
        gain_vel_d: xy(rng, 0.0, 2.0),
        // Below the smallest T_max drawn below (see margin_larger_than_max_thrust_is_non_finite).
        lim_thr_xy_margin: rng.uniform(0.0, 0.6),
        decouple_horizontal_and_vertical_acceleration: rng.chance(0.5),
        hover_thrust: rng.uniform(0.1, 0.8),
        attitude_setpoint_conversion: AttitudeSetpointConversion::Geometric,
    }
}

#[test]
fn saturation_invariants_over_random_inputs() {
    let mut rng = Rng(0x5eed);
    let mut beyond_tilt_limit = 0;
    for _ in 0..300 {
        let params = random_params(&mut rng);
        let mut ctl = PositionControl::new(&params);
        for _ in 0..20 {
            let thr_max = rng.uniform(0.6, 1.0);
            let limits = PositionControlLimits {
                vel_horizontal: rng.uniform(0.5, 12.0),
                vel_up: rng.uniform(0.5, 3.0),
                vel_down: rng.uniform(0.5, 3.0),
                thr_min: rng.uniform(0.0, 0.9 * thr_max),
                thr_max,
                tilt: rng.uniform(0.05, 89f32.to_radians()),
            };
            let input = PositionControlInput {
                setpoint: random_setpoint(&mut rng),
                states: PositionControlStates {
                    position: rng.vec3(50.0),
                    velocity: rng.vec3(10.0),
                    acceleration: rng.vec3(10.0),
                    yaw: rng.uniform(-4.0, 4.0),
                },
                limits,
            };
            let dt = rng.uniform(0.002, 0.04);
            let out = ctl
                .update(&input, dt)
                .unwrap_or_else(|e| panic!("{e:?} for {input:?}"));
            let sp = out.local_position_setpoint;
            let thr = sp.thrust;
            // |thrust| ≤ T_max; thrust always points up.
            assert!(thr.norm() <= thr_max * (1.0 + 1e-5), "{thr:?} > {thr_max}");
            assert!(thr.z < 0.0);
            // Tilt: within α_max, except that the horizontal margin may tilt further under
            // vertical saturation, by at most asin(min(M, T_max)/T_max) (px4-reference.md §1.4).
            let tilt = (thr.xy().norm() / -thr.z).atan();
            let margin_tilt = (px4_min(params.lim_thr_xy_margin, thr_max) / thr_max).asin();
            assert!(
                tilt <= limits.tilt.max(margin_tilt) + 1e-4,
                "tilt {tilt} limit {}",
                limits.tilt
            );
            if tilt > limits.tilt + 1e-3 {
                beyond_tilt_limit += 1;
            }
            if params.lim_thr_xy_margin <= thr_max * limits.tilt.sin() {
                assert!(
                    tilt <= limits.tilt + 1e-4,
                    "tilt {tilt} limit {}",
                    limits.tilt
                );
            }
            // The attitude setpoint agrees with the thrust vector.
            let att = out.attitude_setpoint;
            float_eq(att.q_d.norm(), 1.0);
            assert!((tilt_of(&att.q_d) - tilt).abs() <= 1e-3);
            assert!((att.thrust_body.z + thr.norm()).abs() <= 1e-6);
            vec_eq(&rotate_vector(&att.q_d, &att.thrust_body), &thr);
            // Velocity limits where the velocity setpoint is defined.
            if sp.velocity.x.is_finite() {
                assert!(sp.velocity.xy().norm() <= limits.vel_horizontal * (1.0 + 1e-5));
            }
            if sp.velocity.z.is_finite() {
                assert!(sp.velocity.z >= -limits.vel_up && sp.velocity.z <= limits.vel_down);
            }
            assert!(sp.yaw.is_finite() && sp.yawspeed.is_finite());
            assert!(crate::math::all_finite(&ctl.integral()));
        }
    }
    // The margin case (tilt beyond α_max under vertical saturation) is exercised.
    assert!(beyond_tilt_limit > 0);
}

// ---------------------------------------------------------------------------------------------
// rtflight: closed loop
// ---------------------------------------------------------------------------------------------

/// PX4 default tuning (px4-reference.md §1.8/§9): MPC_XY_P 0.95, MPC_Z_P 1, MPC_*_VEL_*_ACC.
fn px4_default_params(conversion: AttitudeSetpointConversion) -> PositionControlParams {
    PositionControlParams {
        gain_pos_p: Vec3::new(0.95, 0.95, 1.0),
        gain_vel_p: Vec3::new(1.8, 1.8, 4.0),
        gain_vel_i: Vec3::new(0.4, 0.4, 2.0),
        gain_vel_d: Vec3::new(0.2, 0.2, 0.0),
        lim_thr_xy_margin: 0.3,
        decouple_horizontal_and_vertical_acceleration: true,
        hover_thrust: 0.5,
        attitude_setpoint_conversion: conversion,
    }
}

fn px4_default_limits() -> PositionControlLimits {
    PositionControlLimits {
        vel_horizontal: 12.0,
        vel_up: 3.0,
        vel_down: 1.5,
        thr_min: 0.12,
        thr_max: 1.0,
        tilt: 45f32.to_radians(),
    }
}

struct FlightLog {
    final_position: Vec3,
    final_velocity: Vec3,
    max_altitude_error: f32,
}

/// A point mass driven by the attitude setpoint with perfect attitude tracking: the thrust
/// acts along the commanded body axis, a = g·e_z + (g/h_true)·R(q_d)·thrust_body. `h_true`
/// differs from the controller's hover thrust so the integrator has work to do.
fn fly(
    conversion: AttitudeSetpointConversion,
    start: Vec3,
    target: Vec3,
    seconds: f32,
    h_true: f32,
) -> FlightLog {
    let mut ctl = PositionControl::new(&px4_default_params(conversion));
    let dt = 0.01;
    let (mut p, mut v, mut a) = (start, Vec3::zeros(), Vec3::zeros());
    let mut max_altitude_error = 0.0_f32;
    let steps = (seconds / dt) as usize;
    for k in 0..steps {
        let input = PositionControlInput {
            setpoint: TrajectorySetpoint::position(target, 0.0),
            states: PositionControlStates {
                position: p,
                velocity: v,
                acceleration: a,
                yaw: 0.0,
            },
            limits: px4_default_limits(),
        };
        let out = ctl.update(&input, dt).unwrap();
        if k == steps / 2 {
            // A hover-thrust estimate arrives mid-flight.
            ctl.update_hover_thrust(h_true);
        }
        let att = out.attitude_setpoint;
        a = Vec3::new(0.0, 0.0, ONE_G)
            + rotate_vector(&att.q_d, &att.thrust_body) * (ONE_G / h_true);
        v += a * dt;
        p += v * dt;
        let z_ref = target.z;
        max_altitude_error = max_altitude_error.max((p.z - z_ref).abs());
        assert!(crate::math::all_finite(&p));
    }
    FlightLog {
        final_position: p,
        final_velocity: v,
        max_altitude_error,
    }
}

#[test]
fn closed_loop_point_mass_converges_to_position_setpoint() {
    let start = Vec3::new(0.0, 0.0, -4.0);
    let target = Vec3::new(20.0, -15.0, -10.0);
    let log = fly(
        AttitudeSetpointConversion::Geometric,
        start,
        target,
        40.0,
        0.55,
    );
    assert!(
        (log.final_position - target).norm() < 0.05,
        "{:?}",
        log.final_position
    );
    assert!(log.final_velocity.norm() < 0.05, "{:?}", log.final_velocity);
}

#[test]
fn closed_loop_paper_scenario_both_conversions() {
    // Paper §4: hover at [0, 0, 4] m (z up), fly to [1, 1, 5] m; in NED z = −4 → −5.
    let start = Vec3::new(0.0, 0.0, -4.0);
    let target = Vec3::new(1.0, 1.0, -5.0);
    for conversion in [
        AttitudeSetpointConversion::Geometric,
        AttitudeSetpointConversion::Linearized,
    ] {
        let log = fly(conversion, start, target, 30.0, 0.5);
        assert!(
            (log.final_position - target).norm() < 0.02,
            "{conversion:?}: {:?}",
            log.final_position
        );
        assert!(log.final_velocity.norm() < 0.02, "{conversion:?}");
    }
}

#[test]
fn closed_loop_large_step_linearized_loses_altitude() {
    // A large horizontal step at constant altitude: the geometric conversion holds altitude
    // (collective compensated by 1/cos), the linearised one tilts more and sags.
    let start = Vec3::new(0.0, 0.0, -10.0);
    let target = Vec3::new(60.0, 0.0, -10.0);
    let geo = fly(
        AttitudeSetpointConversion::Geometric,
        start,
        target,
        40.0,
        0.5,
    );
    let lin = fly(
        AttitudeSetpointConversion::Linearized,
        start,
        target,
        40.0,
        0.5,
    );
    assert!(
        (geo.final_position - target).norm() < 0.05,
        "{:?}",
        geo.final_position
    );
    assert!(
        (lin.final_position - target).norm() < 0.05,
        "{:?}",
        lin.final_position
    );
    // Measured: geometric 0 m (the vertical thrust is exactly T_z), linearised ≈ 0.58 m.
    assert!(
        geo.max_altitude_error < 0.01,
        "geometric altitude error {}",
        geo.max_altitude_error
    );
    assert!(
        lin.max_altitude_error > 0.3,
        "linearised {} vs geometric {}",
        lin.max_altitude_error,
        geo.max_altitude_error
    );
}

#[test]
fn yaw_setpoint_pi_half_rotates_heading_only() {
    let mut t = Basic::new();
    t.input.setpoint = TrajectorySetpoint::velocity(Vec3::zeros(), FRAC_PI_2);
    assert!(t.run());
    float_eq(t.euler().yaw, FRAC_PI_2);
    float_eq(t.euler().roll, 0.0);
    float_eq(t.euler().pitch, 0.0);
}
