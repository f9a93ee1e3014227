//! Rotations against PX4's definitions, the corrections, and the at-rest judge.

#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    reason = "a test fails by panicking: an unwrap is its assertion; values copied unchanged compare exactly"
)]

use super::*;

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).norm() < 1e-5
}

#[test]
fn every_px4_rotation_is_proper_and_the_named_ones_turn_the_axes_as_px4_says() {
    for i in 0..41 {
        let r = Rotation::from_px4(i).unwrap().0;
        assert!((r * r.transpose() - Mat3::identity()).norm() < 1e-5, "{i}");
        assert!((r.determinant() - 1.0).abs() < 1e-5, "{i}");
    }
    assert!(Rotation::from_px4(41).is_none());
    let x = Vec3::new(1.0, 0.0, 0.0);
    let v = Vec3::new(1.0, 2.0, 3.0);
    assert_eq!(Rotation::from_px4(0).unwrap().0, Mat3::identity());
    // ROTATION_YAW_90: the sensor's x is the body's y.
    assert!(close(
        Rotation::from_px4(2).unwrap().0 * x,
        Vec3::new(0.0, 1.0, 0.0)
    ));
    // ROTATION_YAW_180, ROTATION_ROLL_180, ROTATION_PITCH_180.
    assert!(close(
        Rotation::from_px4(4).unwrap().0 * v,
        Vec3::new(-1.0, -2.0, 3.0)
    ));
    assert!(close(
        Rotation::from_px4(8).unwrap().0 * v,
        Vec3::new(1.0, -2.0, -3.0)
    ));
    assert!(close(
        Rotation::from_px4(12).unwrap().0 * v,
        Vec3::new(-1.0, 2.0, -3.0)
    ));
    // ROTATION_ROLL_90: y → z.
    assert!(close(
        Rotation::from_px4(16).unwrap().0 * Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0)
    ));
    // ROTATION_PITCH_90: z → −x... x → −z.
    assert!(close(
        Rotation::from_px4(24).unwrap().0 * x,
        Vec3::new(0.0, 0.0, -1.0)
    ));
}

#[test]
fn the_board_offsets_come_after_the_board_rotation() {
    let yaw_90_then_5 = Rotation::board(2, 0.0, 0.0, 5.0).unwrap().0;
    let yaw_95 = dcm_from_euler(0.0, 0.0, 95f32.to_radians());
    assert!((yaw_90_then_5 - yaw_95).norm() < 1e-5);
    assert_eq!(
        Rotation::board(0, 0.0, 0.0, 0.0).unwrap().0,
        Mat3::identity()
    );
    assert!(Rotation::board(99, 0.0, 0.0, 0.0).is_none());
}

#[test]
fn the_corrections_take_offsets_out_then_scale_then_rotate() {
    let c = SensorCalibration {
        rotation: Rotation::from_px4(4).unwrap().0,
        gyro_offset: Vec3::new(0.01, -0.02, 0.03),
        accel_offset: Vec3::new(0.1, 0.2, -0.3),
        accel_scale: Vec3::new(1.0, 0.5, 2.0),
        mag_offset: Vec3::new(0.05, 0.0, 0.0),
        mag_soft_iron: SensorCalibration::soft_iron(Vec3::new(2.0, 1.0, 1.0), 0.5, 0.0, 0.0),
    };
    let out = c.imu(&ImuSample {
        gyro: Vec3::new(0.11, -0.02, 0.03),
        accel: Vec3::new(1.1, 2.2, -9.3),
    });
    assert!(close(out.gyro, Vec3::new(-0.1, 0.0, 0.0)));
    assert!(close(out.accel, Vec3::new(-1.0, -1.0, -18.0)));
    let m = c.mag(&MagSample {
        field: Vec3::new(0.25, 0.1, 0.4),
    });
    // S·(0.2, 0.1, 0.4) = (0.45, 0.2, 0.4); yaw 180 → (−0.45, −0.2, 0.4).
    assert!(close(m.field, Vec3::new(-0.45, -0.2, 0.4)));
    let identity = SensorCalibration::default();
    let raw = ImuSample {
        gyro: Vec3::new(1.0, 2.0, 3.0),
        accel: Vec3::new(4.0, 5.0, 6.0),
    };
    assert_eq!(identity.imu(&raw), raw);
}

#[test]
fn removing_the_residual_at_rest_zeroes_the_corrected_gyro_in_any_rotation() {
    let c = SensorCalibration {
        rotation: Rotation::from_px4(17).unwrap().0,
        gyro_offset: Vec3::new(0.01, 0.0, 0.0),
        ..SensorCalibration::default()
    };
    let true_bias = Vec3::new(0.03, -0.02, 0.015);
    let raw = ImuSample {
        gyro: true_bias,
        accel: Vec3::new(0.0, 0.0, -9.81),
    };
    let residual = c.imu(&raw).gyro;
    assert!(residual.norm() > 0.01);
    let fixed = c.with_gyro_residual_removed(residual);
    assert!(fixed.imu(&raw).gyro.norm() < 1e-6);
    assert!(close(fixed.gyro_offset, true_bias));
}

fn feed(a: &mut AtRest, from_s: u64, seconds: u64, sample: impl Fn(u64) -> ImuSample) {
    for k in from_s * 800..(from_s + seconds) * 800 {
        let t = k * 1_250_000;
        a.imu(&sample(k), t);
    }
}

