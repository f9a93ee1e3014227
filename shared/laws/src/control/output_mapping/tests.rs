//! Output mapping (`FunctionMotors.hpp`, `mixer_module.cpp`): PX4 has no unit test for these,
//! so the cases below follow px4-reference.md §5.2 and the PX4 sources.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;

fn params(thr_mdl_fac: f32) -> OutputMappingParams {
    OutputMappingParams {
        thr_mdl_fac,
        ..OutputMappingParams::default()
    }
}

#[test]
fn defaults_are_px4_defaults() {
    let p = OutputMappingParams::default();
    assert_eq!(p.thr_mdl_fac, 0.0);
    assert_eq!((p.pwm_min, p.pwm_max, p.pwm_disarmed), (1000, 2000, 1000));
}

#[test]
fn thrust_curve_inverse_values() {
    // f = 0 (and any inactive f): identity.
    for f in [0.0, 0.5 * FLT_EPSILON, 1.5, -0.3, f32::NAN] {
        for u in [-0.5, 0.0, 0.3, 1.0] {
            assert_eq!(thrust_to_command(u, f), u, "f = {f}");
        }
    }
    // f = 1: x = sqrt(u).
    assert!((thrust_to_command(0.25, 1.0) - 0.5).abs() < 1e-6);
    assert!((thrust_to_command(1.0, 1.0) - 1.0).abs() < 1e-6);
    // f = 0.5: 0.5x² + 0.5x = 0.5 → x = (√5 − 1)/2.
    let golden = (5.0_f32.sqrt() - 1.0) / 2.0;
    assert!((thrust_to_command(0.5, 0.5) - golden).abs() < 1e-6);
    // The formula of §5.2: x = −b/(2f) + sqrt(b²/(4f²) + u/f), b = 1 − f.
    let (f, u) = (0.3_f32, 0.42_f32);
    let b = 1.0 - f;
    let x = -b / (2.0 * f) + (b * b / (4.0 * f * f) + u / f).sqrt();
    assert!((thrust_to_command(u, f) - x).abs() < 1e-6);
    // Full thrust stays full, zero stays zero, |u| ≤ FLT_EPSILON is untouched.
    assert!((thrust_to_command(1.0, 0.3) - 1.0).abs() < 1e-6);
    assert_eq!(thrust_to_command(0.0, 0.3), 0.0);
    assert_eq!(thrust_to_command(FLT_EPSILON, 0.3), FLT_EPSILON);
    // Negative (reversible) commands use the mirrored curve.
    assert!((thrust_to_command(-0.42, 0.3) + x).abs() < 1e-6);
    // NaN passes through.
    assert!(thrust_to_command(f32::NAN, 0.3).is_nan());
}

#[test]
fn thrust_curve_round_trip() {
    for f in [0.0, 0.1, 0.3, 0.5, 0.8, 1.0] {
        for k in -100..=100 {
            let u = k as f32 / 100.0;
            let x = thrust_to_command(u, f);
            assert!((command_to_thrust(x, f) - u).abs() < 2e-6, "f {f}, u {u}");
            // The curve bends up: the command is never below the thrust for u ∈ [0, 1].
            if u >= 0.0 {
                assert!(x >= u - 1e-6 && x <= 1.0 + 1e-6);
            }
        }
    }
}

#[test]
fn motor_to_output_remaps_and_stops() {
    let p = OutputMappingParams::default();
    assert_eq!(motor_to_output(0.0, &p), -1.0);
    assert_eq!(motor_to_output(1.0, &p), 1.0);
    assert_eq!(motor_to_output(0.5, &p), 0.0);
    // Within −FLT_EPSILON still counts as zero, below it as "stopped".
    assert!((motor_to_output(-0.5 * FLT_EPSILON, &p) + 1.0).abs() < 1e-6);
    assert!(motor_to_output(-0.1, &p).is_nan());
    assert!(motor_to_output(f32::NAN, &p).is_nan());
    // With the thrust curve, 25 % thrust at f = 1 is 50 % command → output 0.
    assert!(motor_to_output(0.25, &params(1.0)).abs() < 1e-6);
}

