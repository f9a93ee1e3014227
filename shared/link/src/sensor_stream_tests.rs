//! The board decoders: units and scaling per autopilot, `fields_updated`, times that go
//! back, bad values, and random bytes and fields.

#![allow(
    clippy::unwrap_used,
    clippy::panic,
    clippy::float_cmp,
    reason = "a test fails by panicking; the compared values are exact conversions of exact inputs"
)]

use super::*;
use crate::hil::pressure_hpa;
use mavlink::dialects::common::TIMESYNC_DATA;
use rtflight_laws::model::{GpsSample, ImuSet};

fn highres(time_usec: u64, fields: HighresImuUpdatedFlags) -> HIGHRES_IMU_DATA {
    HIGHRES_IMU_DATA {
        time_usec,
        xacc: 0.1,
        yacc: -0.2,
        zacc: -9.8,
        xgyro: 0.01,
        ygyro: 0.02,
        zgyro: -0.03,
        xmag: 0.2,
        ymag: 0.0,
        zmag: 0.4,
        abs_pressure: 950.0,
        diff_pressure: 0.0,
        pressure_alt: 0.0,
        temperature: 20.0,
        fields_updated: fields,
        id: 0,
    }
}

const IMU: HighresImuUpdatedFlags = HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XACC
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_YACC)
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ZACC)
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XGYRO)
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_YGYRO)
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ZGYRO);
const MAG: HighresImuUpdatedFlags = HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XMAG
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_YMAG)
    .union(HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ZMAG);
const BARO: HighresImuUpdatedFlags = HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ABS_PRESSURE;

fn accept(d: &mut SensorStreamDecoder, m: MavMessage) -> Result<BoardSample, Rejected> {
    d.accept(&m).map(|s| s.unwrap())
}

#[test]
fn px4_highres_imu_is_si_and_only_the_updated_sensors_are_new() {
    let mut d = SensorStreamDecoder::new();
    let s = accept(&mut d, MavMessage::HIGHRES_IMU(highres(1_000, IMU))).unwrap();
    assert_eq!(s.time_ns, 1_000_000);
    let imu = s.imu.unwrap();
    assert_eq!(imu.accel, Vec3::new(0.1, -0.2, -9.8));
    assert_eq!(imu.gyro, Vec3::new(0.01, 0.02, -0.03));
    assert_eq!((s.mag, s.baro), (None, None), "not flagged: not new");
    let s = accept(
        &mut d,
        MavMessage::HIGHRES_IMU(highres(2_000, IMU | MAG | BARO)),
    )
    .unwrap();
    assert_eq!(s.mag.unwrap().field, Vec3::new(0.2, 0.0, 0.4));
    let alt = s.baro.unwrap().altitude;
    assert!((f64::from(alt) - crate::hil::pressure_altitude_m(950.0)).abs() < 1e-3);
    assert!((pressure_hpa(f64::from(alt)) - 950.0).abs() < 1e-3);
    // Only some of the IMU's fields: not a sample.
    let partial = HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XACC;
    assert_eq!(
        accept(&mut d, MavMessage::HIGHRES_IMU(highres(3_000, partial))),
        Err(Rejected::NothingNew)
    );
}

