//! Port of PX4's `src/lib/rate_control/rate_control_test.cpp` (one case) plus rtflight's own
//! tests of §4: arithmetic against hand-computed values, anti-windup, NaN and dt edge cases,
//! and randomised invariants.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;

fn assert_vec_near(a: &Vec3, b: &Vec3, tol: f32) {
    let d = (a - b).abs().max();
    assert!(d <= tol, "{a:?} != {b:?} (max diff {d}, tol {tol})");
}

fn zero_params() -> RateControlParams {
    RateControlParams {
        gain_p: Vec3::zeros(),
        gain_i: Vec3::zeros(),
        gain_d: Vec3::zeros(),
        gain_ff: Vec3::zeros(),
        gain_k: Vec3::zeros(),
        integrator_limit: Vec3::zeros(),
    }
}

/// PX4 defaults (px4-reference.md §6): MC_ROLLRATE_P/I/D 0.15/0.2/0.003, pitch the same,
/// MC_YAWRATE_P/I/D 0.2/0.1/0, K 1, FF 0, integrator limits 0.3.
fn px4_default_params() -> RateControlParams {
    RateControlParams {
        gain_p: Vec3::new(0.15, 0.15, 0.2),
        gain_i: Vec3::new(0.2, 0.2, 0.1),
        gain_d: Vec3::new(0.003, 0.003, 0.0),
        gain_ff: Vec3::zeros(),
        gain_k: Vec3::new(1.0, 1.0, 1.0),
        integrator_limit: Vec3::new(0.3, 0.3, 0.3),
    }
}

/// Integrator-only controller (I = 1 on all axes, limit 0.3): the torque is the integrator.
fn integrator_only() -> RateControl {
    RateControl::new(&RateControlParams {
        gain_i: Vec3::new(1.0, 1.0, 1.0),
        gain_k: Vec3::new(1.0, 1.0, 1.0),
        integrator_limit: Vec3::new(0.3, 0.3, 0.3),
        ..zero_params()
    })
}

fn input(rate: Vec3, rate_sp: Vec3) -> RateControlInput {
    RateControlInput {
        rate,
        rate_sp,
        angular_accel: Vec3::zeros(),
        landed: false,
        saturation_positive: [false; 3],
        saturation_negative: [false; 3],
    }
}

/// rate_control_test.cpp, RateControlTest.AllZeroCase
#[test]
fn all_zero_case() {
    let mut rate_control = RateControl::new(&zero_params());
    let torque = rate_control.update(&input(Vec3::zeros(), Vec3::zeros()), 0.0);
    assert_vec_near(&torque, &Vec3::zeros(), 1e-4);
    assert_eq!(rate_control.integral(), Vec3::zeros());
}

/// Hand-computed P/D/FF with K ≠ 1 on the first step (integrator still 0), then the integrator
/// from the first step appearing in the second step's output.
///
/// P = (0.15, 0.15, 0.2), I = (0.2, 0.2, 0.1), D = (0.003, 0.003, 0), K = (2, 1, 0.5),
/// FF = (0.1, 0, 0.05); ω = (0.1, −0.2, 0.3), ω_sp = (0.5, 0.4, −0.1), ω̇ = (10, −20, 5), dt 0.01:
/// e = (0.4, 0.6, −0.4);
/// τ_x = 2·0.15·0.4 − 2·0.003·10 + 0.1·0.5 = 0.11;
/// τ_y = 0.15·0.6 + 0.003·20 = 0.15;
/// τ_z = 0.5·0.2·(−0.4) − 0 + 0.05·(−0.1) = −0.045;
/// I_x = (1 − (0.4/6.98132)²)·2·0.2·0.4·0.01 = 0.00159475, I_y = 0.00119114, I_z = −0.00019934.
#[test]
fn pid_ff_arithmetic_matches_hand_computation() {
    let mut ctl = RateControl::new(&RateControlParams {
        gain_p: Vec3::new(0.15, 0.15, 0.2),
        gain_i: Vec3::new(0.2, 0.2, 0.1),
        gain_d: Vec3::new(0.003, 0.003, 0.0),
        gain_ff: Vec3::new(0.1, 0.0, 0.05),
        gain_k: Vec3::new(2.0, 1.0, 0.5),
        integrator_limit: Vec3::new(0.3, 0.3, 0.3),
    });
    let inp = RateControlInput {
        angular_accel: Vec3::new(10.0, -20.0, 5.0),
        ..input(Vec3::new(0.1, -0.2, 0.3), Vec3::new(0.5, 0.4, -0.1))
    };
    let t1 = ctl.update(&inp, 0.01);
    assert_vec_near(&t1, &Vec3::new(0.11, 0.15, -0.045), 1e-6);
    let int1 = Vec3::new(0.001_594_747_5, 0.001_191_136_4, -0.000_199_343_44);
    assert_vec_near(&ctl.integral(), &int1, 1e-8);

    // Second step: the output includes the integrator from before the step, not after.
    let t2 = ctl.update(&inp, 0.01);
    assert_vec_near(&t2, &(Vec3::new(0.11, 0.15, -0.045) + int1), 1e-6);
    assert_vec_near(&ctl.integral(), &(int1 * 2.0), 1e-8);
}