#[test]
fn output_to_pwm_is_linear_rounded_and_clamped() {
    let p = OutputMappingParams::default();
    assert_eq!(output_to_pwm(-1.0, &p), 1000);
    assert_eq!(output_to_pwm(0.0, &p), 1500);
    assert_eq!(output_to_pwm(1.0, &p), 2000);
    assert_eq!(output_to_pwm(-0.2469, &p), 1377); // 1376.55 → 1377
    assert_eq!(output_to_pwm(-0.2471, &p), 1376); // 1376.45 → 1376
    assert_eq!(output_to_pwm(-3.0, &p), 1000);
    assert_eq!(output_to_pwm(7.0, &p), 2000);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_eq!(output_to_pwm(bad, &p), p.pwm_disarmed);
    }
    // Other ranges, including an inverted one.
    let oneshot = OutputMappingParams {
        pwm_min: 125,
        pwm_max: 250,
        pwm_disarmed: 0,
        ..p
    };
    assert_eq!(output_to_pwm(0.0, &oneshot), 188); // 187.5 rounds away from zero
    let inverted = OutputMappingParams {
        pwm_min: 2000,
        pwm_max: 1000,
        ..p
    };
    assert_eq!(output_to_pwm(-1.0, &inverted), 2000);
    assert_eq!(output_to_pwm(0.5, &inverted), 1250);
}

#[test]
fn motor_to_pwm_full_chain() {
    let p = OutputMappingParams {
        pwm_disarmed: 900,
        ..OutputMappingParams::default()
    };
    assert_eq!(motor_to_pwm(0.0, true, &p), 1000);
    assert_eq!(motor_to_pwm(0.6, true, &p), 1600);
    assert_eq!(motor_to_pwm(1.0, true, &p), 2000);
    assert_eq!(motor_to_pwm(1.7, true, &p), 2000);
    // Disarmed, stopped (NaN) or negative: the disarmed pulse.
    assert_eq!(motor_to_pwm(0.6, false, &p), 900);
    assert_eq!(motor_to_pwm(f32::NAN, true, &p), 900);
    assert_eq!(motor_to_pwm(-0.2, true, &p), 900);
    // THR_MDL_FAC 0.3 at 42 % thrust → command ≈ 0.4950 → 1495 µs (DERIVED).
    let curved = OutputMappingParams {
        thr_mdl_fac: 0.3,
        ..p
    };
    let x = thrust_to_command(0.42, 0.3);
    assert_eq!(
        motor_to_pwm(0.42, true, &curved),
        (1000.0 + 1000.0 * x).round() as u16
    );
    assert_eq!(motor_to_pwm(0.42, true, &curved), 1495);
}

#[test]
fn pwm_to_command_inverts_the_output_stage() {
    let p = OutputMappingParams::default();
    for pwm in 1000..=2000u16 {
        let x = pwm_to_command(pwm, &p);
        assert!((0.0..=1.0).contains(&x));
        assert_eq!(output_to_pwm(2.0 * x - 1.0, &p), pwm, "pwm {pwm}");
    }
    for k in 0..=1000 {
        let u = k as f32 / 1000.0;
        let back = pwm_to_command(motor_to_pwm(u, true, &p), &p);
        assert!((back - u).abs() <= 0.5e-3 + 1e-6, "u {u} → {back}");
    }
    assert_eq!(pwm_to_command(900, &p), 0.0);
    assert_eq!(pwm_to_command(2100, &p), 1.0);
    let degenerate = OutputMappingParams {
        pwm_min: 1500,
        pwm_max: 1500,
        ..p
    };
    assert_eq!(pwm_to_command(1500, &degenerate), 0.0);
}

#[test]
fn pwm_to_motor_undoes_the_thrust_curve() {
    let p = params(0.3);
    for k in 0..=100 {
        let u = k as f32 / 100.0;
        let back = pwm_to_motor(motor_to_pwm(u, true, &p), &p);
        // One microsecond of quantization is at most ~1.3e-3 of thrust at f = 0.3.
        assert!((back - u).abs() < 1.5e-3, "u {u} → {back}");
    }
}

#[test]
fn mapping_functions_are_pure() {
    // Free functions over `&OutputMappingParams`: evaluation order cannot matter.
    let p = params(0.4);
    let inputs: Vec<f32> = (0..200).map(|k| k as f32 / 150.0 - 0.2).collect();
    let forward: Vec<u16> = inputs.iter().map(|&u| motor_to_pwm(u, true, &p)).collect();
    let mut backward: Vec<u16> = inputs
        .iter()
        .rev()
        .map(|&u| motor_to_pwm(u, true, &p))
        .collect();
    backward.reverse();
    assert_eq!(forward, backward);
}
