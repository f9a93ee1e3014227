//! An autopilot board's sensor stream over MAVLink, decoded into the stack's sensor samples
//! (the `board` sensor source). Each autopilot streams its own messages:
//!
//! - PX4 (`src/modules/mavlink/streams/HIGHRES_IMU.hpp`): HIGHRES_IMU in SI units, body FRD
//!   — m/s², rad/s, gauss, hPa, °C — with `fields_updated` flagging which fields are new in
//!   this message, `time_usec` since the board booted.
//! - ArduPilot (`libraries/GCS_MAVLink/GCS_Common.cpp`, `send_scaled_imu`/`send_raw_imu`):
//!   SCALED_IMU in mG, mrad/s and mgauss, `time_boot_ms`; RAW_IMU, which ArduPilot fills
//!   with the same scaled units and `time_usec`; SCALED_PRESSURE in hPa and cdegC.
//! - Both: GPS_RAW_INT — 1e-7°, mm above mean sea level, ground speed cm/s and course cdeg
//!   (UINT16_MAX: unknown), the accuracies `h_acc`/`v_acc` mm and `vel_acc` mm/s (MAVLink 2
//!   extensions; 0: unknown), the fix type and satellites.
//!
//! Every sample keeps the board's sample time [ns since its boot]; [`crate::timesync`] maps it
//! onto CLOCK_MONOTONIC. A value that is not finite, out of its physical range, or a time that
//! goes back is a [`Rejected`] reason the source counts and reports, never a sample.

use crate::hil::pressure_altitude_m;
use mavlink::dialects::common::{
    GPS_RAW_INT_DATA, GpsFixType, HIGHRES_IMU_DATA, HighresImuUpdatedFlags, MavMessage,
    RAW_IMU_DATA, SCALED_IMU_DATA, SCALED_PRESSURE_DATA,
};
use rtflight_laws::math::Vec3;
use rtflight_laws::model::{BaroSample, GpsSample, ImuSample, MagSample};

const G: f32 = 9.80665;
/// The largest specific force and rate a multicopter's IMU reports (ICM-42688: ±16 g,
/// ±2000 °/s, with margin) and the largest field a magnetometer sees near the vehicle.
const MAX_ACCEL_M_S2: f32 = 40.0 * G;
const MAX_GYRO_RAD_S: f32 = 70.0;
const MAX_MAG_GAUSS: f32 = 16.0;
/// Pressure a barometer on a flying vehicle can read [hPa] (from −500 m to 12 km).
const PRESSURE_RANGE_HPA: (f32, f32) = (150.0, 1150.0);
/// A GPS that gives no accuracy is trusted this little [m, m/s]: the arming checks refuse it
/// (EKF2_REQ_EPH 3 m), and the estimator barely weighs it.
pub const UNKNOWN_ACCURACY_M: f32 = 100.0;

/// Why a message did not become a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// A field is NaN or infinite.
    NonFinite(&'static str),
    /// A field is outside what the sensor can measure.
    OutOfRange(&'static str),
    /// The sample time is not after the previous one of the same sensor (a repeated or
    /// reordered frame, or a board that rebooted).
    TimeWentBack(&'static str),
    /// The message says nothing new (HIGHRES_IMU with none of a sensor's fields updated).
    NothingNew,
    /// GPS_RAW_INT without a ground speed.
    UnknownSpeed,
    /// A 16-bit IMU field at the end of its range (SCALED_IMU/RAW_IMU): the sensor clipped,
    /// and the true value is beyond it (PX4 counts such samples as clipping).
    Saturated(&'static str),
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite(what) => write!(f, "{what} is not finite"),
            Self::OutOfRange(what) => write!(f, "{what} is out of range"),
            Self::TimeWentBack(what) => write!(f, "{what}: the sample time went back"),
            Self::NothingNew => write!(f, "no field updated"),
            Self::UnknownSpeed => write!(f, "GPS_RAW_INT: ground speed unknown"),
            Self::Saturated(what) => {
                write!(f, "{what}: a field is at the end of its range (clipped)")
            }
        }
    }
}

/// A GPS fix with what the arming checks need beside the estimator's sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// The estimator's sample (accuracies as 1σ).
    pub sample: GpsSample,
    /// MAVLink fix type (0 no GPS, 1 no fix, 2 2-D, 3 3-D, 4 DGPS, 5/6 RTK).
    pub fix_type: u8,
    /// Satellites used.
    pub satellites: u8,
}

