//! The stack's samples as PX4's simulator messages and back (PX4 `SimulatorMavlink.cpp`,
//! mavlink-reference.md §2.1): HIL_SENSOR (IMU, magnetometer and barometer, each flagged in
//! `fields_updated` when it is new), HIL_GPS, HIL_STATE_QUATERNION (ground truth), and
//! HIL_ACTUATOR_CONTROLS built from and read back into pulse widths.
//!
//! What the wire keeps: the IMU, magnetometer and barometer readings are `f32` on both sides
//! and cross unchanged; GPS (1e-7°, mm, cm/s) and ground truth (1e-7°, mm, cm/s, mG) are
//! rounded to the message's units.

use crate::messages::{HIL_CHANNELS, hil_actuator_controls};
use mavlink::dialects::common::{
    GpsFixType, HIL_GPS_DATA, HIL_SENSOR_DATA, HIL_STATE_QUATERNION_DATA, HilActuatorControlsFlags,
    HilSensorUpdatedFlags, MavMessage, MavModeFlag,
};
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::geo::MapProjection;
use rtflight_laws::math::{Quatd, Vec3, Vec3d};
use rtflight_laws::model::{
    BaroSample, GpsSample, ImuSample, ImuSet, MAX_ROTORS, MagSample, SensorReadings,
};
use rtflight_laws::stages::{ActuatorOutputs, GroundTruth};

const G: f64 = 9.80665;
/// ISA sea-level pressure [hPa] and the barometric formula's constants (PX4 `SimulatorMavlink`).
const P0_HPA: f64 = 1013.25;
const T0_K: f64 = 288.15;
const LAPSE_K_PER_M: f64 = 0.0065;
const BARO_EXPONENT: f64 = 5.2558;
/// HIL_GPS carries no speed accuracy; this is what the bridge assumes [m/s].
pub const ASSUMED_SPEED_ACCURACY_M_S: f32 = 0.3;
/// HIL_SENSOR's temperature when the simulator models none [°C].
const TEMPERATURE_C: f32 = 15.0;

/// Where the local NED frame of the ground truth sits on the globe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    projection: MapProjection,
    alt_m: f64,
}

impl Home {
    /// Home at (`lat_deg`, `lon_deg`, `alt_m` above mean sea level).
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self {
            projection: MapProjection::new(lat_deg, lon_deg),
            alt_m,
        }
    }
}

fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

fn clamp_i16(v: f64) -> i16 {
    v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn clamp_u16(v: f64) -> u16 {
    v.round().clamp(0.0, f64::from(u16::MAX - 1)) as u16
}

/// Pressure [hPa] at pressure altitude `alt_m` (ISA troposphere).
pub fn pressure_hpa(alt_m: f64) -> f64 {
    P0_HPA * (1.0 - LAPSE_K_PER_M * alt_m / T0_K).powf(BARO_EXPONENT)
}

/// Pressure altitude [m] of `p_hpa` (the inverse of [`pressure_hpa`]).
pub fn pressure_altitude_m(p_hpa: f64) -> f64 {
    T0_K / LAPSE_K_PER_M * (1.0 - (p_hpa / P0_HPA).powf(1.0 / BARO_EXPONENT))
}

const IMU_FIELDS: HilSensorUpdatedFlags = HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XACC
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YACC)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZACC)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XGYRO)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YGYRO)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZGYRO);
const MAG_FIELDS: HilSensorUpdatedFlags = HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_XMAG
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_YMAG)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ZMAG);
const BARO_FIELDS: HilSensorUpdatedFlags = HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ABS_PRESSURE
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_PRESSURE_ALT)
    .union(HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_TEMPERATURE);

