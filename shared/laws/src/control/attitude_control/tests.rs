//! Ports of PX4's `AttitudeControlTest.cpp` (the cases of the §3 law; the later
//! reference-model feed-forward suite does not apply) and `AttitudeControlMathTest.cpp`, then
//! rtflight's own tests: corner cases, feed-forward, invariances and randomised closed-loop
//! convergence.

use super::*;
use crate::math::quat_from_euler321;

const PI: f32 = core::f32::consts::PI;

fn assert_vec_near(a: &Vec3, b: &Vec3, tol: f32) {
    let d = (a - b).abs().max();
    assert!(d <= tol, "{a:?} != {b:?} (max diff {d}, tol {tol})");
}

/// Largest component difference of two quaternions.
fn quat_diff(a: &Quat, b: &Quat) -> f32 {
    (a.coords - b.coords).abs().max()
}

/// PX4 `Quatf(AxisAnglef(v))`: rotation by |v| about v/|v| (identity below 1e-10).
fn quat_from_rotation_vector(v: &Vec3) -> Quat {
    let angle = v.norm();
    if angle < 1e-10 {
        return Quat::identity();
    }
    let axis = v / angle;
    let (s, c) = (angle / 2.0).sin_cos();
    Quat::new(c, axis.x * s, axis.y * s, axis.z * s)
}

/// PX4 `AxisAnglef(q)`: rotation vector 2·atan2(|imag|, w)·imag/|imag|.
fn rotation_vector_from_quat(q: &Quat) -> Vec3 {
    let v = q.imag();
    let mag = v.norm();
    if mag >= 1e-10 {
        v * (2.0 * mag.atan2(q.w) / mag)
    } else {
        v * (2.0 * crate::math::sign(q.w))
    }
}

/// Rotation angle [rad] between two attitudes, in [0, π].
fn attitude_error_angle(q: &Quat, q_d: &Quat) -> f32 {
    let qe = quat_inverse(q) * q_d;
    // atan2 form: acos(|w|) has no f32 resolution near w = 1.
    2.0 * qe.imag().norm().atan2(qe.w.abs())
}

fn params(k: Vec3, w: f32, limit: Vec3) -> AttitudeControlParams {
    AttitudeControlParams {
        proportional_gain: k,
        yaw_weight: w,
        rate_limit: limit,
    }
}

/// PX4 defaults (px4-reference.md §6): MC_ROLL_P/PITCH_P 4, MC_YAW_P 2.8, MC_YAW_WEIGHT 0.4,
/// rate limits 220/220/200 °/s.
fn px4_default_params() -> AttitudeControlParams {
    params(
        Vec3::new(4.0, 4.0, 2.8),
        0.4,
        Vec3::new(
            220.0_f32.to_radians(),
            220.0_f32.to_radians(),
            200.0_f32.to_radians(),
        ),
    )
}

/// AttitudeControlTest.cpp, AttitudeControlTest.AllZeroCase
#[test]
fn all_zero_case() {
    // PX4's default-constructed controller: zero gains, zero weight, zero limits, identity setpoint.
    let attitude_control = AttitudeControl::new(&params(Vec3::zeros(), 0.0, Vec3::zeros()));
    let rate_setpoint = attitude_control.update(&Quat::identity(), &Quat::identity(), 0.0);
    assert_vec_near(&rate_setpoint, &Vec3::zeros(), 1e-4);
}

/// PX4's `checkConvergence()`: 100 iterations of "rate setpoint → rotate the state by it (as a
/// rotation vector) → negate the state"; stops as soon as the rate norm stops decreasing.
/// Returns (remaining iterations i, final quaternion error).
fn check_convergence(ctl: &AttitudeControl, quat_state: &mut Quat, quat_goal: &Quat) -> (i32, f32) {
    let mut rate_setpoint = Vec3::new(1000.0, 1000.0, 1000.0);
    let mut i = 100;
    while i > 0 {
        let rate_setpoint_new = ctl.update(quat_state, quat_goal, 0.0);
        *quat_state *= quat_from_rotation_vector(&rate_setpoint_new);
        // Intermittent antipodal quaternion states to test against unwinding.
        *quat_state = -*quat_state;
        // Expect the error and hence also the output to get smaller with each iteration.
        if rate_setpoint_new.norm() >= rate_setpoint.norm() {
            break;
        }
        rate_setpoint = rate_setpoint_new;
        i -= 1;
    }
    let err = quat_diff(&canonical(quat_state), &canonical(quat_goal));
    (i, err)
}