/// What one message of the board brought, with the board's sample time [ns since boot].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoardSample {
    /// Board time of the sample [ns].
    pub time_ns: u64,
    /// A new IMU sample.
    pub imu: Option<ImuSample>,
    /// A new magnetometer sample.
    pub mag: Option<MagSample>,
    /// A new barometer sample.
    pub baro: Option<BaroSample>,
    /// A new GPS fix.
    pub gps: Option<GpsFix>,
}

/// The stream's message kinds, for the rate meter and the arming checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// IMU (HIGHRES_IMU, SCALED_IMU or RAW_IMU).
    Imu,
    /// Magnetometer.
    Mag,
    /// Barometer (HIGHRES_IMU's pressure, or SCALED_PRESSURE).
    Baro,
    /// GPS_RAW_INT.
    Gps,
}

impl Stream {
    /// Every stream.
    pub const ALL: [Self; 4] = [Self::Imu, Self::Mag, Self::Baro, Self::Gps];

    /// Its name in messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Imu => "IMU",
            Self::Mag => "magnetometer",
            Self::Baro => "barometer",
            Self::Gps => "GPS",
        }
    }
}

/// Decodes the board's messages, keeping what a stream's next sample is judged against: each
/// sensor's last time, and the last GPS altitude for the vertical speed.
#[derive(Debug, Clone, Default)]
pub struct SensorStreamDecoder {
    last_ns: [Option<u64>; 4],
}

