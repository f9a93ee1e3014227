//! Ports of PX4's `AlphaFilterTest.cpp` and the `LowPassFilter2p*Test.cpp` files (one nested
//! module per gtest suite), then rtflight's own checks: DC gain, −3 dB at the cutoff, steady-state
//! reset, NaN behaviour and the rate-loop yaw-torque α values of px4-reference.md §4.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;

const PI: f32 = core::f32::consts::PI;

fn assert_near(a: f32, b: f32, tol: f32) {
    assert!((a - b).abs() <= tol, "{a} != {b} (tol {tol})");
}

/// gtest `EXPECT_FLOAT_EQ` (4 ULP) translated per px4-reference.md §0.3.
fn assert_float_eq(a: f32, b: f32) {
    assert!(
        (a - b).abs() <= 1e-5 * b.abs().max(1.0),
        "{a} != {b} (float_eq)"
    );
}

/// PX4 `src/lib/mathlib/math/test/AlphaFilterTest.cpp`, suite `AlphaFilterTest`.
mod alpha_filter_test {
    use super::*;

    /// AlphaFilterTest.cpp, AlphaFilterTest.initializeToZero
    #[test]
    fn initialize_to_zero() {
        let filter_float = AlphaFilter::<f32>::new();
        assert_eq!(filter_float.state(), 0.0);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.resetToValue
    #[test]
    fn reset_to_value() {
        let mut filter_float = AlphaFilter::<f32>::new();
        let reset_value = 42.42;
        filter_float.reset(reset_value);
        assert_eq!(filter_float.state(), reset_value);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.runZero
    #[test]
    fn run_zero() {
        let mut filter_float = AlphaFilter::<f32>::new();
        for _ in 0..10 {
            filter_float.update(0.0);
        }
        assert_eq!(filter_float.state(), 0.0);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.runPositive
    #[test]
    fn run_positive() {
        // GIVEN an input of 1 in a filter with alpha = 0.1 (time constant of 9 samples)
        let mut filter_float = AlphaFilter::<f32>::new();
        filter_float.set_alpha(0.1);
        // WHEN we run the filter 9 times
        for _ in 0..9 {
            filter_float.update(1.0);
        }
        // THEN the state of the filter should have reached 63%
        assert_near(filter_float.state(), 0.63, 0.02);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.runNegative
    #[test]
    fn run_negative() {
        let mut filter_float = AlphaFilter::<f32>::new();
        filter_float.set_alpha(0.1);
        for _ in 0..9 {
            filter_float.update(-1.0);
        }
        assert_near(filter_float.state(), -0.63, 0.02);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.riseTime
    #[test]
    fn rise_time() {
        let mut filter_float = AlphaFilter::<f32>::new();
        filter_float.set_alpha(0.1);
        // WHEN we run the filter 27 times (3 * time constant)
        for _ in 0..3 * 9 {
            filter_float.update(1.0);
        }
        // THEN the state of the filter should have reached 95%
        assert_near(filter_float.state(), 0.95, 0.02);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.convergence
    #[test]
    fn convergence() {
        let mut filter_float = AlphaFilter::<f32>::new();
        filter_float.set_alpha(0.1);
        // WHEN we run the filter 45 times (5 * time constant)
        for _ in 0..5 * 9 {
            filter_float.update(1.0);
        }
        assert_near(filter_float.state(), 1.0, 0.01);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.convergenceVector3f
    #[test]
    fn convergence_vector3f() {
        let mut filter_v3 = AlphaFilter::<Vec3>::new();
        let input = Vec3::new(3.0, 7.0, -11.0);
        filter_v3.set_alpha(0.1);
        for _ in 0..5 * 9 {
            filter_v3.update(input);
        }
        // THEN converged to the input (1% error allowed)
        let output = filter_v3.state();
        for i in 0..3 {
            assert_near(output[i], input[i], (0.01 * input[i]).abs());
        }
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.convergenceVector3fAlpha
    #[test]
    fn convergence_vector3f_alpha() {
        // GIVEN a Vector3f input in a filter with a defined time constant and sampling time 1
        let mut filter_v3 = AlphaFilter::<Vec3>::new();
        let input = Vec3::new(3.0, 7.0, -11.0);
        let tau = 18.0;
        let dt = 1.0;
        filter_v3.set_parameters(dt, tau);
        // WHEN we run the filter 18 times (1 * time constant)
        for _ in 0..18 {
            filter_v3.update(input);
        }
        // THEN the state of the filter should have reached 63% (2% error allowed)
        let output = filter_v3.state();
        for i in 0..3 {
            assert_near(output[i], 0.63 * input[i], (0.02 * input[i]).abs());
        }
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.convergenceVector3fTauDt
    #[test]
    fn convergence_vector3f_tau_dt() {
        let mut filter_v3 = AlphaFilter::<Vec3>::new();
        let input = Vec3::new(51.0, 7.0, -11.0);
        let tau = 2.0_f32;
        let dt = 0.1_f32;
        filter_v3.set_parameters(dt, tau);
        // WHEN we run the filter (1 * time constant); PX4 loops `i < n` with float n = tau/dt
        let n = tau / dt;
        let mut i = 0;
        while (i as f32) < n {
            filter_v3.update(input);
            i += 1;
        }
        let output = filter_v3.state();
        for i in 0..3 {
            assert_near(output[i], 0.63 * input[i], (0.02 * input[i]).abs());
        }
        // ALSO when the filter is reset to a specified value, it holds exactly those values
        let reset_vector = Vec3::new(-1.0, 71.0, -42.0);
        filter_v3.reset(reset_vector);
        assert_eq!(filter_v3.state(), reset_vector);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.AllZeroTest
    #[test]
    fn all_zero_test() {
        let mut alpha_filter = AlphaFilter::<f32>::new();
        alpha_filter.update(0.0);
        assert_float_eq(alpha_filter.state(), 0.0);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.AlphaOneTest
    #[test]
    fn alpha_one_test() {
        // A time constant 1e10 times the sample interval: α ≈ 1e-10, the state barely moves.
        let mut alpha_filter = AlphaFilter::<f32>::new();
        alpha_filter.set_parameters(1e-5, 1e5);
        for _ in 0..100 {
            alpha_filter.update(1.0);
            assert_near(alpha_filter.state(), 0.0, 1e-4);
        }
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.AlphaZeroTest
    #[test]
    fn alpha_zero_test() {
        // Time constant 0: α = 1, the output is the sample.
        let mut alpha_filter = AlphaFilter::<f32>::new();
        alpha_filter.set_parameters(0.1, 0.0);
        for i in 0..100 {
            let new_sample = i as f32;
            alpha_filter.update(new_sample);
            assert_float_eq(alpha_filter.state(), new_sample);
        }
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.SetFrequencyTest
    #[test]
    fn set_frequency_test() {
        let mut alpha_filter = AlphaFilter::<f32>::new();
        let fs = 0.1;
        assert!(!alpha_filter.set_cutoff_freq(fs, 0.0));
        assert!(!alpha_filter.set_cutoff_freq(fs, fs)); // cutoff above Nyquist
        assert!(!alpha_filter.set_cutoff_freq(0.0, fs / 4.0));
        assert!(!alpha_filter.set_cutoff_freq(0.0, 0.0));
        assert!(!alpha_filter.set_cutoff_freq(-fs, fs / 4.0));
        assert!(!alpha_filter.set_cutoff_freq(-fs, -fs / 4.0));
        assert!(!alpha_filter.set_cutoff_freq(fs, -fs / 4.0));
        // Rejected designs leave α untouched.
        assert_eq!(alpha_filter.alpha(), 0.0);

        assert!(alpha_filter.set_cutoff_freq(fs, fs / 4.0));
        // α = T/(T + τ) with T = 1/fs, τ = 1/(2π fc) = 2/(π fs): α = π/(π + 2).
        assert_near(alpha_filter.alpha(), PI / (PI + 2.0), 1e-6);
    }

    /// AlphaFilterTest.cpp, AlphaFilterTest.ConvergenceTest
    #[test]
    fn convergence_test() {
        let mut alpha_filter = AlphaFilter::<f32>::new();
        alpha_filter.set_parameters(0.1, 1.0);
        let mut last_value = 0.0;
        for _ in 0..100 {
            alpha_filter.update(1.0);
            assert!(alpha_filter.state() >= last_value);
            last_value = alpha_filter.state();
        }
        assert_near(last_value, 1.0, 1e-4);
        for _ in 0..1000 {
            alpha_filter.update(-100.0);
            assert!(alpha_filter.state() <= last_value);
            last_value = alpha_filter.state();
        }
        assert_near(last_value, -100.0, 1e-4);
    }
}

/// rtflight's own AlphaFilter checks.
mod alpha_filter_extra {
    use super::*;

    /// px4-reference.md §4: the yaw-torque low-pass at MC_YAW_TQ_CUTOFF = 2 Hz has
    /// α = 0.0155 at 800 Hz, 0.0305 at 400 Hz and 0.0479 at 250 Hz.
    #[test]
    fn yaw_torque_cutoff_alpha_matches_reference_table() {
        let mut lpf = AlphaFilter::<f32>::new();
        lpf.set_time_constant_from_cutoff(2.0);
        assert_near(lpf.cutoff_freq(), 2.0, 1e-5);
        for (rate_hz, alpha) in [(800.0_f32, 0.0155), (400.0, 0.0305), (250.0, 0.0479)] {
            lpf.update_with_dt(0.0, 1.0 / rate_hz);
            assert_near(lpf.alpha(), alpha, 5e-5);
        }
    }

    /// MC_YAW_TQ_CUTOFF = 0 disables the yaw low-pass: τ = 0 gives α = 1.
    #[test]
    fn zero_cutoff_passes_through_with_dt() {
        let mut lpf = AlphaFilter::<f32>::new();
        lpf.set_time_constant_from_cutoff(0.0);
        assert_eq!(lpf.time_constant(), 0.0);
        assert_eq!(lpf.update_with_dt(0.37, 0.004), 0.37);
        assert_eq!(lpf.update_with_dt(-1.5, 0.004), -1.5);
        // NaN cutoff behaves like 0 (no NaN time constant).
        lpf.set_time_constant_from_cutoff(f32::NAN);
        assert_eq!(lpf.time_constant(), 0.0);
    }

    /// dt = 0 with τ = 0 (denominator ≤ FLT_EPSILON) or NaN dt keeps the previous α.
    #[test]
    fn degenerate_dt_keeps_previous_alpha() {
        let mut lpf = AlphaFilter::<f32>::with_parameters(0.01, 0.09);
        assert_near(lpf.alpha(), 0.1, 1e-6);
        lpf.set_time_constant_from_cutoff(0.0);
        lpf.update_with_dt(1.0, 0.0);
        assert_near(lpf.alpha(), 0.1, 1e-6);
        assert_near(lpf.state(), 0.1, 1e-6);
        lpf.update_with_dt(1.0, f32::NAN);
        assert_near(lpf.alpha(), 0.1, 1e-6);
        assert!(lpf.state().is_finite());
    }

    /// Variable dt: the step response after time t is 1 − Π(1 − α_k), ≈ 1 − e^{−t/τ}.
    #[test]
    fn variable_dt_step_response_follows_time_constant() {
        let mut lpf = AlphaFilter::<f32>::new();
        lpf.set_time_constant_from_cutoff(2.0);
        let tau = 1.0 / (2.0 * PI * 2.0);
        let mut t = 0.0;
        // Alternate 1.25 ms and 4 ms steps for one time constant.
        let mut k = 0;
        while t < tau {
            let dt = if k % 2 == 0 { 0.00125 } else { 0.004 };
            lpf.update_with_dt(1.0, dt);
            t += dt;
            k += 1;
        }
        // Backward-Euler discretisation: slightly slower than the continuous 63.2%.
        assert_near(lpf.state(), 1.0 - (-t / tau).exp(), 0.01);
    }

    /// A NaN sample poisons the state (PX4 has no guard); reset recovers it.
    #[test]
    fn nan_sample_poisons_state_until_reset() {
        let mut lpf = AlphaFilter::<Vec3>::with_alpha(0.5);
        lpf.update(Vec3::new(1.0, f32::NAN, 0.0));
        assert!(lpf.state().y.is_nan());
        assert_eq!(lpf.state().x, 0.5);
        lpf.reset(Vec3::zeros());
        assert_eq!(
            lpf.update(Vec3::new(2.0, 2.0, 2.0)),
            Vec3::new(1.0, 1.0, 1.0)
        );
    }

    /// DC gain 1: a constant input is a fixed point for any α.
    #[test]
    fn dc_gain_is_one() {
        for alpha in [0.01_f32, 0.3, 1.0] {
            let mut lpf = AlphaFilter::<f32>::with_alpha(alpha);
            lpf.reset(4.25);
            for _ in 0..50 {
                assert_near(lpf.update(4.25), 4.25, 1e-6);
            }
        }
    }
}

/// Runs a sine through `lpf` for `seconds` and returns the output amplitude over the last half.
fn measured_gain(lpf: &mut LowPassFilter2p<f32>, freq: f32, seconds: f32) -> f32 {
    let fs = lpf.sample_freq();
    let n = (seconds * fs) as usize;
    let mut peak = 0.0_f32;
    for i in 0..n {
        let t = i as f32 / fs;
        let y = lpf.apply((2.0 * PI * freq * t).sin());
        if i > n / 2 {
            peak = peak.max(y.abs());
        }
    }
    peak
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pVector3fTest.cpp`, fixture
/// `LowPassFilter2pVector3fTest`.
mod low_pass_filter2p_vector3f_test {
    use super::*;

    const EPSILON_NEAR: f32 = 0.08;

    fn fixture() -> LowPassFilter2p<Vec3> {
        LowPassFilter2p::new(800.0, 30.0)
    }

    fn run_simulated_filter(
        lpf: &mut LowPassFilter2p<Vec3>,
        signal_freq_hz: Vec3,
        phase_delay_deg: Vec3,
        gain_db: Vec3,
    ) {
        let phase_delay = phase_delay_deg * PI / 180.0;
        let omega = signal_freq_hz * 2.0 * PI;
        let gain = gain_db.map(|g| 10.0_f32.powf(g / 20.0));
        let dt = 1.0 / lpf.sample_freq();
        let n_steps = (1.0 / dt).round() as i32; // run for 1 second
        let mut t = 0.0_f32;
        for i in 0..n_steps {
            let input = Vec3::new(0.0, (omega[1] * t).sin(), -(omega[2] * t).sin());
            let output_expected = Vec3::new(
                0.0,
                gain[1] * (omega[1] * t - phase_delay[1]).sin(),
                -gain[2] * (omega[2] * t - phase_delay[2]).sin(),
            );
            let out = lpf.apply(input);
            t = i as f32 * dt;
            // Let some time for the filter to settle
            if t > 0.3 {
                assert_eq!(out[0], 0.0);
                assert_near(out[1], output_expected[1], EPSILON_NEAR);
                assert_near(out[2], output_expected[2], EPSILON_NEAR);
            }
        }
    }

    /// LowPassFilter2pVector3fTest.cpp, LowPassFilter2pVector3fTest.setGet
    #[test]
    fn set_get() {
        let mut lpf = fixture();
        lpf.set_cutoff_frequency(1000.0, 80.0);
        assert_eq!(lpf.sample_freq(), 1000.0);
        assert_eq!(lpf.cutoff_freq(), 80.0);
    }

    /// LowPassFilter2pVector3fTest.cpp, LowPassFilter2pVector3fTest.simulate80HzCutoff
    #[test]
    fn simulate80_hz_cutoff() {
        let mut lpf = fixture();
        let signal_freq_hz = Vec3::new(0.0, 10.0, 100.0);
        let phase_delay_deg = Vec3::new(0.0, 10.4, 108.5); // given by simulation
        let gain_db = Vec3::new(0.0, 0.0, -5.66); // given by simulation
        for sample_freq in [400.0_f32, 1000.0, 8000.0, 16000.0] {
            lpf.set_cutoff_frequency(sample_freq, 80.0);
            run_simulated_filter(&mut lpf, signal_freq_hz, phase_delay_deg, gain_db);
        }
    }
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pResetTest.cpp`, suite `LowPassFilter2pReset`.
mod low_pass_filter2p_reset {
    use super::*;

    /// LowPassFilter2pResetTest.cpp, LowPassFilter2pReset.resetSeedsStateNearSample
    #[test]
    fn reset_seeds_state_near_sample() {
        let mut lpf = LowPassFilter2p::<f32>::new(200.0, 25.0);
        for _ in 0..50 {
            lpf.apply(-5.0);
        }
        let y = lpf.reset(2.0);
        assert!(y.is_finite());
        let y2 = lpf.apply(2.0);
        assert_near(y2, 2.0, 0.75);
    }

    /// LowPassFilter2pResetTest.cpp, LowPassFilter2pReset.resetNonFiniteUsesZeroish
    #[test]
    fn reset_non_finite_uses_zeroish() {
        let mut lpf = LowPassFilter2p::<f32>::new(200.0, 25.0);
        let y = lpf.reset(f32::NAN);
        assert!(y.is_finite());
    }

    /// LowPassFilter2pResetTest.cpp, LowPassFilter2pReset.getCutoffReflectsConfig
    #[test]
    fn get_cutoff_reflects_config() {
        let lpf = LowPassFilter2p::<f32>::new(200.0, 25.0);
        assert_near(lpf.cutoff_freq(), 25.0, 1e-3);
        assert_near(lpf.sample_freq(), 200.0, 1e-3);
    }
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pScalarEdgeTest.cpp`, suite
/// `LowPassFilter2pScalarEdge`.
mod low_pass_filter2p_scalar_edge {
    use super::*;

    /// LowPassFilter2pScalarEdgeTest.cpp, LowPassFilter2pScalarEdge.invalidCutoffDisables
    #[test]
    fn invalid_cutoff_disables() {
        let mut lpf = LowPassFilter2p::<f32>::new(100.0, 10.0);
        lpf.set_cutoff_frequency(100.0, 0.0);
        assert!(lpf.apply(1.5).is_finite());
        lpf.set_cutoff_frequency(-1.0, 10.0);
        assert!(lpf.apply(2.0).is_finite());
        lpf.set_cutoff_frequency(100.0, 80.0); // >= fs/2
        assert!(lpf.apply(3.0).is_finite());
    }

    /// LowPassFilter2pScalarEdgeTest.cpp, LowPassFilter2pScalarEdge.validCutoffTracksStepEventually
    #[test]
    fn valid_cutoff_tracks_step_eventually() {
        let mut lpf = LowPassFilter2p::<f32>::new(200.0, 20.0);
        let mut y = 0.0;
        for _ in 0..400 {
            y = lpf.apply(1.0);
        }
        assert_near(y, 1.0, 0.05);
    }

    /// LowPassFilter2pScalarEdgeTest.cpp, LowPassFilter2pScalarEdge.notFiniteSampleFreqDisables
    #[test]
    fn not_finite_sample_freq_disables() {
        let mut lpf = LowPassFilter2p::<f32>::default();
        lpf.set_cutoff_frequency(f32::NAN, 10.0);
        assert!(lpf.apply(1.0).is_finite());
    }
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pScalarTest.cpp`, suite `LowPassFilter2pScalarTest`.
mod low_pass_filter2p_scalar_test {
    use super::*;

    /// LowPassFilter2pScalarTest.cpp, LowPassFilter2pScalarTest.InvalidCutoffDisablesPassthrough
    #[test]
    fn invalid_cutoff_disables_passthrough() {
        let mut lpf = LowPassFilter2p::<f32>::new(100.0, -1.0);
        assert_float_eq(lpf.cutoff_freq(), 0.0);
        assert_float_eq(lpf.apply(3.5), 3.5);
        assert_float_eq(lpf.apply(-1.0), -1.0);
    }

    /// LowPassFilter2pScalarTest.cpp, LowPassFilter2pScalarTest.NyquistCutoffDisables
    #[test]
    fn nyquist_cutoff_disables() {
        let mut lpf = LowPassFilter2p::<f32>::default();
        lpf.set_cutoff_frequency(200.0, 100.0); // == fs/2 is invalid
        assert_float_eq(lpf.cutoff_freq(), 0.0);
        assert_float_eq(lpf.apply(2.0), 2.0);
    }

    /// LowPassFilter2pScalarTest.cpp, LowPassFilter2pScalarTest.ResetSettlesTowardConstant
    #[test]
    fn reset_settles_toward_constant() {
        let mut lpf = LowPassFilter2p::<f32>::new(1000.0, 50.0);
        assert!(lpf.reset(0.0).is_finite());
        let mut y = 0.0;
        for _ in 0..500 {
            y = lpf.apply(5.0);
        }
        assert_near(y, 5.0, 0.05);
    }

    /// LowPassFilter2pScalarTest.cpp, LowPassFilter2pScalarTest.ApplyArrayMatchesSequential
    #[test]
    fn apply_array_matches_sequential() {
        let mut a = LowPassFilter2p::<f32>::new(500.0, 20.0);
        let mut b = LowPassFilter2p::<f32>::new(500.0, 20.0);
        a.reset(0.0);
        b.reset(0.0);
        let mut samples = [1.0_f32, 2.0, 3.0, 4.0];
        let mut seq = [0.0_f32; 4];
        for i in 0..4 {
            seq[i] = a.apply(samples[i]);
        }
        b.apply_array(&mut samples);
        for i in 0..4 {
            assert_float_eq(samples[i], seq[i]);
        }
    }
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pFloatTest.cpp`, suite `LowPassFilter2pFloat`.
mod low_pass_filter2p_float {
    use super::*;

    /// LowPassFilter2pFloatTest.cpp, LowPassFilter2pFloat.ConstructValidCutoff
    #[test]
    fn construct_valid_cutoff() {
        let lpf = LowPassFilter2p::<f32>::new(1000.0, 30.0);
        assert_float_eq(lpf.sample_freq(), 1000.0);
        assert_near(lpf.cutoff_freq(), 30.0, 1e-4);
    }

    /// LowPassFilter2pFloatTest.cpp, LowPassFilter2pFloat.InvalidCutoffDisables
    #[test]
    fn invalid_cutoff_disables() {
        let mut lpf = LowPassFilter2p::<f32>::default();
        lpf.set_cutoff_frequency(1000.0, -1.0);
        assert_float_eq(lpf.cutoff_freq(), 0.0);
        assert_float_eq(lpf.sample_freq(), 0.0);
        // disabled: apply is the identity (b0 = 1)
        assert_float_eq(lpf.apply(1.25), 1.25);
    }

    /// LowPassFilter2pFloatTest.cpp, LowPassFilter2pFloat.NyquistRejectDisables
    #[test]
    fn nyquist_reject_disables() {
        let lpf = LowPassFilter2p::<f32>::new(200.0, 120.0);
        assert_float_eq(lpf.cutoff_freq(), 0.0);
    }

    /// LowPassFilter2pFloatTest.cpp, LowPassFilter2pFloat.ResetFinite
    #[test]
    fn reset_finite() {
        let mut lpf = LowPassFilter2p::<f32>::new(800.0, 40.0);
        assert!(lpf.reset(3.0).is_finite());
    }

    /// LowPassFilter2pFloatTest.cpp, LowPassFilter2pFloat.DisableIdentity
    #[test]
    fn disable_identity() {
        let mut lpf = LowPassFilter2p::<f32>::new(500.0, 20.0);
        lpf.disable();
        assert_float_eq(lpf.apply(9.0), 9.0);
        assert_float_eq(lpf.apply(-2.0), -2.0);
    }
}

/// PX4 `src/lib/mathlib/math/test/LowPassFilter2pApplyArrayTest.cpp`, suite
/// `LowPassFilter2pApplyArray`.
mod low_pass_filter2p_apply_array {
    use super::*;

    /// LowPassFilter2pApplyArrayTest.cpp, LowPassFilter2pApplyArray.ConstantSequenceStable
    #[test]
    fn constant_sequence_stable() {
        let mut lpf = LowPassFilter2p::<f32>::new(1000.0, 50.0);
        let mut samples = [2.5_f32; 8];
        lpf.reset(2.5);
        lpf.apply_array(&mut samples);
        for s in samples {
            assert_near(s, 2.5, 1e-3);
        }
    }

    /// LowPassFilter2pApplyArrayTest.cpp, LowPassFilter2pApplyArray.EmptyIsNoOp
    #[test]
    fn empty_is_no_op() {
        let mut lpf = LowPassFilter2p::<f32>::new(1000.0, 50.0);
        let mut samples = [1.0_f32];
        lpf.apply_array(&mut samples[..0]);
        assert_float_eq(samples[0], 1.0);
    }
}

/// rtflight's own LowPassFilter2p checks (gyro 40 Hz / D-term 20 Hz at the MC rates).
mod low_pass_filter2p_extra {
    use super::*;

    /// DC gain 1: b0 + b1 + b2 = 1 + a1 + a2 in exact arithmetic, and a long constant input is
    /// reproduced. In f32, 1 + a1 + a2 = 4ω²/c suffers cancellation when f_c ≪ f_s (a1 ≈ −2,
    /// a2 ≈ 1), so PX4's own filter has a DC gain of 1 ± 1e-3 at 8 kHz / 30 Hz; the MC designs
    /// are within 2e-5.
    #[test]
    fn dc_gain_is_one() {
        for (fs, fc, tol) in [
            (800.0_f32, 40.0_f32, 2e-5_f32),
            (800.0, 20.0, 2e-5),
            (250.0, 40.0, 2e-5),
            (8000.0, 30.0, 1e-3),
        ] {
            let mut lpf = LowPassFilter2p::<f32>::new(fs, fc);
            assert_near(lpf.magnitude_response(0.0), 1.0, tol);
            let mut y = 0.0;
            for _ in 0..(fs as usize) {
                y = lpf.apply(-3.0);
            }
            assert_near(y, -3.0, 3.0 * tol);
        }
    }

    /// Butterworth: −3 dB (1/√2) at the cutoff, from the transfer function and from a simulated
    /// sine, for the gyro (40 Hz) and D-term (20 Hz) filters at 800 Hz and 250 Hz.
    #[test]
    fn attenuation_at_cutoff_is_minus_3_db() {
        for (fs, fc) in [
            (800.0_f32, 40.0_f32),
            (800.0, 20.0),
            (250.0, 40.0),
            (250.0, 20.0),
        ] {
            let mut lpf = LowPassFilter2p::<f32>::new(fs, fc);
            let g = lpf.magnitude_response(fc);
            assert_near(g, core::f32::consts::FRAC_1_SQRT_2, 1e-4);
            assert_near(20.0 * g.log10(), -3.01, 0.01);
            let sim = measured_gain(&mut lpf, fc, 2.0);
            assert_near(sim, core::f32::consts::FRAC_1_SQRT_2, 0.01);
        }
    }

    /// Second-order roll-off: about −12 dB per octave well above the cutoff, and monotone.
    #[test]
    fn magnitude_is_monotone_and_rolls_off() {
        let lpf = LowPassFilter2p::<f32>::new(800.0, 40.0);
        let mut last = lpf.magnitude_response(0.0);
        for k in 0..400 {
            let g = lpf.magnitude_response(k as f32);
            // Maximally flat: near DC the f32 evaluation wobbles by ~1e-6.
            assert!(g <= last + 2e-6, "not monotone at {k} Hz");
            last = g;
        }
        let ratio = lpf.magnitude_response(160.0) / lpf.magnitude_response(80.0);
        assert!(ratio < 0.3, "octave ratio {ratio}");
    }

    /// reset(x) puts the filter in the steady state of a constant x: the reset output and every
    /// following output of the same constant equal x.
    #[test]
    fn reset_is_steady_state() {
        let mut lpf = LowPassFilter2p::<Vec3>::new(800.0, 40.0);
        for i in 0..37 {
            lpf.apply(Vec3::new(i as f32, -2.0 * i as f32, 0.5));
        }
        let x = Vec3::new(0.3, -1.7, 42.0);
        let y = lpf.reset(x);
        assert!((y - x).abs().max() < 1e-4, "{y:?}");
        for _ in 0..20 {
            let y = lpf.apply(x);
            assert!((y - x).abs().max() < 1e-4, "{y:?}");
        }
    }

    /// Cutoff is floored at 0.001·fs; it must stay below Nyquist.
    #[test]
    fn cutoff_floor_and_nyquist_edge() {
        let lpf = LowPassFilter2p::<f32>::new(1000.0, 0.2);
        assert_eq!(lpf.cutoff_freq(), 1.0);
        let lpf = LowPassFilter2p::<f32>::new(1000.0, 499.9);
        assert!(lpf.cutoff_freq() > 0.0);
        let lpf = LowPassFilter2p::<f32>::new(1000.0, 500.0);
        assert_eq!(lpf.cutoff_freq(), 0.0);
        let lpf = LowPassFilter2p::<f32>::new(f32::INFINITY, 10.0);
        assert_eq!(lpf.sample_freq(), 0.0);
        let lpf = LowPassFilter2p::<f32>::new(800.0, f32::NAN);
        assert_eq!(lpf.sample_freq(), 0.0);
    }

    /// Redesign zeroes the state: the first output after `set_cutoff_frequency` is b0·x.
    #[test]
    fn set_cutoff_frequency_zeroes_state() {
        let mut lpf = LowPassFilter2p::<f32>::new(800.0, 40.0);
        lpf.reset(10.0);
        lpf.set_cutoff_frequency(800.0, 40.0);
        let first = lpf.apply(1.0);
        let mut fresh = LowPassFilter2p::<f32>::new(800.0, 40.0);
        assert_eq!(first, fresh.apply(1.0));
        assert!(first < 0.05);
    }

    /// A NaN sample poisons the state of current PX4's filter; reset (with any value, even NaN)
    /// recovers it.
    #[test]
    fn nan_sample_poisons_state_until_reset() {
        let mut lpf = LowPassFilter2p::<f32>::new(800.0, 40.0);
        lpf.reset(1.0);
        assert!(lpf.apply(f32::NAN).is_nan());
        assert!(lpf.apply(1.0).is_nan());
        assert_eq!(lpf.reset(f32::NAN), 0.0);
        assert_near(lpf.apply(0.0), 0.0, 1e-7);
        let mut lpf = LowPassFilter2p::<Vec3>::new(800.0, 40.0);
        let y = lpf.reset(Vec3::new(1.0, f32::INFINITY, 2.0));
        assert_eq!(y, Vec3::zeros());
    }

    /// Disabled filter: identity, and reset returns the (finite) sample.
    #[test]
    fn disabled_reset_returns_sample() {
        let mut lpf = LowPassFilter2p::<Vec3>::default();
        assert_eq!(lpf.magnitude_response(123.0), 1.0);
        let x = Vec3::new(1.0, -2.0, 3.0);
        assert_eq!(lpf.reset(x), x);
        assert_eq!(lpf.apply(-x), -x);
    }

    /// Bounded input gives bounded, finite output for many random designs and signals.
    #[test]
    fn random_designs_stay_bounded() {
        let mut s = 0x1234_5678_9abc_def0_u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..200 {
            let fs = 50.0 + 8000.0 * rnd();
            let fc = fs * 0.5 * rnd();
            let mut lpf = LowPassFilter2p::<f32>::new(fs, fc);
            for _ in 0..500 {
                let y = lpf.apply(2.0 * rnd() - 1.0);
                // Butterworth overshoot is bounded; 2 is a loose but failing-capable bound.
                assert!(y.is_finite() && y.abs() < 2.0, "fs {fs} fc {fc} y {y}");
            }
        }
    }
}