/// AttitudeControlTest.cpp, AttitudeControlConvergenceTest.AttitudeControlConvergence
///
/// 8×8 grid of start/goal quaternions (identity, the three 180° rotations and four generic
/// ones). PX4 asserts `EXPECT_EQ(canonical(state), canonical(goal))` (|Δ| ≤ 1e-4 per component)
/// and that the loop ended before the 100-iteration timeout. The reference double-precision
/// re-implementation reaches 1.6e-10 (px4-reference.md §0.1); this f32 port measures 4.2e-7, and
/// we additionally require the worst case to be ≤ 2e-6.
#[test]
fn attitude_control_convergence() {
    let ctl = AttitudeControl::new(&params(
        Vec3::new(0.5, 0.6, 0.3),
        0.4,
        Vec3::new(100.0, 100.0, 100.0),
    ));
    let q_array = [
        Quat::identity(),
        Quat::new(0.0, 1.0, 0.0, 0.0),
        Quat::new(0.0, 0.0, 1.0, 0.0),
        Quat::new(0.0, 0.0, 0.0, 1.0),
        Quat::new(0.698, 0.024, -0.681, -0.220),
        Quat::new(-0.820, -0.313, 0.225, -0.423),
        Quat::new(0.599, -0.172, 0.755, -0.204),
        Quat::new(0.216, -0.662, 0.290, -0.656),
    ];
    let mut worst = 0.0_f32;
    for (i, qi) in q_array.iter().enumerate() {
        for (j, qj) in q_array.iter().enumerate() {
            let mut quat_state = quat_normalized(qi);
            let quat_goal = quat_normalized(qj);
            let (remaining, err) = check_convergence(&ctl, &mut quat_state, &quat_goal);
            assert!(err <= 1e-4, "combination {i} {j}: error {err}");
            assert!(
                remaining > 0,
                "combination {i} {j}: no convergence in 100 steps"
            );
            worst = worst.max(err);
        }
    }
    assert!(worst <= 2e-6, "worst error {worst}");
}

/// AttitudeControlTest.cpp, AttitudeControlTest.YawWeightScaling
#[test]
fn yaw_weight_scaling() {
    // GIVEN: default tuning and pure yaw turn command
    let yaw_gain = 2.8;
    let yaw_sp = 0.1_f32;
    let pure_yaw_attitude = Quat::new((yaw_sp / 2.0).cos(), 0.0, 0.0, (yaw_sp / 2.0).sin());
    let limit = Vec3::new(1000.0, 1000.0, 1000.0);
    let mut attitude_control =
        AttitudeControl::new(&params(Vec3::new(6.5, 6.5, yaw_gain), 0.4, limit));

    // WHEN: we run one iteration of the controller
    let rate_setpoint = attitude_control.update(&Quat::identity(), &pure_yaw_attitude, 0.0);

    // THEN: no actuation in roll, pitch
    assert!(rate_setpoint.x.abs() <= 1e-4 && rate_setpoint.y.abs() <= 1e-4);
    // THEN: actuation error * gain in yaw
    assert!((rate_setpoint.z - yaw_sp * yaw_gain).abs() <= 1e-4);

    // GIVEN: additional corner case of zero yaw weight
    attitude_control.set_params(&params(Vec3::new(6.5, 6.5, yaw_gain), 0.0, limit));
    // WHEN: we run one iteration of the controller
    let rate_setpoint = attitude_control.update(&Quat::identity(), &pure_yaw_attitude, 0.0);
    // THEN: no actuation (also no NaN)
    assert_vec_near(&rate_setpoint, &Vec3::zeros(), 1e-4);
    assert!(rate_setpoint.iter().all(|v| v.is_finite()));
}