#[test]
fn ardupilot_scaled_and_raw_imu_are_milli_units_and_scaled_pressure_is_hpa() {
    let mut d = SensorStreamDecoder::new();
    let m = SCALED_IMU_DATA {
        time_boot_ms: 1_500,
        xacc: 0,
        yacc: 1000,
        zacc: -1000,
        xgyro: 500,
        ygyro: -250,
        zgyro: 0,
        xmag: 200,
        ymag: -100,
        zmag: 450,
        temperature: 0,
    };
    let s = accept(&mut d, MavMessage::SCALED_IMU(m)).unwrap();
    assert_eq!(s.time_ns, 1_500_000_000);
    let imu = s.imu.unwrap();
    assert!((imu.accel - Vec3::new(0.0, 9.80665, -9.80665)).norm() < 1e-5);
    assert!((imu.gyro - Vec3::new(0.5, -0.25, 0.0)).norm() < 1e-6);
    assert!((s.mag.unwrap().field - Vec3::new(0.2, -0.1, 0.45)).norm() < 1e-6);
    // RAW_IMU: ArduPilot's same units, microsecond time; no compass: no magnetometer.
    let raw = RAW_IMU_DATA {
        time_usec: 1_600_000,
        xacc: 0,
        yacc: 0,
        zacc: -1000,
        xgyro: 0,
        ygyro: 0,
        zgyro: 0,
        xmag: 0,
        ymag: 0,
        zmag: 0,
        id: 0,
        temperature: 0,
    };
    let s = accept(&mut d, MavMessage::RAW_IMU(raw.clone())).unwrap();
    assert_eq!(s.time_ns, 1_600_000_000);
    assert_eq!(s.mag, None);
    // A clipped field (the 16-bit range's end: beyond 32.767 g or rad/s) is not a reading.
    for (xacc, xgyro) in [(i16::MAX, 0), (0, i16::MIN)] {
        let clipped = RAW_IMU_DATA {
            time_usec: 1_700_000,
            xacc,
            xgyro,
            ..raw.clone()
        };
        assert_eq!(
            d.accept(&MavMessage::RAW_IMU(clipped)),
            Err(Rejected::Saturated("RAW_IMU"))
        );
    }
    let p = SCALED_PRESSURE_DATA {
        time_boot_ms: 1_500,
        press_abs: 1013.25,
        press_diff: 0.0,
        temperature: 2000,
        temperature_press_diff: 0,
    };
    let s = accept(&mut d, MavMessage::SCALED_PRESSURE(p)).unwrap();
    assert!(s.baro.unwrap().altitude.abs() < 0.01, "ISA sea level");
}

fn gps(time_usec: u64, alt_mm: i32) -> GPS_RAW_INT_DATA {
    GPS_RAW_INT_DATA {
        time_usec,
        lat: 473_977_418,
        lon: 85_455_939,
        alt: alt_mm,
        eph: 80,
        epv: 120,
        vel: 500,
        cog: 9000,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 12,
        alt_ellipsoid: 0,
        h_acc: 700,
        v_acc: 1200,
        vel_acc: 150,
        hdg_acc: 0,
        yaw: 0,
    }
}

#[test]
fn gps_raw_int_gives_position_horizontal_velocity_accuracy_and_no_vertical_speed() {
    let mut d = SensorStreamDecoder::new();
    let s = accept(&mut d, MavMessage::GPS_RAW_INT(gps(1_000_000, 488_000))).unwrap();
    let f = s.gps.unwrap();
    assert!((f.sample.lat - 47.397_741_8).abs() < 1e-9);
    assert!((f.sample.lon - 8.545_593_9).abs() < 1e-9);
    assert_eq!(f.sample.alt, 488.0);
    // 5 m/s at a course of 90°: east; GPS_RAW_INT has no vertical speed: unknown.
    let v = f.sample.vel_ned;
    assert!((Vec3::new(v.x, v.y, 0.0) - Vec3::new(0.0, 5.0, 0.0)).norm() < 1e-5);
    assert!(v.z.is_nan());
    assert_eq!(
        (f.sample.eph, f.sample.epv, f.sample.s_variance),
        (0.7, 1.2, 0.15)
    );
    assert!(f.sample.fix_3d);
    assert_eq!((f.fix_type, f.satellites), (3, 12));
    // No accuracy from the receiver: trusted too little to arm on.
    let mut none = gps(50_000_000, 0);
    (none.h_acc, none.v_acc, none.vel_acc) = (0, 0, 0);
    let f = accept(&mut d, MavMessage::GPS_RAW_INT(none))
        .unwrap()
        .gps
        .unwrap();
    assert_eq!(f.sample.eph, UNKNOWN_ACCURACY_M);
    let mut no_fix = gps(60_000_000, 0);
    no_fix.fix_type = GpsFixType::GPS_FIX_TYPE_2D_FIX;
    assert!(
        !accept(&mut d, MavMessage::GPS_RAW_INT(no_fix))
            .unwrap()
            .gps
            .unwrap()
            .sample
            .fix_3d
    );
}