fn finite3(what: &'static str, v: [f32; 3], limit: f32) -> Result<Vec3, Rejected> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Rejected::NonFinite(what));
    }
    if v.iter().any(|x| x.abs() > limit) {
        return Err(Rejected::OutOfRange(what));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn baro_from_hpa(what: &'static str, hpa: f32) -> Result<BaroSample, Rejected> {
    if !hpa.is_finite() {
        return Err(Rejected::NonFinite(what));
    }
    if !(PRESSURE_RANGE_HPA.0..=PRESSURE_RANGE_HPA.1).contains(&hpa) {
        return Err(Rejected::OutOfRange(what));
    }
    Ok(BaroSample {
        altitude: pressure_altitude_m(f64::from(hpa)) as f32,
    })
}

impl SensorStreamDecoder {
    /// A decoder that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets every sensor's last time (the board rebooted: its clock starts again).
    pub fn restart(&mut self) {
        *self = Self::default();
    }

    /// What `message` brings: `Ok(None)` for a message that is not a sensor's, an error for
    /// one that cannot be used.
    pub fn accept(&mut self, message: &MavMessage) -> Result<Option<BoardSample>, Rejected> {
        let sample = match message {
            MavMessage::HIGHRES_IMU(m) => self.highres_imu(m)?,
            MavMessage::SCALED_IMU(m) => self.scaled_imu(m)?,
            MavMessage::RAW_IMU(m) => self.raw_imu(m)?,
            MavMessage::SCALED_PRESSURE(m) => self.scaled_pressure(m)?,
            MavMessage::GPS_RAW_INT(m) => self.gps_raw_int(m)?,
            _ => return Ok(None),
        };
        Ok(Some(sample))
    }

    /// Admits `time_ns` for `stream` if it is after the stream's last one.
    fn advance(
        &mut self,
        stream: Stream,
        time_ns: u64,
        what: &'static str,
    ) -> Result<(), Rejected> {
        let slot = &mut self.last_ns[stream as usize];
        if slot.is_some_and(|last| time_ns <= last) {
            return Err(Rejected::TimeWentBack(what));
        }
        *slot = Some(time_ns);
        Ok(())
    }

    /// PX4: SI units; each sensor only when all of its fields are flagged updated.
    fn highres_imu(&mut self, m: &HIGHRES_IMU_DATA) -> Result<BoardSample, Rejected> {
        type F = HighresImuUpdatedFlags;
        let has = |flags: F| m.fields_updated.contains(flags);
        let accel_fields =
            F::HIGHRES_IMU_UPDATED_XACC | F::HIGHRES_IMU_UPDATED_YACC | F::HIGHRES_IMU_UPDATED_ZACC;
        let gyro_fields = F::HIGHRES_IMU_UPDATED_XGYRO
            | F::HIGHRES_IMU_UPDATED_YGYRO
            | F::HIGHRES_IMU_UPDATED_ZGYRO;
        let mag_fields =
            F::HIGHRES_IMU_UPDATED_XMAG | F::HIGHRES_IMU_UPDATED_YMAG | F::HIGHRES_IMU_UPDATED_ZMAG;
        let time_ns = m.time_usec.saturating_mul(1000);
        let mut out = BoardSample {
            time_ns,
            ..BoardSample::default()
        };
        if has(accel_fields | gyro_fields) {
            let accel = finite3(
                "HIGHRES_IMU acceleration",
                [m.xacc, m.yacc, m.zacc],
                MAX_ACCEL_M_S2,
            )?;
            let gyro = finite3(
                "HIGHRES_IMU angular rate",
                [m.xgyro, m.ygyro, m.zgyro],
                MAX_GYRO_RAD_S,
            )?;
            out.imu = Some(ImuSample { gyro, accel });
        }
        if has(mag_fields) {
            let field = finite3("HIGHRES_IMU field", [m.xmag, m.ymag, m.zmag], MAX_MAG_GAUSS)?;
            out.mag = Some(MagSample { field });
        }
        if has(F::HIGHRES_IMU_UPDATED_ABS_PRESSURE) {
            out.baro = Some(baro_from_hpa("HIGHRES_IMU abs_pressure", m.abs_pressure)?);
        }
        if out.imu.is_none() && out.mag.is_none() && out.baro.is_none() {
            return Err(Rejected::NothingNew);
        }
        for (stream, present) in [
            (Stream::Imu, out.imu.is_some()),
            (Stream::Mag, out.mag.is_some()),
            (Stream::Baro, out.baro.is_some()),
        ] {
            if present {
                self.advance(stream, time_ns, "HIGHRES_IMU")?;
            }
        }
        Ok(out)
    }

    /// ArduPilot's scaled units (mG, mrad/s, mgauss) into SI.
    fn scaled(
        &mut self,
        what: &'static str,
        time_ns: u64,
        accel_mg: [i16; 3],
        gyro_mrad_s: [i16; 3],
        mag_mgauss: [i16; 3],
    ) -> Result<BoardSample, Rejected> {
        let si = |v: [i16; 3], k: f32| {
            [
                f32::from(v[0]) * k,
                f32::from(v[1]) * k,
                f32::from(v[2]) * k,
            ]
        };
        let clipped = |v: [i16; 3]| v.iter().any(|x| *x == i16::MAX || *x == i16::MIN);
        if clipped(accel_mg) || clipped(gyro_mrad_s) {
            return Err(Rejected::Saturated(what));
        }
        let accel = finite3(what, si(accel_mg, G / 1000.0), MAX_ACCEL_M_S2)?;
        let gyro = finite3(what, si(gyro_mrad_s, 1e-3), MAX_GYRO_RAD_S)?;
        let field = finite3(what, si(mag_mgauss, 1e-3), MAX_MAG_GAUSS)?;
        self.advance(Stream::Imu, time_ns, what)?;
        // A board without a compass sends zeros: no magnetometer sample.
        let mag = (mag_mgauss != [0; 3]).then_some(MagSample { field });
        if mag.is_some() {
            self.advance(Stream::Mag, time_ns, what)?;
        }
        Ok(BoardSample {
            time_ns,
            imu: Some(ImuSample { gyro, accel }),
            mag,
            ..BoardSample::default()
        })
    }

    fn scaled_imu(&mut self, m: &SCALED_IMU_DATA) -> Result<BoardSample, Rejected> {
        self.scaled(
            "SCALED_IMU",
            u64::from(m.time_boot_ms) * 1_000_000,
            [m.xacc, m.yacc, m.zacc],
            [m.xgyro, m.ygyro, m.zgyro],
            [m.xmag, m.ymag, m.zmag],
        )
    }

    fn raw_imu(&mut self, m: &RAW_IMU_DATA) -> Result<BoardSample, Rejected> {
        self.scaled(
            "RAW_IMU",
            m.time_usec.saturating_mul(1000),
            [m.xacc, m.yacc, m.zacc],
            [m.xgyro, m.ygyro, m.zgyro],
            [m.xmag, m.ymag, m.zmag],
        )
    }

    fn scaled_pressure(&mut self, m: &SCALED_PRESSURE_DATA) -> Result<BoardSample, Rejected> {
        let time_ns = u64::from(m.time_boot_ms) * 1_000_000;
        let baro = baro_from_hpa("SCALED_PRESSURE press_abs", m.press_abs)?;
        self.advance(Stream::Baro, time_ns, "SCALED_PRESSURE")?;
        Ok(BoardSample {
            time_ns,
            baro: Some(baro),
            ..BoardSample::default()
        })
    }

    /// GPS_RAW_INT: its velocity from ground speed and course; the vertical speed, which it
    /// does not carry, NaN: unknown (`GpsSample::vel_ned`), so the estimator does not fuse it.
    fn gps_raw_int(&mut self, m: &GPS_RAW_INT_DATA) -> Result<BoardSample, Rejected> {
        let time_ns = m.time_usec.saturating_mul(1000);
        if m.vel == u16::MAX {
            return Err(Rejected::UnknownSpeed);
        }
        let lat = f64::from(m.lat) * 1e-7;
        let lon = f64::from(m.lon) * 1e-7;
        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
            return Err(Rejected::OutOfRange("GPS_RAW_INT position"));
        }
        let alt = (f64::from(m.alt) / 1000.0) as f32;
        self.advance(Stream::Gps, time_ns, "GPS_RAW_INT")?;
        let speed = f32::from(m.vel) * 0.01;
        let (north, east) = if m.cog == u16::MAX {
            (0.0, 0.0)
        } else {
            let course = (f32::from(m.cog) * 0.01).to_radians();
            (speed * course.cos(), speed * course.sin())
        };
        let accuracy = |mm: u32| {
            if mm == 0 {
                UNKNOWN_ACCURACY_M
            } else {
                (f64::from(mm) / 1000.0) as f32
            }
        };
        let fix_type = m.fix_type as u8;
        Ok(BoardSample {
            time_ns,
            gps: Some(GpsFix {
                sample: GpsSample {
                    lat,
                    lon,
                    alt,
                    // GPS_RAW_INT carries no vertical speed: unknown, not fused (a speed
                    // differenced from altitudes lags and, trusted at `vel_acc`, made the
                    // vertical loop overshoot by 5 m on the paper mission).
                    vel_ned: Vec3::new(north, east, f32::NAN),
                    eph: accuracy(m.h_acc),
                    epv: accuracy(m.v_acc),
                    s_variance: accuracy(m.vel_acc),
                    fix_3d: fix_type >= GpsFixType::GPS_FIX_TYPE_3D_FIX as u8,
                },
                fix_type,
                satellites: m.satellites_visible,
            }),
            ..BoardSample::default()
        })
    }
}