/// HIL_SENSOR of one step: the IMU always, the magnetometer and barometer when `readings`
/// has them (each flagged in `fields_updated`; fields not updated are 0).
pub fn hil_sensor(time_usec: u64, readings: &SensorReadings) -> MavMessage {
    let mut fields = IMU_FIELDS;
    let (mut xmag, mut ymag, mut zmag) = (0.0, 0.0, 0.0);
    if let Some(m) = &readings.mag {
        fields |= MAG_FIELDS;
        (xmag, ymag, zmag) = (m.field.x, m.field.y, m.field.z);
    }
    let (mut abs_pressure, mut pressure_alt, mut temperature) = (0.0, 0.0, 0.0);
    if let Some(b) = &readings.baro {
        fields |= BARO_FIELDS;
        pressure_alt = b.altitude;
        abs_pressure = pressure_hpa(f64::from(b.altitude)) as f32;
        temperature = TEMPERATURE_C;
    }
    let imu = &readings.imu.primary();
    MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
        time_usec,
        xacc: imu.accel.x,
        yacc: imu.accel.y,
        zacc: imu.accel.z,
        xgyro: imu.gyro.x,
        ygyro: imu.gyro.y,
        zgyro: imu.gyro.z,
        xmag,
        ymag,
        zmag,
        abs_pressure,
        diff_pressure: 0.0,
        pressure_alt,
        temperature,
        fields_updated: fields,
        id: 0,
    })
}

/// HIL_GPS of a fix.
pub fn hil_gps(time_usec: u64, gps: &GpsSample) -> MavMessage {
    let v = gps.vel_ned;
    let ground = f64::from(v.x.hypot(v.y));
    let cog = if ground > 0.1 {
        let deg = f64::from(v.y.atan2(v.x)).to_degrees().rem_euclid(360.0);
        clamp_u16(deg * 100.0).min(35999)
    } else {
        u16::MAX
    };
    MavMessage::HIL_GPS(HIL_GPS_DATA {
        time_usec,
        lat: deg_e7(gps.lat),
        lon: deg_e7(gps.lon),
        alt: (f64::from(gps.alt) * 1000.0).round() as i32,
        eph: clamp_u16(f64::from(gps.eph) * 100.0),
        epv: clamp_u16(f64::from(gps.epv) * 100.0),
        vel: clamp_u16(ground * 100.0),
        vn: clamp_i16(f64::from(v.x) * 100.0),
        ve: clamp_i16(f64::from(v.y) * 100.0),
        vd: clamp_i16(f64::from(v.z) * 100.0),
        cog,
        fix_type: if gps.fix_3d { 3 } else { 1 },
        satellites_visible: if gps.fix_3d { 10 } else { 0 },
        id: 0,
        yaw: 0,
    })
}

/// HIL_STATE_QUATERNION of the ground truth.
pub fn hil_state_quaternion(time_usec: u64, truth: &GroundTruth, home: &Home) -> MavMessage {
    let p = truth.position;
    let (lat, lon) = home.projection.reproject(p.x, p.y);
    let q = truth.attitude;
    let a = truth.acceleration / G * 1000.0;
    MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
        time_usec,
        attitude_quaternion: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        rollspeed: truth.angular_velocity.x as f32,
        pitchspeed: truth.angular_velocity.y as f32,
        yawspeed: truth.angular_velocity.z as f32,
        lat: deg_e7(lat),
        lon: deg_e7(lon),
        alt: ((home.alt_m - p.z) * 1000.0).round() as i32,
        vx: clamp_i16(truth.velocity.x * 100.0),
        vy: clamp_i16(truth.velocity.y * 100.0),
        vz: clamp_i16(truth.velocity.z * 100.0),
        ind_airspeed: 0,
        true_airspeed: clamp_u16(truth.velocity.norm() * 100.0),
        xacc: clamp_i16(a.x),
        yacc: clamp_i16(a.y),
        zacc: clamp_i16(a.z),
    })
}

/// Assembles the stack's samples from what a simulator sends: HIL_GPS and
/// HIL_STATE_QUATERNION are kept until the next HIL_SENSOR, which completes a step.
#[derive(Debug, Clone)]
pub struct SensorAssembler {
    home: Home,
    imu: ImuSample,
    gps: Option<GpsSample>,
    truth: Option<GroundTruth>,
}

