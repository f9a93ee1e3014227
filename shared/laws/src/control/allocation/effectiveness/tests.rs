//! Ports of PX4's `ActuatorEffectivenessRotorsTest.cpp`
//! (`src/modules/control_allocator/VehicleActuatorEffectiveness/`), then own tests.
//! `EXPECT_EQ` on matrices/vectors is `matrix::isEqual`: |a − b| ≤ 1e-4 per element (§0.3).
#![allow(
    clippy::float_cmp,
    reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
)]

use super::*;
use core::f32::consts::{FRAC_PI_2, FRAC_PI_4};

const TOL: f32 = 1e-4;

fn expected_matrix(rows: [&[f32]; 6]) -> Effectiveness {
    let mut e = Effectiveness::zeros();
    for (j, row) in rows.iter().enumerate() {
        for (i, &v) in row.iter().enumerate() {
            e[(j, i)] = v;
        }
    }
    e
}

fn assert_matrix_eq(actual: &Effectiveness, expected: &Effectiveness) {
    for j in 0..6 {
        for i in 0..MAX_ROTORS {
            let (a, b) = (actual[(j, i)], expected[(j, i)]);
            assert!(
                (a - b).abs() <= TOL,
                "E[{j},{i}] = {a}, expected {b}\n{actual}"
            );
        }
    }
}

fn assert_vec_eq(actual: Vec3, expected: Vec3) {
    assert!(
        (actual - expected).abs().max() <= TOL,
        "{actual:?} != {expected:?}"
    );
}

fn up(x: f32, y: f32, km: f32) -> RotorGeometry {
    RotorGeometry::new(Vec3::new(x, y, 0.0), 1.0, km)
}

/// ActuatorEffectivenessRotorsTest.cpp, ActuatorEffectivenessRotors.QuadrotorX
#[test]
fn quadrotor_x() {
    let geometry = Geometry::from_rotors(&[
        up(1.0, 1.0, 0.05),
        up(-1.0, -1.0, 0.05),
        up(1.0, -1.0, -0.05),
        up(-1.0, 1.0, -0.05),
    ])
    .unwrap();
    let expected = expected_matrix([
        &[-1.0, 1.0, 1.0, -1.0],
        &[1.0, -1.0, 1.0, -1.0],
        &[0.05, 0.05, -0.05, -0.05],
        &[0.0; 4],
        &[0.0; 4],
        &[-1.0, -1.0, -1.0, -1.0],
    ]);
    assert_matrix_eq(&geometry.effectiveness(), &expected);
}

/// ActuatorEffectivenessRotorsTest.cpp, ActuatorEffectivenessRotors.HexarotorX
#[test]
fn hexarotor_x() {
    let geometry = Geometry::from_rotors(&[
        up(0.0, 0.5, -0.05),
        up(0.0, -0.5, 0.05),
        up(0.43, -0.25, -0.05),
        up(-0.43, 0.25, 0.05),
        up(0.43, 0.25, 0.05),
        up(-0.43, -0.25, -0.05),
    ])
    .unwrap();
    let expected = expected_matrix([
        &[-0.5, 0.5, 0.25, -0.25, -0.25, 0.25],
        &[0.0, 0.0, 0.43, -0.43, 0.43, -0.43],
        &[-0.05, 0.05, -0.05, 0.05, 0.05, -0.05],
        &[0.0; 6],
        &[0.0; 6],
        &[-1.0; 6],
    ]);
    assert_matrix_eq(&geometry.effectiveness(), &expected);
}

/// ActuatorEffectivenessRotorsTest.cpp, ActuatorEffectivenessRotors.Tilt
#[test]
fn tilt() {
    let s = 1.0 / 2.0_f32.sqrt();
    assert_vec_eq(tilted_axis(0.0, 0.0), Vec3::new(0.0, 0.0, -1.0));
    assert_vec_eq(tilted_axis(FRAC_PI_2, 0.0), Vec3::new(1.0, 0.0, 0.0));
    assert_vec_eq(tilted_axis(FRAC_PI_4, 0.0), Vec3::new(s, 0.0, -s));
    assert_vec_eq(tilted_axis(-FRAC_PI_2, 0.0), Vec3::new(-1.0, 0.0, 0.0));
    assert_vec_eq(tilted_axis(0.0, FRAC_PI_2), Vec3::new(0.0, 0.0, -1.0));
    assert_vec_eq(tilted_axis(FRAC_PI_2, FRAC_PI_2), Vec3::new(0.0, 1.0, 0.0));
    assert_vec_eq(
        tilted_axis(-FRAC_PI_2, FRAC_PI_2),
        Vec3::new(0.0, -1.0, 0.0),
    );
}

// ---- own tests ----