/// AttitudeControlMathTest.cpp, AttitudeControlMath.tiltCorrectionNoError
#[test]
fn tilt_correction_no_error() {
    let z_unit = Vec3::z();
    // GIVEN: some desired (non yaw-rotated) tilt setpoint
    let q_tilt_sp_ne = shortest_arc(&z_unit, &Vec3::new(-0.3, 0.1, 0.7));
    // AND: a desired yaw setpoint
    let q_sp_yaw = quat_from_rotation_vector(&(z_unit * -1.23));
    // WHEN: the current yaw error is zero (regardless of the tilt)
    let q = q_sp_yaw * shortest_arc(&z_unit, &Vec3::new(0.1, -0.2, 1.0));
    let corrected = correct_tilt_setpoint_for_yaw_error(&q_tilt_sp_ne, &q, &q_sp_yaw);
    // THEN: the tilt setpoint is unchanged
    assert!(quat_diff(&q_tilt_sp_ne, &corrected) <= 1e-4);
}

/// AttitudeControlMathTest.cpp, AttitudeControlMath.tiltCorrectionYaw180
#[test]
fn tilt_correction_yaw180() {
    let z_unit = Vec3::z();
    // GIVEN: some desired (non yaw-rotated) tilt setpoint and a desired yaw setpoint
    let q_tilt_sp_ne = shortest_arc(&z_unit, &Vec3::new(-0.3, 0.1, 0.7));
    let q_sp_yaw = quat_from_rotation_vector(&(z_unit * (-PI / 2.0)));
    // WHEN: there is a yaw error of 180 degrees
    let q_yaw = quat_from_rotation_vector(&(z_unit * (PI / 2.0)));
    let q = q_yaw * shortest_arc(&z_unit, &Vec3::new(0.1, -0.2, 1.0));
    let corrected = correct_tilt_setpoint_for_yaw_error(&q_tilt_sp_ne, &q, &q_sp_yaw);
    // THEN: the tilt is reversed (same angle, opposite rotation axis)
    let before = rotation_vector_from_quat(&q_tilt_sp_ne);
    let after = rotation_vector_from_quat(&corrected);
    assert!((before.norm() - after.norm()).abs() <= 1e-5 * before.norm().max(1.0));
    assert_vec_near(&(before / before.norm()), &(-after / after.norm()), 1e-4);
}

/// AttitudeControlMathTest.cpp, AttitudeControlMath.tiltCorrection
#[test]
fn tilt_correction() {
    let z_unit = Vec3::z();
    // GIVEN: some desired (non yaw-rotated) tilt setpoint and a desired yaw setpoint
    let q_tilt_sp_ne = shortest_arc(&z_unit, &Vec3::new(0.5, -0.1, 0.7));
    let q_sp_yaw = quat_from_rotation_vector(&(z_unit * -1.23));
    // WHEN: there is some yaw error
    let q_yaw = quat_from_rotation_vector(&(z_unit * 3.1));
    let q = q_yaw * shortest_arc(&z_unit, &Vec3::new(0.1, -0.2, 1.0));
    let corrected = correct_tilt_setpoint_for_yaw_error(&q_tilt_sp_ne, &q, &q_sp_yaw);
    // THEN: the corrected tilt rotated by the yaw setpoint equals the initial tilt rotated by
    // the current yaw of the vehicle
    assert_vec_near(
        &dcm_z(&(q_sp_yaw * corrected)),
        &dcm_z(&(q_yaw * q_tilt_sp_ne)),
        1e-4,
    );
}

/// 180° tilt (thrust axes opposite): the reduced attitude is q_d itself, so the error is the full
/// rotation; for q = identity and q_d = 180° roll, e = 2·(1, 0, 0) and ω = (2·K_x, 0, 0).
#[test]
fn opposite_thrust_axes_use_full_attitude_error() {
    let ctl = AttitudeControl::new(&params(
        Vec3::new(0.5, 0.6, 0.3),
        0.4,
        Vec3::new(100.0, 100.0, 100.0),
    ));
    let rate = ctl.update(&Quat::identity(), &Quat::new(0.0, 1.0, 0.0, 0.0), 0.0);
    assert_vec_near(&rate, &Vec3::new(1.0, 0.0, 0.0), 1e-5);
    let rate = ctl.update(&Quat::identity(), &Quat::new(0.0, 0.0, 1.0, 0.0), 0.0);
    assert_vec_near(&rate, &Vec3::new(0.0, 1.2, 0.0), 1e-5);
    // Here q_e = q⁻¹ ⊗ q_d carries the signs of q and q_d: canonical(q_e) makes the result
    // independent of the representatives.
    let roll_180 = Quat::new(0.0, 1.0, 0.0, 0.0);
    for (q, q_d) in [(-Quat::identity(), roll_180), (Quat::identity(), -roll_180)] {
        let rate = ctl.update(&q, &q_d, 0.0);
        assert_vec_near(&rate, &Vec3::new(1.0, 0.0, 0.0), 1e-5);
    }
    // 180° about a horizontal axis combined with a yaw: still the full error, no NaN.
    let q_d = quat_from_euler321(PI, 0.0, 0.7);
    let rate = ctl.update(&Quat::identity(), &q_d, 0.0);
    let e = canonical(&q_d).imag() * 2.0;
    assert_vec_near(
        &rate,
        &Vec3::new(0.5 * e.x, 0.6 * e.y, 0.3 / 0.4 * e.z),
        1e-5,
    );
}