/// One step's samples, as a simulator sent them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatorStep {
    /// The simulator's time of the step [µs].
    pub time_usec: u64,
    /// The readings of the step.
    pub sensors: SensorReadings,
    /// The latest ground truth, if the simulator sends any.
    pub truth: Option<GroundTruth>,
}

impl SensorAssembler {
    /// An assembler whose ground truth is relative to `home`.
    pub fn new(home: Home) -> Self {
        Self {
            home,
            imu: ImuSample::default(),
            gps: None,
            truth: None,
        }
    }

    /// Takes one message; a HIL_SENSOR completes a step and returns it. IMU fields the
    /// sender did not flag keep their last value; the magnetometer and barometer are in the
    /// step only when all their fields are flagged.
    pub fn accept(&mut self, message: &MavMessage) -> Option<SimulatorStep> {
        match message {
            MavMessage::HIL_GPS(g) => {
                // A fix off the globe is not a fix.
                if g.lat.unsigned_abs() <= 900_000_000 && g.lon.unsigned_abs() <= 1_800_000_000 {
                    self.gps = Some(gps_from(g));
                }
                None
            }
            MavMessage::HIL_STATE_QUATERNION(s) => {
                self.truth = Some(truth_from(s, &self.home));
                None
            }
            MavMessage::HIL_SENSOR(s) => {
                let f = s.fields_updated;
                let set = |flag: HilSensorUpdatedFlags, v: f32, old: f32| {
                    if f.contains(flag) { v } else { old }
                };
                use HilSensorUpdatedFlags as F;
                let old = self.imu;
                self.imu = ImuSample {
                    accel: Vec3::new(
                        set(F::HIL_SENSOR_UPDATED_XACC, s.xacc, old.accel.x),
                        set(F::HIL_SENSOR_UPDATED_YACC, s.yacc, old.accel.y),
                        set(F::HIL_SENSOR_UPDATED_ZACC, s.zacc, old.accel.z),
                    ),
                    gyro: Vec3::new(
                        set(F::HIL_SENSOR_UPDATED_XGYRO, s.xgyro, old.gyro.x),
                        set(F::HIL_SENSOR_UPDATED_YGYRO, s.ygyro, old.gyro.y),
                        set(F::HIL_SENSOR_UPDATED_ZGYRO, s.zgyro, old.gyro.z),
                    ),
                };
                let mag = f.contains(MAG_FIELDS).then(|| MagSample {
                    field: Vec3::new(s.xmag, s.ymag, s.zmag),
                });
                let baro = if f.contains(F::HIL_SENSOR_UPDATED_PRESSURE_ALT) {
                    Some(BaroSample {
                        altitude: s.pressure_alt,
                    })
                } else if f.contains(F::HIL_SENSOR_UPDATED_ABS_PRESSURE) && s.abs_pressure > 0.0 {
                    Some(BaroSample {
                        altitude: pressure_altitude_m(f64::from(s.abs_pressure)) as f32,
                    })
                } else {
                    None
                };
                let all_finite = [self.imu.accel, self.imu.gyro]
                    .iter()
                    .all(|v| v.iter().all(|c| c.is_finite()));
                if !all_finite {
                    return None;
                }
                Some(SimulatorStep {
                    time_usec: s.time_usec,
                    sensors: SensorReadings {
                        imu: ImuSet::single(self.imu),
                        baro: baro.filter(|b| b.altitude.is_finite()),
                        mag: mag.filter(|m| m.field.iter().all(|c| c.is_finite())),
                        gps: self.gps.take(),
                    },
                    truth: self.truth,
                })
            }
            _ => None,
        }
    }
}