#[test]
fn quad_x_preset_is_px4_numbering() {
    // Same matrix as PX4's QuadrotorX test geometry.
    let from_preset = Geometry::quad_x(1.0, 1.0, 1.0, 0.05)
        .unwrap()
        .effectiveness();
    let expected = expected_matrix([
        &[-1.0, 1.0, 1.0, -1.0],
        &[1.0, -1.0, 1.0, -1.0],
        &[0.05, 0.05, -0.05, -0.05],
        &[0.0; 4],
        &[0.0; 4],
        &[-1.0; 4],
    ]);
    assert_matrix_eq(&from_preset, &expected);
    // §5.4: motor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW.
    let g = Geometry::quad_x(0.2, 0.3, 6.5, 0.05).unwrap();
    let r = g.rotors();
    assert_eq!(r[0].position, Vec3::new(0.2, 0.3, 0.0));
    assert_eq!(r[1].position, Vec3::new(-0.2, -0.3, 0.0));
    assert_eq!(r[2].position, Vec3::new(0.2, -0.3, 0.0));
    assert_eq!(r[3].position, Vec3::new(-0.2, 0.3, 0.0));
    let km: Vec<f32> = r.iter().map(|r| r.moment_ratio).collect();
    assert_eq!(km, [0.05, 0.05, -0.05, -0.05]);
}

#[test]
fn hexa_x_preset_matches_px4_hexarotor_test_layout() {
    let g = Geometry::hexa_x(0.5, 1.0, 0.05).unwrap();
    let expected = [
        (0.0, 0.5, -0.05),
        (0.0, -0.5, 0.05),
        (0.433, -0.25, -0.05),
        (-0.433, 0.25, 0.05),
        (0.433, 0.25, 0.05),
        (-0.433, -0.25, -0.05),
    ];
    for (i, (rotor, (x, y, km))) in g.rotors().iter().zip(expected).enumerate() {
        assert!((rotor.position.x - x).abs() < 1e-3, "rotor {i} x");
        assert!((rotor.position.y - y).abs() < 1e-3, "rotor {i} y");
        assert_eq!(rotor.moment_ratio, km, "rotor {i} KM");
    }
}

#[test]
fn quad_plus_reproduces_seed_paper_eq2() {
    // Paper (FLU body): L = k_f l (ω2² − ω4²), M = k_f l (ω3² − ω1²),
    // N = k_m (−ω1² + ω2² − ω3² + ω4²), F = k_f Σω². In FRD: τx = L, τy = −M, τz = −N,
    // Fz = −F, with CT = k_f and KM = k_m / k_f.
    let (l, k_f, k_m) = (0.25, 2.0, 0.1);
    let e = Geometry::quad_plus(l, k_f, k_m / k_f)
        .unwrap()
        .effectiveness();
    let paper_l = [0.0, k_f * l, 0.0, -k_f * l];
    let paper_m = [-k_f * l, 0.0, k_f * l, 0.0];
    let paper_n = [-k_m, k_m, -k_m, k_m];
    for i in 0..4 {
        assert!(
            (e[(0, i)] - paper_l[i]).abs() < 1e-6,
            "roll, rotor {}",
            i + 1
        );
        assert!(
            (e[(1, i)] + paper_m[i]).abs() < 1e-6,
            "pitch, rotor {}",
            i + 1
        );
        assert!(
            (e[(2, i)] + paper_n[i]).abs() < 1e-6,
            "yaw, rotor {}",
            i + 1
        );
        assert!((e[(5, i)] + k_f).abs() < 1e-6, "thrust, rotor {}", i + 1);
    }
}

#[test]
fn x500_preset_uses_the_px4_ca_parameters() {
    let e = Geometry::px4_x500().unwrap().effectiveness();
    let py = [0.22, -0.20, -0.22, 0.20];
    let px = [0.13, -0.13, 0.13, -0.13];
    let km = [0.05, 0.05, -0.05, -0.05];
    for i in 0..4 {
        assert!((e[(0, i)] + 6.5 * py[i]).abs() < 1e-5, "roll {i}");
        assert!((e[(1, i)] - 6.5 * px[i]).abs() < 1e-5, "pitch {i}");
        assert!((e[(2, i)] - 6.5 * km[i]).abs() < 1e-5, "yaw {i}");
        assert!((e[(5, i)] + 6.5).abs() < 1e-5, "thrust {i}");
    }
}

#[test]
fn axis_is_normalized_and_tilted_rotors_produce_lateral_force() {
    let mut rotor = up(1.0, 0.0, 0.0);
    rotor.axis = Vec3::new(0.0, 0.0, -3.0);
    let e1 = Geometry::from_rotors(&[rotor]).unwrap().effectiveness();
    rotor.axis = Vec3::new(0.0, 0.0, -1.0);
    let e2 = Geometry::from_rotors(&[rotor]).unwrap().effectiveness();
    assert_matrix_eq(&e1, &e2);

    // A forward-tilted rotor at the origin: force (CT sin, 0, −CT cos), moment −CT·KM·a.
    let mut tilted = RotorGeometry::new(Vec3::zeros(), 2.0, 0.1);
    tilted.axis = tilted_axis(FRAC_PI_4, 0.0);
    let e = Geometry::from_rotors(&[tilted]).unwrap().effectiveness();
    let s = FRAC_PI_4.sin();
    assert!((e[(3, 0)] - 2.0 * s).abs() < 1e-6);
    assert!((e[(5, 0)] + 2.0 * s).abs() < 1e-6);
    assert!((e[(0, 0)] + 0.2 * s).abs() < 1e-6);
    assert!((e[(2, 0)] - 0.2 * s).abs() < 1e-6);
}