/// Tilt priority: a pure tilt error produces no yaw-axis rate, and the pure yaw part is acted on
/// through the weighted angle: ω_z = (K_z/w)·2·sin(w·ψ/2) for a pure yaw error ψ.
#[test]
fn yaw_weighting_of_large_yaw_error() {
    let ctl = AttitudeControl::new(&params(
        Vec3::new(4.0, 4.0, 2.8),
        0.4,
        Vec3::new(100.0, 100.0, 100.0),
    ));
    for psi in [0.5_f32, 1.5, 3.0, -2.5] {
        let q_d = quat_from_euler321(0.0, 0.0, psi);
        let rate = ctl.update(&Quat::identity(), &q_d, 0.0);
        let expected = 2.8 / 0.4 * 2.0 * (0.4 * psi / 2.0).sin();
        assert_vec_near(&rate, &Vec3::new(0.0, 0.0, expected), 1e-5);
    }
    // Pure roll error from level: only roll rate.
    let rate = ctl.update(&Quat::identity(), &quat_from_euler321(0.3, 0.0, 0.0), 0.0);
    assert_vec_near(
        &rate,
        &Vec3::new(4.0 * 2.0 * 0.15_f32.sin(), 0.0, 0.0),
        1e-5,
    );
}

/// Yaw feed-forward: ω += (world z in body)·ψ̇ = third row of R(q)·ψ̇, only if finite.
#[test]
fn yaw_feed_forward_uses_world_z_in_body_frame() {
    let ctl = AttitudeControl::new(&px4_default_params());
    let tilt = 0.5_f32;
    let yawspeed = 0.7_f32;
    // At the setpoint the P term is zero.
    let q = quat_from_euler321(0.0, tilt, 1.1);
    let rate = ctl.update(&q, &q, yawspeed);
    assert_vec_near(
        &rate,
        &Vec3::new(-tilt.sin() * yawspeed, 0.0, tilt.cos() * yawspeed),
        1e-5,
    );
    let r = crate::math::dcm_from_quat(&q);
    assert_vec_near(&rate, &(r.row(2).transpose() * yawspeed), 1e-5);
    // Non-finite feed-forward is ignored.
    for ff in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_vec_near(&ctl.update(&q, &q, ff), &Vec3::zeros(), 1e-6);
    }
    // The feed-forward is clamped with the rest.
    let rate = ctl.update(&Quat::identity(), &Quat::identity(), 100.0);
    assert_vec_near(&rate, &Vec3::new(0.0, 0.0, 200.0_f32.to_radians()), 1e-5);
}

/// Output clamp per axis, including zero limits.
#[test]
fn rate_setpoint_is_clamped_per_axis() {
    let k = Vec3::new(10.0, 10.0, 10.0);
    let q_d = quat_from_euler321(1.0, -1.0, 2.0);
    let free = AttitudeControl::new(&params(k, 1.0, Vec3::new(1e3, 1e3, 1e3))).update(
        &Quat::identity(),
        &q_d,
        0.0,
    );
    assert!(free.x.abs() > 0.1 && free.y.abs() > 0.2 && free.z.abs() > 0.0);
    let ctl = AttitudeControl::new(&params(k, 1.0, Vec3::new(0.1, 0.2, 0.0)));
    let rate = ctl.update(&Quat::identity(), &q_d, 0.0);
    let expected = Vec3::new(0.1 * free.x.signum(), 0.2 * free.y.signum(), 0.0);
    assert_vec_near(&rate, &expected, 1e-6);
}