/// FF multiplies the setpoint (not the error) and is not scaled by K; D uses the measured
/// angular acceleration only (a setpoint step causes no D kick).
#[test]
fn feed_forward_and_derivative_terms_are_separate() {
    let mut ctl = RateControl::new(&RateControlParams {
        gain_d: Vec3::new(0.01, 0.02, 0.03),
        gain_ff: Vec3::new(0.5, 0.25, 1.0),
        gain_k: Vec3::new(3.0, 3.0, 3.0),
        ..zero_params()
    });
    // Rate equals setpoint: zero error, only FF.
    let w = Vec3::new(1.0, -2.0, 0.5);
    let t = ctl.update(&input(w, w), 0.01);
    assert_vec_near(&t, &Vec3::new(0.5, -0.5, 0.5), 1e-6);
    // Large setpoint step with zero acceleration: no D contribution, FF only.
    let t = ctl.update(&input(Vec3::zeros(), Vec3::new(10.0, 0.0, 0.0)), 0.01);
    assert_vec_near(&t, &Vec3::new(5.0, 0.0, 0.0), 1e-5);
    // Acceleration alone: −K·D·ω̇.
    let t = ctl.update(
        &RateControlInput {
            angular_accel: Vec3::new(100.0, -100.0, 10.0),
            ..input(Vec3::zeros(), Vec3::zeros())
        },
        0.01,
    );
    assert_vec_near(&t, &Vec3::new(-3.0, 6.0, -0.9), 1e-5);
}

/// The integrator saturates at ±integrator_limit per axis.
#[test]
fn integrator_is_clamped_to_limit() {
    let mut ctl = RateControl::new(&RateControlParams {
        integrator_limit: Vec3::new(0.3, 0.1, 0.05),
        ..px4_default_params()
    });
    let inp = input(Vec3::zeros(), Vec3::new(1.0, -1.0, 1.0));
    for _ in 0..10_000 {
        ctl.update(&inp, 0.01);
    }
    assert_vec_near(&ctl.integral(), &Vec3::new(0.3, -0.1, 0.05), 1e-7);
    let t = ctl.update(&input(Vec3::zeros(), Vec3::zeros()), 0.01);
    assert_vec_near(&t, &Vec3::new(0.3, -0.1, 0.05), 1e-7);
}

/// i_factor = max(0, 1 − (e/radians(400))²): 0.75 at 200°/s, 0 at and beyond 400°/s.
#[test]
fn integration_factor_fades_with_rate_error() {
    let r = |deg: f32| deg.to_radians();
    let mut ctl = integrator_only();
    ctl.update(
        &input(Vec3::zeros(), Vec3::new(r(200.0), r(-200.0), r(100.0))),
        0.01,
    );
    let expected = Vec3::new(
        0.75 * r(200.0) * 0.01,
        -0.75 * r(200.0) * 0.01,
        (1.0 - 0.0625) * r(100.0) * 0.01,
    );
    assert_vec_near(&ctl.integral(), &expected, 1e-6);

    // At exactly 400°/s and beyond (including 1000°/s where 1 − f² < 0) nothing integrates.
    let mut ctl = integrator_only();
    ctl.update(
        &input(Vec3::zeros(), Vec3::new(r(400.0), r(-600.0), r(1000.0))),
        0.01,
    );
    assert_vec_near(&ctl.integral(), &Vec3::zeros(), 1e-7);
}