#[test]
fn zero_axis_and_zero_ct_rotors_keep_an_empty_column() {
    let mut no_axis = up(1.0, 1.0, 0.05);
    no_axis.axis = Vec3::zeros();
    let mut no_thrust = up(-1.0, 1.0, 0.05);
    no_thrust.thrust_coef = 0.5 * FLT_EPSILON;
    let g = Geometry::from_rotors(&[up(1.0, -1.0, 0.05), no_axis, no_thrust]).unwrap();
    let e = g.effectiveness();
    assert_eq!(g.rotors().len(), 3);
    assert!(e.column(0).iter().any(|&v| v != 0.0));
    assert!(e.column(1).iter().all(|&v| v == 0.0));
    assert!(e.column(2).iter().all(|&v| v == 0.0));
}

#[test]
fn unused_columns_are_zero() {
    let e = Geometry::hexa_x(1.0, 6.5, 0.05).unwrap().effectiveness();
    for i in 6..MAX_ROTORS {
        assert!(e.column(i).iter().all(|&v| v == 0.0), "column {i}");
    }
}

#[test]
fn sixteen_rotors_are_accepted() {
    let rotors: Vec<RotorGeometry> = (0..MAX_ROTORS)
        .map(|i| {
            let (s, c) = (i as f32 * 0.4).sin_cos();
            up(c, s, if i % 2 == 0 { 0.05 } else { -0.05 })
        })
        .collect();
    let g = Geometry::from_rotors(&rotors).unwrap();
    assert_eq!(g.rotors().len(), MAX_ROTORS);
}

#[test]
fn error_no_rotors() {
    let err = Geometry::from_rotors(&[]).unwrap_err();
    assert_eq!(err, GeometryError::NoRotors);
    assert_eq!(err.to_string(), "geometry has no rotors");
}

#[test]
fn error_too_many_rotors() {
    let rotors = [RotorGeometry::default(); MAX_ROTORS + 1];
    let err = Geometry::from_rotors(&rotors).unwrap_err();
    assert_eq!(err, GeometryError::TooManyRotors { count: 17 });
    assert_eq!(
        err.to_string(),
        "geometry has 17 rotors, at most 16 are supported"
    );
}

#[test]
fn error_non_finite_names_rotor_and_field() {
    type Setter = fn(&mut RotorGeometry, f32);
    let cases: [(Setter, RotorField, &str); 8] = [
        (|r, v| r.position.x = v, RotorField::PositionX, "PX"),
        (|r, v| r.position.y = v, RotorField::PositionY, "PY"),
        (|r, v| r.position.z = v, RotorField::PositionZ, "PZ"),
        (|r, v| r.axis.x = v, RotorField::AxisX, "AX"),
        (|r, v| r.axis.y = v, RotorField::AxisY, "AY"),
        (|r, v| r.axis.z = v, RotorField::AxisZ, "AZ"),
        (|r, v| r.thrust_coef = v, RotorField::ThrustCoef, "CT"),
        (|r, v| r.moment_ratio = v, RotorField::MomentRatio, "KM"),
    ];
    for (set, field, suffix) in cases {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut rotors = [RotorGeometry::default(); 4];
            set(&mut rotors[2], bad);
            let err = Geometry::from_rotors(&rotors).unwrap_err();
            assert_eq!(err, GeometryError::NonFinite { rotor: 2, field });
            assert_eq!(err.to_string(), format!("rotor 2: {suffix} is not finite"));
        }
    }
    // The preset constructors validate too.
    assert_eq!(
        Geometry::quad_x(1.0, 1.0, f32::NAN, 0.05).unwrap_err(),
        GeometryError::NonFinite {
            rotor: 0,
            field: RotorField::ThrustCoef
        }
    );
    assert_eq!(
        Geometry::quad_plus(1.0, 6.5, f32::INFINITY).unwrap_err(),
        GeometryError::NonFinite {
            rotor: 0,
            field: RotorField::MomentRatio
        }
    );
    assert!(Geometry::hexa_x(f32::NAN, 6.5, 0.05).is_err());
}

#[test]
fn error_is_a_copy_std_error() {
    fn assert_traits<T: Copy + std::error::Error + Send + Sync + 'static>() {}
    assert_traits::<GeometryError>();
    let boxed: Box<dyn std::error::Error> = Box::new(GeometryError::Singular {
        axis: ControlAxis::Yaw,
    });
    assert_eq!(
        boxed.to_string(),
        "effectiveness matrix is singular: yaw torque is not controllable"
    );
}
