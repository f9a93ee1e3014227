//! Ports of PX4's `ControlAllocationPseudoInverseTest.cpp`
//! (`src/lib/control_allocation/control_allocation/`), then own tests: the normalized mix for
//! quad X, quad + and hexa X against the legacy mixer tables of px4-reference.md §5.3.
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use crate::control::allocation::effectiveness::{Geometry, RotorGeometry};
use crate::control::allocation::sequential_desaturation::ActuatorLimits;
use crate::math::Vec3;
use core::f32::consts::FRAC_1_SQRT_2;

/// ControlAllocationPseudoInverseTest.cpp, ControlAllocationTest.AllZeroCase
#[test]
fn all_zero_case() {
    let e = Effectiveness::zeros();
    let method = PseudoInverse::unscaled(&e, 16);
    let mut actuator_sp = method.allocate(&ControlVector::zeros());
    ActuatorLimits::motors(16).clip(&mut actuator_sp);
    let control_allocated = method.allocated_control(&e, &actuator_sp);
    assert_eq!(actuator_sp, ActuatorVector::zeros());
    assert_eq!(control_allocated, ControlVector::zeros());
}

/// ControlAllocationPseudoInverseTest.cpp, ControlAllocationMetricTest.AllZeroCase
///
/// Metric allocation (no normalization, physical units) is not implemented here — PX4's
/// multirotor path never uses it; the port checks the same zero-in/zero-out property for
/// both normalization settings of the normalized allocator.
#[test]
fn metric_all_zero_case() {
    let e = Effectiveness::zeros();
    for normalize_rpy in [false, true] {
        let method = PseudoInverse::new(&e, 16, normalize_rpy);
        let actuator_sp = method.allocate(&ControlVector::zeros());
        assert_eq!(actuator_sp, ActuatorVector::zeros());
        assert_eq!(
            method.allocated_control(&e, &actuator_sp),
            ControlVector::zeros()
        );
        assert!(method.mix().iter().all(|&v| v == 0.0));
    }
}

// ---- own tests ----

/// Deterministic splitmix64 generator.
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
        let unit = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * unit
    }
}

#[test]
fn geninv_satisfies_the_penrose_conditions() {
    let mut rng = Rng(7);
    for case in 0..200 {
        let mut e = Effectiveness::zeros();
        let cols = 1 + (rng.next_u64() % 16) as usize;
        for j in 0..6 {
            // Some cases get a zero row or a duplicated row (rank deficiency).
            for i in 0..cols {
                e[(j, i)] = rng.uniform(-2.0, 2.0);
            }
        }
        if case % 3 == 0 {
            e.row_mut(4).fill(0.0);
        }
        if case % 5 == 0 {
            let r = e.row(0).into_owned() * 0.5;
            e.row_mut(2).copy_from(&r);
        }
        let m = geninv(&e);
        let tol = 2e-3 * (1.0 + m.abs().max());
        assert!((e * m * e - e).abs().max() < tol, "E M E = E, case {case}");
        assert!((m * e * m - m).abs().max() < tol, "M E M = M, case {case}");
        let em = e * m;
        let me = m * e;
        assert!((em - em.transpose()).abs().max() < tol, "EM symmetric");
        assert!((me - me.transpose()).abs().max() < tol, "ME symmetric");
    }
}

#[test]
fn non_finite_effectiveness_gives_zero_mix() {
    let mut e = Effectiveness::zeros();
    e[(0, 0)] = f32::NAN;
    e[(1, 1)] = 1.0;
    assert!(geninv(&e).iter().all(|&v| v == 0.0));
    e[(0, 0)] = f32::INFINITY;
    assert!(geninv(&e).iter().all(|&v| v == 0.0));
    assert_eq!(uncontrollable_axis(&e), Some(ControlAxis::Roll));
}

fn quad_x_unit() -> Effectiveness {
    Geometry::quad_x(1.0, 1.0, 1.0, 0.05)
        .unwrap()
        .effectiveness()
}