/// Positive saturation freezes upward integration only, negative freezes downward only, per
/// axis; both flags freeze the axis.
#[test]
fn saturation_freezes_integration_per_direction() {
    let mut ctl = integrator_only();
    let mut inp = input(Vec3::zeros(), Vec3::new(1.0, 1.0, 1.0));
    inp.saturation_positive = [true, false, true];
    inp.saturation_negative = [false, true, true];
    ctl.update(&inp, 0.01);
    // x: positive error blocked; y: positive error allowed (only negative sat); z: both flags.
    let f = 1.0 - (1.0 / I_FACTOR_RATE_ERROR).powi(2);
    assert_vec_near(&ctl.integral(), &Vec3::new(0.0, f * 0.01, 0.0), 1e-7);

    // Negative error: x (positive sat) may now integrate down, y (negative sat) may not.
    inp.rate_sp = Vec3::new(-1.0, -1.0, -1.0);
    ctl.update(&inp, 0.01);
    assert_vec_near(&ctl.integral(), &Vec3::new(-f * 0.01, f * 0.01, 0.0), 1e-7);
}

/// Landed: the integrator is frozen, but its value is still in the output.
#[test]
fn landed_freezes_integrator_but_keeps_output() {
    let mut ctl = integrator_only();
    for _ in 0..5 {
        ctl.update(&input(Vec3::zeros(), Vec3::new(1.0, -1.0, 0.5)), 0.01);
    }
    let frozen = ctl.integral();
    assert!(frozen.x > 0.0 && frozen.y < 0.0 && frozen.z > 0.0);
    let mut inp = input(Vec3::zeros(), Vec3::new(-3.0, 3.0, 3.0));
    inp.landed = true;
    for _ in 0..100 {
        let t = ctl.update(&inp, 0.01);
        assert_vec_near(&t, &frozen, 1e-7);
    }
    assert_eq!(ctl.integral(), frozen);
}

/// NaN/∞ in the setpoint or the measurement: the affected axis's integrator keeps its value (the
/// candidate is not finite), the other axes integrate normally; the torque carries the NaN.
#[test]
fn non_finite_inputs_do_not_corrupt_integrator() {
    let mut ctl = integrator_only();
    ctl.update(&input(Vec3::zeros(), Vec3::new(0.5, 0.5, 0.5)), 0.01);
    let before = ctl.integral();

    let t = ctl.update(
        &input(Vec3::zeros(), Vec3::new(f32::NAN, 0.5, f32::INFINITY)),
        0.01,
    );
    assert!(t.x.is_nan());
    let after = ctl.integral();
    assert_eq!(after.x, before.x);
    assert_eq!(after.z, before.z);
    assert!(after.y > before.y);

    let t = ctl.update(
        &input(
            Vec3::new(0.0, f32::NAN, f32::NEG_INFINITY),
            Vec3::new(0.5, 0.5, 0.5),
        ),
        0.01,
    );
    assert!(t.y.is_nan());
    let after2 = ctl.integral();
    assert_eq!(after2.y, after.y);
    assert_eq!(after2.z, after.z);
    assert!(after2.x > after.x);
    assert!(after2.iter().all(|v| v.is_finite()));

    // NaN angular acceleration only touches the torque, never the integrator.
    let t = ctl.update(
        &RateControlInput {
            angular_accel: Vec3::new(f32::NAN, 0.0, 0.0),
            ..input(Vec3::zeros(), Vec3::zeros())
        },
        0.01,
    );
    assert!(t.x.is_nan());
    assert_eq!(ctl.integral(), after2);
}

/// PX4 min/max semantics: under a saturation flag, a NaN error is replaced by 0 (second
/// argument of math::min/max), so the integrator stays finite and unchanged.
#[test]
fn nan_error_under_saturation_flag_becomes_zero() {
    let mut ctl = integrator_only();
    ctl.update(&input(Vec3::zeros(), Vec3::new(0.2, 0.2, 0.2)), 0.01);
    let before = ctl.integral();
    let mut inp = input(Vec3::zeros(), Vec3::new(f32::NAN, f32::NAN, f32::NAN));
    inp.saturation_positive = [true, false, false];
    inp.saturation_negative = [false, true, false];
    ctl.update(&inp, 0.01);
    assert_eq!(ctl.integral(), before);
}