/// set_params: yaw weight clamped to [0, 1]; K_z divided by w only when w > 1e-4.
#[test]
fn set_params_clamps_yaw_weight_and_compensates_gain() {
    let limit = Vec3::new(100.0, 100.0, 100.0);
    let q_d = quat_from_euler321(0.0, 0.0, 0.2);
    // w > 1: clamped to 1, K_z unchanged → ω_z = K_z·2·sin(ψ/2).
    let ctl = AttitudeControl::new(&params(Vec3::new(1.0, 1.0, 2.0), 3.0, limit));
    let rate = ctl.update(&Quat::identity(), &q_d, 0.0);
    assert!((rate.z - 2.0 * 2.0 * 0.1_f32.sin()).abs() < 1e-5);
    // Negative w: clamped to 0, no yaw action.
    let ctl = AttitudeControl::new(&params(Vec3::new(1.0, 1.0, 2.0), -0.5, limit));
    assert_vec_near(
        &ctl.update(&Quat::identity(), &q_d, 0.0),
        &Vec3::zeros(),
        1e-6,
    );
    // w = 1e-5 ≤ 1e-4: K_z not divided, so the tiny weighted angle gives a tiny rate.
    let ctl = AttitudeControl::new(&params(Vec3::new(1.0, 1.0, 2.0), 1e-5, limit));
    assert!(ctl.update(&Quat::identity(), &q_d, 0.0).z.abs() < 1e-5);
}

/// q_d is normalised: scaling it (or passing its antipode) does not change the output; so does
/// negating q (unit quaternion double cover).
#[test]
fn output_invariant_to_setpoint_scale_and_antipodes() {
    let ctl = AttitudeControl::new(&px4_default_params());
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for _ in 0..500 {
        let q = rng.quat();
        let q_d = rng.quat();
        let ff = rng.range(-2.0, 2.0);
        let reference = ctl.update(&q, &q_d, ff);
        assert_vec_near(&ctl.update(&q, &(q_d * 3.7), ff), &reference, 1e-4);
        assert_vec_near(&ctl.update(&q, &(q_d * 0.01), ff), &reference, 1e-4);
        assert_vec_near(&ctl.update(&q, &-q_d, ff), &reference, 1e-4);
        assert_vec_near(&ctl.update(&-q, &q_d, ff), &reference, 1e-4);
    }
}

/// adapt_attitude_setpoint: normalize(Δq ⊗ q_d). After a heading reset Δq (a world-z rotation)
/// applied to both the estimate and the setpoint, the rate setpoint is unchanged.
#[test]
fn adapt_attitude_setpoint_keeps_rates_across_heading_reset() {
    let delta = quat_from_euler321(0.0, 0.0, 0.8);
    let q_d = quat_from_euler321(0.2, -0.1, 1.0);
    let adapted = adapt_attitude_setpoint(&q_d, &(delta * 2.0));
    assert!(quat_diff(&adapted, &(delta * q_d)) < 1e-6);
    assert!((adapted.norm() - 1.0).abs() < 1e-6);

    let ctl = AttitudeControl::new(&px4_default_params());
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    for _ in 0..500 {
        let q = rng.quat();
        let q_d = rng.quat();
        let delta = quat_from_euler321(0.0, 0.0, rng.range(-PI, PI));
        let ff = rng.range(-1.0, 1.0);
        let before = ctl.update(&q, &q_d, ff);
        let after = ctl.update(&(delta * q), &adapt_attitude_setpoint(&q_d, &delta), ff);
        assert_vec_near(&after, &before, 2e-4);
    }
}

/// Tiny deterministic xorshift64* generator.
struct Rng(u64);

impl Rng {
    fn next_f32(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }
    /// Uniformly random unit quaternion (Shoemake), either sign.
    fn quat(&mut self) -> Quat {
        let u1 = self.next_f32();
        let u2 = 2.0 * PI * self.next_f32();
        let u3 = 2.0 * PI * self.next_f32();
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        quat_normalized(&Quat::new(
            a * u2.sin(),
            a * u2.cos(),
            b * u3.sin(),
            b * u3.cos(),
        ))
    }
}