#[test]
fn quad_x_mix_without_rpy_normalization() {
    let p = PseudoInverse::new(&quad_x_unit(), 4, false);
    let m = p.mix();
    let roll = [-0.25, 0.25, 0.25, -0.25];
    let pitch = [0.25, -0.25, 0.25, -0.25];
    let yaw = [5.0, 5.0, -5.0, -5.0];
    for i in 0..4 {
        assert!((m[(i, 0)] - roll[i]).abs() < 1e-5);
        assert!((m[(i, 1)] - pitch[i]).abs() < 1e-5);
        assert!((m[(i, 2)] - yaw[i]).abs() < 1e-4);
        assert!((m[(i, 5)] + 1.0).abs() < 1e-5, "Fz column normalized to −1");
        assert_eq!(m[(i, 3)], 0.0);
        assert_eq!(m[(i, 4)], 0.0);
    }
    let s = p.scale();
    assert_eq!((s[0], s[1], s[2]), (1.0, 1.0, 1.0));
    for axis in 3..6 {
        assert!(
            (s[axis] - 0.25).abs() < 1e-6,
            "empty Fx/Fy take the Fz scale"
        );
    }
}

/// Legacy table rows (roll, pitch, yaw, thrust) against our normalized mix
/// (roll, pitch, yaw, −Fz), each column multiplied by `rp_factor` for roll and pitch.
fn assert_matches_legacy(p: &PseudoInverse, legacy: &[[f32; 4]], rp_factor: f32) {
    let m = p.mix();
    for (i, row) in legacy.iter().enumerate() {
        let ours = [m[(i, 0)], m[(i, 1)], m[(i, 2)], -m[(i, 5)]];
        let want = [row[0] * rp_factor, row[1] * rp_factor, row[2], row[3]];
        for k in 0..4 {
            assert!(
                (ours[k] - want[k]).abs() < 1e-4,
                "rotor {}: ours {ours:?} vs legacy-derived {want:?}",
                i + 1
            );
        }
    }
}

#[test]
fn quad_x_normalized_mix_equals_legacy_table() {
    // §5.3: rotors at (±0.707107, ±0.707107), Ct 1, Cm 0.05; the table's 0.707107 is 1/√2.
    let s = FRAC_1_SQRT_2;
    let e = Geometry::quad_x(s, s, 1.0, 0.05).unwrap().effectiveness();
    let legacy = [
        [-s, s, 1.0, 1.0],
        [s, -s, 1.0, 1.0],
        [s, s, -1.0, 1.0],
        [-s, -s, -1.0, 1.0],
    ];
    assert_matches_legacy(&PseudoInverse::new(&e, 4, true), &legacy, 1.0);
    // The arm length does not matter after normalization.
    let e = Geometry::quad_x(1.0, 1.0, 1.0, 0.05)
        .unwrap()
        .effectiveness();
    assert_matches_legacy(&PseudoInverse::new(&e, 4, true), &legacy, 1.0);
}

#[test]
fn quad_plus_normalized_mix_differs_from_legacy_by_the_nonzero_count() {
    // §5.3 quad_plus: 1 right CCW, 2 left CCW, 3 front CW, 4 rear CW, Ct 1, Cm 0.05.
    let rotor = |x: f32, y: f32, km: f32| RotorGeometry::new(Vec3::new(x, y, 0.0), 1.0, km);
    let g = Geometry::from_rotors(&[
        rotor(0.0, 1.0, 0.05),
        rotor(0.0, -1.0, 0.05),
        rotor(1.0, 0.0, -0.05),
        rotor(-1.0, 0.0, -0.05),
    ])
    .unwrap();
    let legacy = [
        [-1.0, 0.0, 1.0, 1.0],
        [1.0, 0.0, 1.0, 1.0],
        [0.0, 1.0, -1.0, 1.0],
        [0.0, -1.0, -1.0, 1.0],
    ];
    // The legacy rule divides by sqrt(N/2) with N = 4 rotors; the current one counts only the
    // 2 nonzero roll (pitch) entries, giving ±0.707107 instead of ±1 (DERIVED, §5.3 note).
    let p = PseudoInverse::new(&g.effectiveness(), 4, true);
    assert_matches_legacy(&p, &legacy, FRAC_1_SQRT_2);
    assert!((p.mix()[(0, 0)] + FRAC_1_SQRT_2).abs() < 1e-5);
}