/// What a board stand-in (`rtflight-plant --serve-board`) streams: the stack's samples as
/// each autopilot sends them, the inverse of [`SensorStreamDecoder`].
pub mod encode {
    use super::G;
    use crate::hil::pressure_hpa;
    use mavlink::dialects::common::{
        GPS_RAW_INT_DATA, GpsFixType, HIGHRES_IMU_DATA, HighresImuUpdatedFlags, MavMessage,
        SCALED_IMU_DATA, SCALED_PRESSURE_DATA,
    };
    use rtflight_laws::model::{GpsSample, SensorReadings};

    /// Satellites a stand-in reports with a 3-D fix.
    pub const SATELLITES: u8 = 12;
    /// °C a stand-in reports.
    const TEMPERATURE_C: f32 = 15.0;

    fn milli(v: f32, per_unit: f32) -> i16 {
        (v * per_unit)
            .round()
            .clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16
    }

    /// PX4's HIGHRES_IMU: the IMU, and the magnetometer and barometer when `readings` has
    /// them (flagged in `fields_updated`).
    pub fn highres_imu(time_usec: u64, readings: &SensorReadings) -> MavMessage {
        type F = HighresImuUpdatedFlags;
        let mut fields = F::HIGHRES_IMU_UPDATED_XACC
            | F::HIGHRES_IMU_UPDATED_YACC
            | F::HIGHRES_IMU_UPDATED_ZACC
            | F::HIGHRES_IMU_UPDATED_XGYRO
            | F::HIGHRES_IMU_UPDATED_YGYRO
            | F::HIGHRES_IMU_UPDATED_ZGYRO
            | F::HIGHRES_IMU_UPDATED_TEMPERATURE;
        let mag = readings.mag.map_or([0.0; 3], |m| {
            fields |= F::HIGHRES_IMU_UPDATED_XMAG
                | F::HIGHRES_IMU_UPDATED_YMAG
                | F::HIGHRES_IMU_UPDATED_ZMAG;
            [m.field.x, m.field.y, m.field.z]
        });
        let (abs_pressure, pressure_alt) = readings.baro.map_or((0.0, 0.0), |b| {
            fields |= F::HIGHRES_IMU_UPDATED_ABS_PRESSURE | F::HIGHRES_IMU_UPDATED_PRESSURE_ALT;
            (pressure_hpa(f64::from(b.altitude)) as f32, b.altitude)
        });
        let imu = &readings.imu.primary();
        MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
            time_usec,
            xacc: imu.accel.x,
            yacc: imu.accel.y,
            zacc: imu.accel.z,
            xgyro: imu.gyro.x,
            ygyro: imu.gyro.y,
            zgyro: imu.gyro.z,
            xmag: mag[0],
            ymag: mag[1],
            zmag: mag[2],
            abs_pressure,
            diff_pressure: 0.0,
            pressure_alt,
            temperature: TEMPERATURE_C,
            fields_updated: fields,
            id: 0,
        })
    }

    /// ArduPilot's SCALED_IMU (mG, mrad/s, mgauss): the last magnetometer sample with
    /// every IMU sample, as ArduPilot sends it.
    pub fn scaled_imu(
        time_boot_ms: u32,
        readings: &SensorReadings,
        mag_gauss: [f32; 3],
    ) -> MavMessage {
        let imu = &readings.imu.primary();
        MavMessage::SCALED_IMU(SCALED_IMU_DATA {
            time_boot_ms,
            xacc: milli(imu.accel.x, 1000.0 / G),
            yacc: milli(imu.accel.y, 1000.0 / G),
            zacc: milli(imu.accel.z, 1000.0 / G),
            xgyro: milli(imu.gyro.x, 1000.0),
            ygyro: milli(imu.gyro.y, 1000.0),
            zgyro: milli(imu.gyro.z, 1000.0),
            xmag: milli(mag_gauss[0], 1000.0),
            ymag: milli(mag_gauss[1], 1000.0),
            zmag: milli(mag_gauss[2], 1000.0),
            temperature: (TEMPERATURE_C * 100.0) as i16,
        })
    }

    /// ArduPilot's SCALED_PRESSURE (hPa, cdegC) at pressure altitude `altitude_m`.
    pub fn scaled_pressure(time_boot_ms: u32, altitude_m: f32) -> MavMessage {
        MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
            time_boot_ms,
            press_abs: pressure_hpa(f64::from(altitude_m)) as f32,
            press_diff: 0.0,
            temperature: (TEMPERATURE_C * 100.0) as i16,
            temperature_press_diff: 0,
        })
    }

    /// GPS_RAW_INT of a fix: ground speed and course from the NED velocity, the accuracies
    /// as `h_acc`/`v_acc`/`vel_acc` (and `eph`/`epv` as the same ×100, a DOP stand-in).
    pub fn gps_raw_int(time_usec: u64, gps: &GpsSample) -> MavMessage {
        let v = gps.vel_ned;
        let ground = f64::from(v.x.hypot(v.y));
        let cog = if ground > 0.05 {
            (f64::from(v.y.atan2(v.x)).to_degrees().rem_euclid(360.0) * 100.0).round() as u16
                % 36000
        } else {
            0
        };
        let mm = |m: f32| {
            (f64::from(m) * 1000.0)
                .round()
                .clamp(0.0, f64::from(u32::MAX)) as u32
        };
        let dop = |m: f32| {
            (f64::from(m) * 100.0)
                .round()
                .clamp(0.0, f64::from(u16::MAX - 1)) as u16
        };
        MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            time_usec,
            lat: (gps.lat * 1e7).round() as i32,
            lon: (gps.lon * 1e7).round() as i32,
            alt: (f64::from(gps.alt) * 1000.0).round() as i32,
            eph: dop(gps.eph),
            epv: dop(gps.epv),
            vel: (ground * 100.0).round().min(f64::from(u16::MAX - 1)) as u16,
            cog,
            fix_type: if gps.fix_3d {
                GpsFixType::GPS_FIX_TYPE_3D_FIX
            } else {
                GpsFixType::GPS_FIX_TYPE_NO_FIX
            },
            satellites_visible: if gps.fix_3d { SATELLITES } else { 0 },
            alt_ellipsoid: 0,
            h_acc: mm(gps.eph).max(1),
            v_acc: mm(gps.epv).max(1),
            vel_acc: mm(gps.s_variance).max(1),
            hdg_acc: 0,
            yaw: 0,
        })
    }
}

#[cfg(test)]
#[path = "sensor_stream_tests.rs"]
mod tests;