/// dt = 0 leaves the integrator unchanged; non-finite dt is discarded as a non-finite
/// candidate (even with zero error, 0·∞ = NaN).
#[test]
fn zero_and_non_finite_dt_leave_integrator_unchanged() {
    let mut ctl = integrator_only();
    ctl.update(&input(Vec3::zeros(), Vec3::new(1.0, 1.0, 1.0)), 0.01);
    let before = ctl.integral();
    let e = Vec3::new(1.0, 0.0, -1.0);
    let t = ctl.update(&input(Vec3::zeros(), e), 0.0);
    assert_eq!(ctl.integral(), before);
    assert_vec_near(&t, &before, 1e-7);
    for dt in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        ctl.update(&input(Vec3::zeros(), e), dt);
        assert_eq!(ctl.integral(), before, "dt {dt}");
    }
}

/// reset_integral clears all axes, reset_integral_axis one axis, out-of-range axes are ignored;
/// set_params keeps the integrator.
#[test]
fn resets_and_set_params() {
    let mut ctl = integrator_only();
    for _ in 0..10 {
        ctl.update(&input(Vec3::zeros(), Vec3::new(1.0, 2.0, 3.0)), 0.01);
    }
    let i0 = ctl.integral();
    ctl.reset_integral_axis(3);
    ctl.reset_integral_axis(usize::MAX);
    assert_eq!(ctl.integral(), i0);
    ctl.reset_integral_axis(1);
    assert_eq!(ctl.integral(), Vec3::new(i0.x, 0.0, i0.z));

    ctl.set_params(&px4_default_params());
    assert_eq!(ctl.integral(), Vec3::new(i0.x, 0.0, i0.z));
    ctl.reset_integral();
    assert_eq!(ctl.integral(), Vec3::zeros());
}

/// A smaller limit set by set_params takes effect at the next integration step.
#[test]
fn lowered_limit_reclamps_on_next_step() {
    let mut ctl = integrator_only();
    for _ in 0..1000 {
        ctl.update(&input(Vec3::zeros(), Vec3::new(1.0, -1.0, 1.0)), 0.01);
    }
    assert_vec_near(&ctl.integral(), &Vec3::new(0.3, -0.3, 0.3), 1e-7);
    ctl.set_params(&RateControlParams {
        integrator_limit: Vec3::new(0.1, 0.1, 0.1),
        ..px4_default_params()
    });
    assert_vec_near(&ctl.integral(), &Vec3::new(0.3, -0.3, 0.3), 1e-7);
    ctl.update(&input(Vec3::zeros(), Vec3::zeros()), 0.01);
    assert_vec_near(&ctl.integral(), &Vec3::new(0.1, -0.1, 0.1), 1e-7);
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
    fn vec(&mut self, m: f32) -> Vec3 {
        Vec3::new(self.range(-m, m), self.range(-m, m), self.range(-m, m))
    }
    fn flag(&mut self) -> bool {
        self.next_f32() < 0.3
    }
}

/// Random inputs, random flags, random dt (including 0): the integrator stays finite and within
/// ±limit, and finite inputs give finite torque equal to the parallel-form formula.
#[test]
fn random_inputs_keep_integrator_bounded_and_output_formula() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let params = px4_default_params();
    let mut ctl = RateControl::new(&params);
    for step in 0..20_000 {
        let mut inp = input(rng.vec(10.0), rng.vec(10.0));
        inp.angular_accel = rng.vec(200.0);
        inp.landed = rng.next_f32() < 0.05;
        inp.saturation_positive = [rng.flag(), rng.flag(), rng.flag()];
        inp.saturation_negative = [rng.flag(), rng.flag(), rng.flag()];
        let dt = if step % 97 == 0 {
            0.0
        } else {
            rng.range(0.000_125, 0.02)
        };
        let int_before = ctl.integral();
        let t = ctl.update(&inp, dt);
        let e = inp.rate_sp - inp.rate;
        let expected = params.gain_p.component_mul(&e) + int_before
            - params.gain_d.component_mul(&inp.angular_accel);
        assert_vec_near(&t, &expected, 1e-4);
        let i = ctl.integral();
        for a in 0..3 {
            assert!(i[a].is_finite() && i[a].abs() <= params.integrator_limit[a]);
            // Frozen directions never move the integrator that way.
            if inp.saturation_positive[a] {
                assert!(i[a] <= int_before[a]);
            }
            if inp.saturation_negative[a] {
                assert!(i[a] >= int_before[a]);
            }
            if inp.landed || dt == 0.0 {
                assert_eq!(i[a], int_before[a]);
            }
        }
    }
}