#[test]
fn hexa_x_normalized_mix_differs_from_legacy_by_sqrt_two_thirds() {
    // Legacy `_config_hex_x` (MultirotorMixer, unit arm, Ct 1, Cm 0.05).
    let legacy = [
        [-1.0, 0.0, -1.0, 1.0],
        [1.0, 0.0, 1.0, 1.0],
        [0.5, 0.866_025, -1.0, 1.0],
        [-0.5, -0.866_025, 1.0, 1.0],
        [-0.5, 0.866_025, 1.0, 1.0],
        [0.5, -0.866_025, -1.0, 1.0],
    ];
    let e = Geometry::hexa_x(1.0, 1.0, 0.05).unwrap().effectiveness();
    // Current rule: roll has 6 nonzero entries (s_r = 1/3) but pitch only 4
    // (s_p = sqrt(1/6)); the shared scale max(s_r, s_p) shrinks both columns by
    // sqrt(2/3) = 0.816497 relative to the legacy sqrt(N/2) rule (DERIVED).
    let p = PseudoInverse::new(&e, 6, true);
    assert_matches_legacy(&p, &legacy, (2.0_f32 / 3.0).sqrt());
    assert!((p.scale()[0] - (1.0_f32 / 6.0).sqrt()).abs() < 1e-5);
}

#[test]
fn normalized_mix_inverts_e_on_controllable_axes() {
    for (name, g) in [
        ("x500", Geometry::px4_x500().unwrap()),
        ("quad+", Geometry::quad_plus(0.25, 6.5, 0.05).unwrap()),
        ("hexa", Geometry::hexa_x(0.3, 6.5, 0.05).unwrap()),
    ] {
        let e = g.effectiveness();
        let n = g.rotors().len();
        for normalize_rpy in [false, true] {
            let p = PseudoInverse::new(&e, n, normalize_rpy);
            // E·M·diag(scale) is the identity on roll, pitch, yaw and Fz.
            let em = e * p.mix();
            for k in [0, 1, 2, 5] {
                for j in 0..6 {
                    let want = if j == k { 1.0 } else { 0.0 };
                    let got = em[(j, k)] * p.scale()[k];
                    assert!(
                        (got - want).abs() < 1e-3,
                        "{name} {normalize_rpy}: [{j},{k}] = {got}"
                    );
                }
            }
            let c = ControlVector::new(0.1, -0.05, 0.02, 0.0, 0.0, -0.5);
            let back = p.allocated_control(&e, &p.allocate(&c));
            assert!((back - c).abs().max() < 1e-3, "{name}: {back:?}");
        }
    }
}

#[test]
fn x500_normalized_mix_has_unit_collective_and_yaw_peak() {
    let g = Geometry::px4_x500().unwrap();
    let p = PseudoInverse::new(&g.effectiveness(), 4, true);
    let m = p.mix();
    for i in 0..4 {
        assert!((m[(i, 5)] + 1.0).abs() < 1e-5, "Fz column −1");
    }
    assert!(
        (m.column(2).max() - 1.0).abs() < 1e-6,
        "yaw normalized by its max"
    );
}

#[test]
fn normalization_divides_columns_then_zeroes_small_entries() {
    let mut mix = MixMatrix::zeros();
    mix[(0, 0)] = 2.0e-3; // 1e-3 after the scale of 2: kept (not < 1e-3)
    mix[(1, 0)] = 1.9e-3; // 0.95e-3: zeroed
    mix[(2, 2)] = 4.0;
    mix[(3, 5)] = -0.5e-3; // below 1e-3 with scale 1: zeroed
    mix[(5, 1)] = 0.5e-3; // row 5 ≥ num_actuators = 4: left alone
    let scale = ControlVector::new(2.0, 2.0, 4.0, 1.0, 1.0, 1.0);
    normalize(&mut mix, &scale, 4);
    assert!((mix[(0, 0)] - 1.0e-3).abs() < 1e-9);
    assert_eq!(mix[(1, 0)], 0.0);
    assert_eq!(mix[(2, 2)], 1.0);
    assert_eq!(mix[(3, 5)], 0.0);
    assert_eq!(mix[(5, 1)], 0.25e-3);
}