/// Closed loop from random starts to random goals, including exact 180° tilts, 180° yaw errors
/// and antipodal goals, with PX4 default gains and limits and a kinematic plant at 200 Hz whose
/// state is randomly negated: converges to within 1e-3 rad, never NaN, always within limits.
#[test]
fn random_closed_loop_converges() {
    let p = px4_default_params();
    let ctl = AttitudeControl::new(&p);
    let mut rng = Rng(0x5eed_1234_5678_9abc);
    let dt = 0.005;
    let mut cases: [(Quat, Quat); 200] = [(Quat::identity(), Quat::identity()); 200];
    for (k, c) in cases.iter_mut().enumerate() {
        let q0 = rng.quat();
        let goal = match k % 5 {
            // Exactly opposite thrust axis: 180° about a random horizontal body axis.
            0 => {
                let a = rng.range(-PI, PI);
                q0 * Quat::new(0.0, a.cos(), a.sin(), 0.0)
            }
            // 180° yaw error about the world z axis.
            1 => Quat::new(0.0, 0.0, 0.0, 1.0) * q0,
            // Antipodal representation of a nearby attitude.
            2 => -(q0 * quat_from_rotation_vector(&Vec3::new(0.3, -0.2, 0.1))),
            _ => rng.quat(),
        };
        *c = (q0, goal);
    }
    for (k, (q0, goal)) in cases.iter().enumerate() {
        let mut q = *q0;
        for step in 0..4000 {
            let rate = ctl.update(&q, goal, 0.0);
            for a in 0..3 {
                assert!(rate[a].is_finite(), "case {k} step {step}: NaN");
                assert!(
                    rate[a].abs() <= p.rate_limit[a] + 1e-6,
                    "case {k}: {rate:?}"
                );
            }
            q = quat_normalized(&(q * quat_from_rotation_vector(&(rate * dt))));
            if rng.next_f32() < 0.5 {
                q = -q;
            }
        }
        let err = attitude_error_angle(&q, goal);
        assert!(err < 1e-3, "case {k}: final error {err} rad");
    }
}

/// Never NaN and always within limits for finite inputs, including non-unit q_d, singular
/// configurations (identical, opposite and 180°-yawed attitudes) and large feed-forward.
#[test]
fn random_inputs_never_nan_and_within_limits() {
    let mut rng = Rng(0xabad_1dea_0bad_f00d);
    for k in 0..20_000 {
        let limit = Vec3::new(
            rng.range(0.0, 10.0),
            rng.range(0.0, 10.0),
            rng.range(0.0, 10.0),
        );
        let p = params(
            Vec3::new(
                rng.range(0.0, 20.0),
                rng.range(0.0, 20.0),
                rng.range(0.0, 20.0),
            ),
            rng.range(-0.5, 1.5),
            limit,
        );
        let ctl = AttitudeControl::new(&p);
        let q = rng.quat();
        let q_d = match k % 6 {
            0 => q,
            1 => -q,
            2 => q * Quat::new(0.0, 1.0, 0.0, 0.0),
            3 => Quat::new(0.0, 0.0, 0.0, 1.0) * q,
            4 => rng.quat() * rng.range(0.1, 10.0),
            _ => rng.quat(),
        };
        let ff = rng.range(-50.0, 50.0);
        let rate = ctl.update(&q, &q_d, ff);
        for a in 0..3 {
            assert!(rate[a].is_finite(), "case {k}: {rate:?}");
            assert!(rate[a].abs() <= limit[a], "case {k}: {rate:?} > {limit:?}");
        }
    }
}

/// Documented PX4 NaN behaviour: a zero setpoint quaternion normalises to NaN and so does the
/// output; NaN in q gives NaN; a NaN yaw weight (unvalidated parameter) poisons the output.
#[test]
fn invalid_quaternions_give_nan_not_panic() {
    let ctl = AttitudeControl::new(&px4_default_params());
    let zero = Quat::new(0.0, 0.0, 0.0, 0.0);
    assert!(
        ctl.update(&Quat::identity(), &zero, 0.0)
            .iter()
            .all(|v| v.is_nan())
    );
    let nan_q = Quat::new(f32::NAN, 0.0, 0.0, 0.0);
    assert!(
        ctl.update(&nan_q, &Quat::identity(), 0.0)
            .iter()
            .any(|v| v.is_nan())
    );
    let ctl = AttitudeControl::new(&params(
        Vec3::new(1.0, 1.0, 1.0),
        f32::NAN,
        Vec3::new(1.0, 1.0, 1.0),
    ));
    let out = ctl.update(&Quat::identity(), &quat_from_euler321(0.1, 0.0, 0.0), 0.0);
    assert!(out.iter().any(|v| v.is_nan()));
}