#[test]
fn a_vehicle_at_rest_passes_and_a_shaken_one_is_not_still() {
    let level = |k: u64| ImuSample {
        gyro: Vec3::new(0.002, -0.001, 0.0) * ((k % 7) as f32 - 3.0),
        accel: Vec3::new(0.0, 0.0, -9.81 + 0.01 * ((k % 5) as f32 - 2.0)),
    };
    let mut a = AtRest::new(AtRestLimits::default());
    assert!(
        a.failing().is_none(),
        "nothing judged before the first window"
    );
    feed(&mut a, 0, 3, level);
    assert!(a.failing().is_none(), "{:?}", a.failing());
    assert!(a.still_windows() >= 2);
    let shaken = |k: u64| ImuSample {
        gyro: Vec3::new(0.5 * ((k as f32) * 0.05).sin(), 0.0, 0.0),
        accel: Vec3::new(0.0, 2.0 * ((k as f32) * 0.05).sin(), -9.81),
    };
    feed(&mut a, 3, 2, shaken);
    let (check, s, _) = a.failing().unwrap();
    assert_eq!(check, ArmingCheck::NotStill);
    assert!(s.gyro_std > 0.05);
    assert_eq!(a.still_windows(), 0);
}

#[test]
fn an_accelerometer_that_reads_no_gravity_or_a_field_off_the_earths_is_implausible() {
    let mut a = AtRest::new(AtRestLimits::default());
    feed(&mut a, 0, 2, |_| ImuSample {
        gyro: Vec3::zeros(),
        accel: Vec3::new(0.0, 0.0, -2.0),
    });
    let (check, _, why) = a.failing().unwrap();
    assert_eq!(check, ArmingCheck::SensorImplausible);
    assert!(why.contains("accelerometer"), "{why}");
    let mut a = AtRest::new(AtRestLimits::default());
    feed(&mut a, 0, 2, |_| ImuSample {
        gyro: Vec3::zeros(),
        accel: Vec3::new(0.0, 0.0, -9.81),
    });
    a.mag(&MagSample {
        field: Vec3::new(0.2, 0.0, 0.4),
    });
    assert!(a.failing().is_none());
    a.mag(&MagSample {
        field: Vec3::new(0.02, 0.0, 0.04),
    });
    let (check, _, why) = a.failing().unwrap();
    assert_eq!(check, ArmingCheck::SensorImplausible);
    assert!(why.contains("magnetic"), "{why}");
    // Non-finite samples are not counted.
    a.mag(&MagSample {
        field: Vec3::new(f32::NAN, 0.0, 0.0),
    });
    assert!((a.mag_strength().unwrap() - 0.02f32.hypot(0.04)).abs() < 1e-6);
    a.restart();
    assert!(a.failing().is_none());
}

#[test]
fn the_gyro_calibration_finds_the_offset_at_rest_and_refuses_a_vehicle_that_moves() {
    let bias = Vec3::new(0.02, -0.01, 0.005);
    let mut c = GyroCalibrator::new(AtRestLimits::default(), 2_000_000_000);
    let mut result = None;
    for k in 0..4000u64 {
        let noise = 0.001 * ((k % 7) as f32 - 3.0);
        let raw = ImuSample {
            gyro: bias + Vec3::new(noise, -noise, noise),
            accel: Vec3::new(0.0, 0.0, -9.81),
        };
        if let Some(o) = c.accept(&raw, k * 1_250_000).unwrap() {
            result = Some(o);
            break;
        }
    }
    let o = result.unwrap();
    assert!((o - bias).norm() < 2e-4, "{o:?}");
    let mut c = GyroCalibrator::new(AtRestLimits::default(), 2_000_000_000);
    let refused = (0..4000u64).find_map(|k| {
        let raw = ImuSample {
            gyro: Vec3::new(0.4 * (k as f32 * 0.02).sin(), 0.0, 0.0),
            accel: Vec3::new(0.0, 0.0, -9.81),
        };
        c.accept(&raw, k * 1_250_000).err()
    });
    let e = refused.unwrap();
    assert!(e.to_string().contains("the vehicle moved"), "{e}");
}

#[test]
fn the_accelerometer_calibration_recovers_offsets_and_scales_from_six_sides() {
    let g = 9.806_65f32;
    let (offset, scale) = (Vec3::new(0.1, -0.2, 0.3), Vec3::new(1.02, 0.98, 1.01));
    // What a sensor with that error reads (corrected = (raw − offset)∘scale).
    let raw_of = |truth: Vec3| truth.component_div(&scale) + offset;
    let sides = [
        Vec3::new(0.0, 0.0, -g),
        Vec3::new(0.0, 0.0, g),
        Vec3::new(0.0, -g, 0.0),
        Vec3::new(0.0, g, 0.0),
        Vec3::new(-g, 0.0, 0.0),
        Vec3::new(g, 0.0, 0.0),
    ];
    let mut c = AccelCalibrator::new(AtRestLimits::default(), g);
    let mut t = 0u64;
    let mut order = Vec::new();
    for (i, truth) in sides.iter().enumerate() {
        assert_eq!(c.side_of(*truth), Some(i));
        for _ in 0..3 * 800 {
            t += 1_250_000;
            let raw = ImuSample {
                gyro: Vec3::zeros(),
                accel: raw_of(*truth),
            };
            if let Some(side) = c.accept(&raw, t) {
                order.push(side);
            }
        }
    }
    assert_eq!(order, vec![0, 1, 2, 3, 4, 5]);
    let (o, s) = c.result().unwrap();
    assert!((o - offset).norm() < 1e-4, "{o:?}");
    assert!((s - scale).norm() < 1e-4, "{s:?}");
    // A reading between sides is none of them.
    assert_eq!(c.side_of(Vec3::new(0.0, -g * 0.7, -g * 0.7)), None);
    let mut partial = AccelCalibrator::new(AtRestLimits::default(), g);
    partial.sides[0] = Some(sides[0]);
    assert!(partial.result().is_none());
    assert_eq!(
        partial.measured(),
        [true, false, false, false, false, false]
    );
}