#[test]
fn scales_below_flt_epsilon_leave_columns_alone() {
    let mut mix = MixMatrix::zeros();
    mix[(0, 0)] = 0.5;
    mix[(0, 2)] = -0.5; // yaw column with a negative maximum
    let scale = ControlVector::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0);
    normalize(&mut mix, &scale, 1);
    assert_eq!(mix[(0, 0)], 0.5);
    assert_eq!(mix[(0, 2)], -0.5);
}

#[test]
fn uncontrollable_axes_are_named_in_priority_order() {
    let rotor = |x: f32, y: f32, km: f32| RotorGeometry::new(Vec3::new(x, y, 0.0), 6.5, km);
    // All rotors on the x axis: no roll lever.
    let inline = Geometry::from_rotors(&[
        rotor(1.0, 0.0, 0.05),
        rotor(-1.0, 0.0, 0.05),
        rotor(0.5, 0.0, -0.05),
        rotor(-0.5, 0.0, -0.05),
    ])
    .unwrap();
    assert_eq!(
        uncontrollable_axis(&inline.effectiveness()),
        Some(ControlAxis::Roll)
    );
    // All rotors on the y axis: no pitch lever.
    let lateral = Geometry::from_rotors(&[
        rotor(0.0, 1.0, 0.05),
        rotor(0.0, -1.0, 0.05),
        rotor(0.0, 0.5, -0.05),
        rotor(0.0, -0.5, -0.05),
    ])
    .unwrap();
    assert_eq!(
        uncontrollable_axis(&lateral.effectiveness()),
        Some(ControlAxis::Pitch)
    );
    // KM = 0: no yaw.
    let no_yaw = Geometry::quad_x(1.0, 1.0, 6.5, 0.0).unwrap();
    assert_eq!(
        uncontrollable_axis(&no_yaw.effectiveness()),
        Some(ControlAxis::Yaw)
    );
    // All propellers turning the same way: yaw only with collective thrust.
    let same_dir = Geometry::from_rotors(&[
        rotor(1.0, 1.0, 0.05),
        rotor(-1.0, -1.0, 0.05),
        rotor(1.0, -1.0, 0.05),
        rotor(-1.0, 1.0, 0.05),
    ])
    .unwrap();
    assert_eq!(
        uncontrollable_axis(&same_dir.effectiveness()),
        Some(ControlAxis::Yaw)
    );
    // Horizontal thrusters: full torque authority, no vertical force.
    let thruster = |p: [f32; 3], a: [f32; 3]| RotorGeometry {
        position: Vec3::from(p),
        axis: Vec3::from(a),
        thrust_coef: 1.0,
        moment_ratio: 0.0,
    };
    let boat = Geometry::from_rotors(&[
        thruster([0.0, 0.0, -0.1], [1.0, 0.0, 0.0]),
        thruster([0.0, 0.0, 0.1], [-1.0, 0.0, 0.0]),
        thruster([0.0, 0.0, -0.1], [0.0, 1.0, 0.0]),
        thruster([0.0, 0.0, 0.1], [0.0, -1.0, 0.0]),
        thruster([0.2, 0.0, 0.0], [0.0, 1.0, 0.0]),
        thruster([-0.2, 0.0, 0.0], [0.0, -1.0, 0.0]),
    ])
    .unwrap();
    assert_eq!(
        uncontrollable_axis(&boat.effectiveness()),
        Some(ControlAxis::ThrustZ)
    );
    // Every standard preset is fully controllable.
    for g in [
        Geometry::quad_x(0.2, 0.2, 6.5, 0.05).unwrap(),
        Geometry::quad_plus(0.2, 6.5, 0.05).unwrap(),
        Geometry::hexa_x(0.2, 6.5, 0.05).unwrap(),
        Geometry::px4_x500().unwrap(),
    ] {
        assert_eq!(uncontrollable_axis(&g.effectiveness()), None);
    }
}