#[test]
fn bad_values_and_times_that_go_back_are_rejected_naming_the_field() {
    let mut d = SensorStreamDecoder::new();
    let mut m = highres(1_000, IMU);
    m.yacc = f32::NAN;
    assert_eq!(
        accept(&mut d, MavMessage::HIGHRES_IMU(m)),
        Err(Rejected::NonFinite("HIGHRES_IMU acceleration"))
    );
    let mut m = highres(1_000, IMU);
    m.zgyro = 1.0e6;
    assert_eq!(
        accept(&mut d, MavMessage::HIGHRES_IMU(m)),
        Err(Rejected::OutOfRange("HIGHRES_IMU angular rate"))
    );
    let mut m = highres(1_000, BARO);
    m.abs_pressure = 5.0;
    assert_eq!(
        accept(&mut d, MavMessage::HIGHRES_IMU(m)),
        Err(Rejected::OutOfRange("HIGHRES_IMU abs_pressure"))
    );
    accept(&mut d, MavMessage::HIGHRES_IMU(highres(5_000, IMU))).unwrap();
    // The same time again, then an earlier one (a board that rebooted): not new samples.
    for t in [5_000, 10] {
        assert_eq!(
            accept(&mut d, MavMessage::HIGHRES_IMU(highres(t, IMU))),
            Err(Rejected::TimeWentBack("HIGHRES_IMU"))
        );
    }
    d.restart();
    assert!(accept(&mut d, MavMessage::HIGHRES_IMU(highres(10, IMU))).is_ok());
    let mut g = gps(1, 0);
    g.vel = u16::MAX;
    assert_eq!(
        accept(&mut d, MavMessage::GPS_RAW_INT(g)),
        Err(Rejected::UnknownSpeed)
    );
    let mut g = gps(1, 0);
    g.lat = 950_000_000;
    assert_eq!(
        accept(&mut d, MavMessage::GPS_RAW_INT(g)),
        Err(Rejected::OutOfRange("GPS_RAW_INT position"))
    );
    // Not a sensor message: nothing, and no error.
    let other = MavMessage::TIMESYNC(TIMESYNC_DATA::default());
    assert_eq!(d.accept(&other), Ok(None));
}

/// xorshift64: a fixed sequence of random words.
fn random(seed: &mut u64) -> u64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    *seed
}

#[test]
fn random_field_values_never_panic_and_every_sample_is_finite() {
    let mut d = SensorStreamDecoder::new();
    let mut seed = 0x1234_5678_9abc_def1u64;
    let f = |s: &mut u64| f32::from_bits(random(s) as u32);
    let i = |s: &mut u64| random(s) as i16;
    for n in 0..30_000 {
        let message = match n % 5 {
            0 => MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: random(&mut seed),
                xacc: f(&mut seed),
                yacc: f(&mut seed),
                zacc: f(&mut seed),
                xgyro: f(&mut seed),
                ygyro: f(&mut seed),
                zgyro: f(&mut seed),
                xmag: f(&mut seed),
                ymag: f(&mut seed),
                zmag: f(&mut seed),
                abs_pressure: f(&mut seed),
                diff_pressure: f(&mut seed),
                pressure_alt: f(&mut seed),
                temperature: f(&mut seed),
                fields_updated: HighresImuUpdatedFlags::from_bits_truncate(random(&mut seed) as u16),
                id: 0,
            }),
            1 => MavMessage::SCALED_IMU(SCALED_IMU_DATA {
                time_boot_ms: random(&mut seed) as u32,
                xacc: i(&mut seed),
                yacc: i(&mut seed),
                zacc: i(&mut seed),
                xgyro: i(&mut seed),
                ygyro: i(&mut seed),
                zgyro: i(&mut seed),
                xmag: i(&mut seed),
                ymag: i(&mut seed),
                zmag: i(&mut seed),
                temperature: 0,
            }),
            2 => MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
                time_boot_ms: random(&mut seed) as u32,
                press_abs: f(&mut seed),
                press_diff: 0.0,
                temperature: 0,
                temperature_press_diff: 0,
            }),
            _ => {
                let mut g = gps(random(&mut seed), random(&mut seed) as i32);
                g.lat = random(&mut seed) as i32;
                g.lon = random(&mut seed) as i32;
                g.vel = random(&mut seed) as u16;
                g.cog = random(&mut seed) as u16;
                g.h_acc = random(&mut seed) as u32;
                MavMessage::GPS_RAW_INT(g)
            }
        };
        if let Ok(Some(s)) = d.accept(&message) {
            let finite = |v: Vec3| v.iter().all(|x| x.is_finite());
            assert!(s.imu.is_none_or(|m| finite(m.accel) && finite(m.gyro)));
            assert!(s.mag.is_none_or(|m| finite(m.field)));
            assert!(s.baro.is_none_or(|b| b.altitude.is_finite()));
            assert!(s.gps.is_none_or(|g| {
                let v = g.sample.vel_ned;
                v.x.is_finite() && v.y.is_finite() && v.z.is_nan() && g.sample.alt.is_finite()
            }));
        }
    }
}