fn gps_from(g: &HIL_GPS_DATA) -> GpsSample {
    let unknown = |v: u16, default: f32| {
        if v == u16::MAX {
            default
        } else {
            f32::from(v) / 100.0
        }
    };
    GpsSample {
        lat: f64::from(g.lat) * 1e-7,
        lon: f64::from(g.lon) * 1e-7,
        alt: g.alt as f32 / 1000.0,
        vel_ned: Vec3::new(
            f32::from(g.vn) / 100.0,
            f32::from(g.ve) / 100.0,
            f32::from(g.vd) / 100.0,
        ),
        eph: unknown(g.eph, 99.0),
        epv: unknown(g.epv, 99.0),
        s_variance: ASSUMED_SPEED_ACCURACY_M_S,
        fix_3d: g.fix_type >= GpsFixType::GPS_FIX_TYPE_3D_FIX as u8,
    }
}

fn truth_from(s: &HIL_STATE_QUATERNION_DATA, home: &Home) -> GroundTruth {
    let (north, east) = home
        .projection
        .project(f64::from(s.lat) * 1e-7, f64::from(s.lon) * 1e-7);
    let down = home.alt_m - f64::from(s.alt) / 1000.0;
    let [w, x, y, z] = s.attitude_quaternion.map(f64::from);
    let velocity = Vec3d::new(
        f64::from(s.vx) / 100.0,
        f64::from(s.vy) / 100.0,
        f64::from(s.vz) / 100.0,
    );
    GroundTruth {
        position: Vec3d::new(north, east, down),
        velocity,
        attitude: Quatd::new(w, x, y, z),
        angular_velocity: Vec3d::new(
            f64::from(s.rollspeed),
            f64::from(s.pitchspeed),
            f64::from(s.yawspeed),
        ),
        acceleration: Vec3d::new(f64::from(s.xacc), f64::from(s.yacc), f64::from(s.zacc))
            * (G / 1000.0),
        // The message has no contact state: within 5 cm of home's altitude and not climbing
        // or sinking.
        on_ground: down > -0.05 && velocity.z.abs() < 0.2,
        motor_command: [0.0; MAX_ROTORS],
        motor_count: 0,
    }
}

/// Each motor's pulse width back to [0, 1] on its channel (`channels[motor]`, 0-based).
pub fn controls_from_outputs(
    out: &ActuatorOutputs,
    mapping: &OutputMappingParams,
    channels: &[usize],
) -> [f32; HIL_CHANNELS] {
    let mut controls = [0.0f32; HIL_CHANNELS];
    let span = f32::from(mapping.pwm_max.saturating_sub(mapping.pwm_min)).max(1.0);
    for (motor, channel) in channels.iter().enumerate() {
        if let (Some(pwm), Some(c)) = (out.pwm_us.get(motor), controls.get_mut(*channel)) {
            *c = f32::from(pwm.saturating_sub(mapping.pwm_min)) / span;
        }
    }
    controls
}

/// HIL_ACTUATOR_CONTROLS of `out` (PX4's conventions, see [`hil_actuator_controls`]).
pub fn actuator_controls(
    time_usec: u64,
    out: &ActuatorOutputs,
    mapping: &OutputMappingParams,
    channels: &[usize],
    lockstep: bool,
) -> MavMessage {
    hil_actuator_controls(
        time_usec,
        &controls_from_outputs(out, mapping, channels),
        out.armed,
        lockstep,
    )
}

/// What a simulator does with HIL_ACTUATOR_CONTROLS: each motor's channel as a pulse width
/// (`mapping`), armed only with the ARMED bit of `mode`. Non-finite controls are 0.
pub fn outputs_from_controls(
    controls: &[f32; HIL_CHANNELS],
    mode: MavModeFlag,
    mapping: &OutputMappingParams,
    channels: &[usize],
) -> ActuatorOutputs {
    let armed = mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
    let span = f32::from(mapping.pwm_max.saturating_sub(mapping.pwm_min));
    let mut out = ActuatorOutputs {
        armed,
        failsafe: false,
        pwm_us: [0; MAX_ROTORS],
        count: channels.len().min(MAX_ROTORS) as u8,
    };
    for (pwm, channel) in out.pwm_us.iter_mut().zip(channels) {
        let u = controls.get(*channel).copied().unwrap_or(0.0);
        let u = if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        };
        *pwm = if armed {
            mapping.pwm_min + (u * span).round() as u16
        } else {
            mapping.pwm_disarmed
        };
    }
    out
}

/// `true` if HIL_ACTUATOR_CONTROLS says lockstep.
pub fn is_lockstep(flags: HilActuatorControlsFlags) -> bool {
    flags.contains(HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a zero, a copy, a decoded literal); a tolerance would hide a changed result"
    )]
    #![allow(
        clippy::unwrap_used,
        clippy::panic,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    fn readings(with_slow: bool) -> SensorReadings {
        SensorReadings {
            imu: ImuSet::single(ImuSample {
                gyro: Vec3::new(0.011, -0.02, 0.3),
                accel: Vec3::new(0.1, -0.2, -9.81),
            }),
            baro: with_slow.then_some(BaroSample { altitude: 493.125 }),
            mag: with_slow.then(|| MagSample {
                field: Vec3::new(0.21, 0.01, 0.42),
            }),
            gps: with_slow.then(|| GpsSample {
                lat: 47.397_742_1,
                lon: 8.545_594_3,
                alt: 493.0,
                vel_ned: Vec3::new(1.23, -0.5, 0.1),
                eph: 0.5,
                epv: 0.8,
                s_variance: 0.3,
                fix_3d: true,
            }),
        }
    }

    fn home() -> Home {
        Home::new(47.397742, 8.545594, 488.0)
    }

    fn through_the_wire(r: &SensorReadings) -> SimulatorStep {
        let mut a = SensorAssembler::new(home());
        if let Some(g) = &r.gps {
            assert!(
                a.accept(&hil_gps(5, g)).is_none(),
                "GPS waits for HIL_SENSOR"
            );
        }
        a.accept(&hil_sensor(5, r)).unwrap()
    }

    #[test]
    fn imu_magnetometer_and_barometer_cross_the_wire_unchanged() {
        let r = readings(true);
        let got = through_the_wire(&r);
        assert_eq!(got.time_usec, 5);
        assert_eq!(got.sensors.imu, r.imu);
        assert_eq!(got.sensors.mag, r.mag);
        assert_eq!(got.sensors.baro, r.baro);
        let (g, want) = (got.sensors.gps.unwrap(), r.gps.unwrap());
        assert!((g.lat - want.lat).abs() < 1e-7 && (g.lon - want.lon).abs() < 1e-7);
        assert!((g.alt - want.alt).abs() < 1e-3);
        assert!((g.vel_ned - want.vel_ned).norm() < 0.01);
        assert!(g.fix_3d && (g.eph - 0.5).abs() < 0.01);
    }

    #[test]
    fn fields_not_flagged_updated_are_not_taken() {
        let r = readings(false);
        let got = through_the_wire(&r);
        assert_eq!(
            (got.sensors.baro, got.sensors.mag, got.sensors.gps),
            (None, None, None)
        );
        // A HIL_SENSOR with only the magnetometer flagged: the IMU keeps its last value.
        let mut a = SensorAssembler::new(home());
        a.accept(&hil_sensor(1, &r)).unwrap();
        let MavMessage::HIL_SENSOR(mut s) = hil_sensor(2, &readings(true)) else {
            panic!()
        };
        s.fields_updated = MAG_FIELDS;
        s.xacc = 99.0;
        let got = a.accept(&MavMessage::HIL_SENSOR(s.clone())).unwrap();
        assert_eq!(got.sensors.imu, r.imu);
        assert!(got.sensors.mag.is_some() && got.sensors.baro.is_none());
        // A barometer that sends only pressure: altitude from the ISA formula.
        s.fields_updated = HilSensorUpdatedFlags::HIL_SENSOR_UPDATED_ABS_PRESSURE;
        s.abs_pressure = pressure_hpa(500.0) as f32;
        let got = a.accept(&MavMessage::HIL_SENSOR(s.clone())).unwrap();
        assert!((got.sensors.baro.unwrap().altitude - 500.0).abs() < 0.05);
        // A non-finite IMU is not a step.
        s.fields_updated = IMU_FIELDS;
        s.xgyro = f32::NAN;
        assert!(a.accept(&MavMessage::HIL_SENSOR(s.clone())).is_none());
    }

    #[test]
    fn ground_truth_comes_back_within_the_messages_units() {
        let truth = GroundTruth {
            position: Vec3d::new(12.5, -3.25, -20.0),
            velocity: Vec3d::new(1.0, 2.0, -0.5),
            attitude: Quatd::new(0.9, 0.1, 0.2, 0.3).normalize(),
            angular_velocity: Vec3d::new(0.1, 0.2, 0.3),
            acceleration: Vec3d::new(0.0, 0.0, -1.0),
            on_ground: false,
            motor_command: [0.0; MAX_ROTORS],
            motor_count: 4,
        };
        let mut a = SensorAssembler::new(home());
        assert!(
            a.accept(&hil_state_quaternion(7, &truth, &home()))
                .is_none()
        );
        let got = a.accept(&hil_sensor(7, &readings(false))).unwrap();
        let t = got.truth.unwrap();
        assert!(
            (t.position - truth.position).norm() < 0.02,
            "{:?}",
            t.position
        );
        assert!((t.velocity - truth.velocity).norm() < 0.02);
        assert!((t.attitude.coords - truth.attitude.coords).norm() < 1e-6);
        assert!(!t.on_ground);
        let mut resting = truth;
        resting.position = Vec3d::zeros();
        resting.velocity = Vec3d::zeros();
        a.accept(&hil_state_quaternion(8, &resting, &home()));
        assert!(
            a.accept(&hil_sensor(8, &readings(false)))
                .unwrap()
                .truth
                .unwrap()
                .on_ground
        );
    }

    #[test]
    fn actuator_controls_carry_pulse_widths_exactly_and_disarmed_means_disarmed() {
        let mapping = OutputMappingParams::default();
        let channels = [0, 1, 2, 3];
        let mut out = ActuatorOutputs {
            armed: true,
            failsafe: false,
            pwm_us: [0; MAX_ROTORS],
            count: 4,
        };
        out.pwm_us[..4].copy_from_slice(&[1000, 1234, 1777, 2000]);
        let MavMessage::HIL_ACTUATOR_CONTROLS(c) =
            actuator_controls(9, &out, &mapping, &channels, true)
        else {
            panic!()
        };
        assert!(is_lockstep(c.flags));
        let back = outputs_from_controls(&c.controls, c.mode, &mapping, &channels);
        assert_eq!(back.pwm_us, out.pwm_us);
        assert!(back.armed);
        out.armed = false;
        let MavMessage::HIL_ACTUATOR_CONTROLS(c) =
            actuator_controls(9, &out, &mapping, &channels, false)
        else {
            panic!()
        };
        assert_eq!(c.controls, [0.0; HIL_CHANNELS]);
        let back = outputs_from_controls(&c.controls, c.mode, &mapping, &channels);
        assert!(!back.armed);
        assert_eq!(&back.pwm_us[..4], &[mapping.pwm_disarmed; 4]);
        // A simulator-side NaN is a stopped motor.
        let mut nan = [0.5; HIL_CHANNELS];
        nan[2] = f32::NAN;
        let back = outputs_from_controls(
            &nan,
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            &mapping,
            &channels,
        );
        assert_eq!(&back.pwm_us[..4], &[1500, 1500, 1000, 1500]);
        // A channel map: motor 0 on channel 3.
        let c = controls_from_outputs(&out, &mapping, &[3, 0, 1, 2]);
        assert_eq!(c[3], 0.0);
        assert!((c[0] - 0.234).abs() < 1e-6);
    }
}