#[test]
fn random_bytes_through_the_mavlink_parser_never_panic_the_decoder() {
    use mavlink::MavlinkReader;
    let mut seed = 0x0bad_f00d_dead_beefu64;
    let mut d = SensorStreamDecoder::new();
    for _ in 0..200 {
        let mut bytes: Vec<u8> = (0..2048).map(|_| random(&mut seed) as u8).collect();
        // Sprinkle frame starts so that the parser tries many frames.
        for k in (0..bytes.len()).step_by(37) {
            bytes[k] = 0xFD;
        }
        let mut reader = MavlinkReader::new(bytes.as_slice());
        for _ in 0..200 {
            match reader.read_any_message::<MavMessage>() {
                Ok((_, m)) => {
                    let _ = d.accept(&m);
                }
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(_) => {}
            }
        }
    }
}

#[test]
fn what_a_stand_in_board_streams_decodes_back_to_its_samples() {
    use rtflight_laws::model::{BaroSample, MagSample, SensorReadings};
    let readings = SensorReadings {
        imu: ImuSet::single(ImuSample {
            gyro: Vec3::new(0.1, -0.2, 0.3),
            accel: Vec3::new(0.5, -0.4, -9.7),
        }),
        baro: Some(BaroSample { altitude: 488.2 }),
        mag: Some(MagSample {
            field: Vec3::new(0.21, 0.01, 0.42),
        }),
        gps: None,
    };
    // PX4: f32 in SI crosses unchanged; the barometer through hPa and back.
    let mut d = SensorStreamDecoder::new();
    let s = accept(&mut d, encode::highres_imu(1_000, &readings)).unwrap();
    assert_eq!(s.imu, Some(readings.imu.primary()));
    assert_eq!(s.mag, readings.mag);
    assert!((s.baro.unwrap().altitude - 488.2).abs() < 0.05);
    // ArduPilot: milli-units, so within half a unit of the last digit.
    let s = accept(&mut d, encode::scaled_imu(2, &readings, [0.21, 0.01, 0.42])).unwrap();
    let imu = s.imu.unwrap();
    assert!((imu.accel - readings.imu.primary().accel).norm() < 0.01);
    assert!((imu.gyro - readings.imu.primary().gyro).norm() < 0.001);
    assert!((s.mag.unwrap().field - Vec3::new(0.21, 0.01, 0.42)).norm() < 0.001);
    let s = accept(&mut d, encode::scaled_pressure(2, 488.2)).unwrap();
    assert!((s.baro.unwrap().altitude - 488.2).abs() < 0.05);
    // GPS: 1e-7°, mm and cm/s; the accuracies in mm.
    let fix = GpsSample {
        lat: 47.397_741_8,
        lon: 8.545_593_9,
        alt: 488.25,
        vel_ned: Vec3::new(3.0, 4.0, 0.0),
        eph: 0.3,
        epv: 0.4,
        s_variance: 0.05,
        fix_3d: true,
    };
    let g = accept(&mut d, encode::gps_raw_int(3_000_000, &fix))
        .unwrap()
        .gps
        .unwrap();
    assert!((g.sample.lat - fix.lat).abs() < 1e-7 && (g.sample.lon - fix.lon).abs() < 1e-7);
    assert_eq!(g.sample.alt, 488.25);
    let v = g.sample.vel_ned;
    assert!((Vec3::new(v.x, v.y, 0.0) - Vec3::new(3.0, 4.0, 0.0)).norm() < 0.01);
    assert!(v.z.is_nan(), "GPS_RAW_INT has no vertical speed");
    assert_eq!(
        (g.sample.eph, g.sample.epv, g.sample.s_variance),
        (0.3, 0.4, 0.05)
    );
    assert_eq!((g.fix_type, g.satellites), (3, encode::SATELLITES));
}
