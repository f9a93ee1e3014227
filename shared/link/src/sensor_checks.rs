//! The arming checks a sensor source judges from what the board streams (PX4
//! `HealthAndArmingChecks`: `imuConsistencyCheck`, `sensorAvailabilityCheck`,
//! `estimatorCheck` for the GPS requirements): every stream present at its rate, the
//! board's clock synchronised, samples fresh, and a GPS good enough to fly on (PX4's
//! `EKF2_REQ_*`). Pure: the source feeds it arrivals and asks at its own times.

use crate::sensor_stream::{GpsFix, Stream};
use rtflight_laws::stages::ArmingCheck;

/// Length of the window the rates are measured over [ns].
pub const RATE_WINDOW_NS: u64 = 1_000_000_000;

/// What the checks require (PX4 parameter names where PX4 has them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorCheckParams {
    /// Least IMU rate to arm on [Hz].
    pub min_imu_hz: f32,
    /// The rate the schedule steps at (`[schedule] physics_hz`): an IMU below it is named
    /// with the physics rate it would need.
    pub step_hz: f32,
    /// Least rate of the barometer, magnetometer and GPS streams [Hz].
    pub min_baro_hz: f32,
    /// See `min_baro_hz`.
    pub min_mag_hz: f32,
    /// See `min_baro_hz`.
    pub min_gps_hz: f32,
    /// Longest silence of a stream before it counts as missing [ns].
    pub max_gap_ns: u64,
    /// EKF2_REQ_EPH: the largest horizontal accuracy to arm on [m].
    pub req_eph: f32,
    /// EKF2_REQ_EPV: the largest vertical accuracy [m].
    pub req_epv: f32,
    /// EKF2_REQ_SACC: the largest speed accuracy [m/s].
    pub req_sacc: f32,
    /// EKF2_REQ_NSATS: the fewest satellites.
    pub req_nsats: u8,
}

impl Default for SensorCheckParams {
    /// PX4's defaults for the GPS (`EKF2_REQ_EPH` 3 m, `EKF2_REQ_EPV` 5 m, `EKF2_REQ_SACC`
    /// 0.5 m/s, `EKF2_REQ_NSATS` 6); the rates of a board streaming at the stack's
    /// 800 Hz physics rate with a 5 Hz GPS, with margin.
    fn default() -> Self {
        Self {
            min_imu_hz: 700.0,
            step_hz: 800.0,
            min_baro_hz: 10.0,
            min_mag_hz: 10.0,
            min_gps_hz: 4.0,
            max_gap_ns: 500_000_000,
            req_eph: 3.0,
            req_epv: 5.0,
            req_sacc: 0.5,
            req_nsats: 6,
        }
    }
}

/// Arrival times of one stream over the last window.
#[derive(Debug, Clone, Default)]
struct Arrivals {
    /// Arrivals counted in the current and the previous window.
    current: u32,
    previous: u32,
    window_start_ns: u64,
    last_ns: Option<u64>,
}

impl Arrivals {
    fn roll(&mut self, now_ns: u64) {
        let elapsed = now_ns.saturating_sub(self.window_start_ns);
        if elapsed >= 2 * RATE_WINDOW_NS {
            self.previous = 0;
            self.current = 0;
            self.window_start_ns = now_ns;
        } else if elapsed >= RATE_WINDOW_NS {
            self.previous = self.current;
            self.current = 0;
            self.window_start_ns += RATE_WINDOW_NS;
        }
    }

    fn arrived(&mut self, now_ns: u64) {
        self.roll(now_ns);
        self.current += 1;
        self.last_ns = Some(now_ns);
    }

    /// The rate of the last complete window [Hz].
    fn rate_hz(&mut self, now_ns: u64) -> f32 {
        self.roll(now_ns);
        self.previous as f32 * 1e9 / RATE_WINDOW_NS as f32
    }
}

/// The checks' state.
#[derive(Debug, Clone)]
pub struct SensorChecks {
    params: SensorCheckParams,
    streams: [Arrivals; 4],
    started_ns: u64,
    last_gps: Option<GpsFix>,
}

/// A failing check, with the detail the operator reads (which stream, what was measured).
#[derive(Debug, Clone, PartialEq)]
pub struct Failing {
    /// The check.
    pub check: ArmingCheck,
    /// What failed, with numbers.
    pub detail: String,
}

impl SensorChecks {
    /// Checks that start counting at `now_ns`.
    pub fn new(params: SensorCheckParams, now_ns: u64) -> Self {
        let streams = core::array::from_fn(|_| Arrivals {
            window_start_ns: now_ns,
            ..Arrivals::default()
        });
        Self {
            params,
            streams,
            started_ns: now_ns,
            last_gps: None,
        }
    }

    /// A sample of `stream` arrived at `now_ns` (our clock).
    pub fn arrived(&mut self, stream: Stream, now_ns: u64) {
        self.streams[stream as usize].arrived(now_ns);
    }

    /// A GPS fix arrived (its quality is checked).
    pub fn gps_fix(&mut self, fix: GpsFix, now_ns: u64) {
        self.arrived(Stream::Gps, now_ns);
        self.last_gps = Some(fix);
    }

    /// Measured rate of `stream` over the last complete window [Hz].
    pub fn rate_hz(&mut self, stream: Stream, now_ns: u64) -> f32 {
        self.streams[stream as usize].rate_hz(now_ns)
    }

    fn min_hz(&self, stream: Stream) -> f32 {
        match stream {
            Stream::Imu => self.params.min_imu_hz,
            Stream::Mag => self.params.min_mag_hz,
            Stream::Baro => self.params.min_baro_hz,
            Stream::Gps => self.params.min_gps_hz,
        }
    }

    /// The first failing check at `now_ns`, in order: the clock, each stream's presence and
    /// rate (the IMU first), then the GPS's quality. `clock_synced` is the TIMESYNC
    /// filter's convergence. `None`: every check passes.
    pub fn failing(&mut self, now_ns: u64, clock_synced: bool) -> Option<Failing> {
        if !clock_synced {
            return Some(Failing {
                check: ArmingCheck::SensorsNotSynced,
                detail: "the board's clock is not synchronised yet (TIMESYNC)".to_owned(),
            });
        }
        // A full window must have passed before a rate means anything.
        let measured = now_ns.saturating_sub(self.started_ns) >= 2 * RATE_WINDOW_NS;
        for stream in Stream::ALL {
            let gap = self.params.max_gap_ns;
            let arrivals = &self.streams[stream as usize];
            let silent = arrivals
                .last_ns
                .is_none_or(|t| now_ns.saturating_sub(t) > gap);
            if silent {
                return Some(Failing {
                    check: ArmingCheck::SensorMissing,
                    detail: match arrivals.last_ns {
                        None => format!("no {} sample received", stream.name()),
                        Some(t) => format!(
                            "no {} sample for {} ms",
                            stream.name(),
                            now_ns.saturating_sub(t) / 1_000_000
                        ),
                    },
                });
            }
            let min = self.min_hz(stream);
            let rate = self.rate_hz(stream, now_ns);
            if measured && rate < min {
                let hint = if stream == Stream::Imu && rate < self.params.step_hz {
                    format!(
                        " (the schedule steps at {:.0} Hz on every IMU sample: set [schedule] physics_hz to the IMU's rate)",
                        self.params.step_hz
                    )
                } else {
                    String::new()
                };
                return Some(Failing {
                    check: ArmingCheck::SensorRateLow,
                    detail: format!(
                        "{} at {rate:.0} Hz, below the {min:.0} Hz it needs{hint}",
                        stream.name()
                    ),
                });
            }
        }
        let p = self.params;
        // Within the requirement; NaN is not.
        let within = |value: f32, limit: f32| value <= limit;
        let gps = self.last_gps?;
        let s = gps.sample;
        let why = if !s.fix_3d {
            Some(format!("GPS fix type {}: no 3-D fix", gps.fix_type))
        } else if gps.satellites < p.req_nsats {
            Some(format!(
                "GPS {} satellites, EKF2_REQ_NSATS is {}",
                gps.satellites, p.req_nsats
            ))
        } else if !within(s.eph, p.req_eph) {
            Some(format!(
                "GPS eph {:.1} m > EKF2_REQ_EPH {:.1} m",
                s.eph, p.req_eph
            ))
        } else if !within(s.epv, p.req_epv) {
            Some(format!(
                "GPS epv {:.1} m > EKF2_REQ_EPV {:.1} m",
                s.epv, p.req_epv
            ))
        } else if !within(s.s_variance, p.req_sacc) {
            Some(format!(
                "GPS speed accuracy {:.2} m/s > EKF2_REQ_SACC {:.2} m/s",
                s.s_variance, p.req_sacc
            ))
        } else {
            None
        };
        why.map(|detail| Failing {
            check: ArmingCheck::GpsNotGood,
            detail,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap is its assertion"
    )]

    use super::*;
    use rtflight_laws::math::Vec3;
    use rtflight_laws::model::GpsSample;

    const MS: u64 = 1_000_000;

    fn good_fix() -> GpsFix {
        GpsFix {
            sample: GpsSample {
                lat: 47.0,
                lon: 8.0,
                alt: 400.0,
                vel_ned: Vec3::zeros(),
                eph: 0.8,
                epv: 1.5,
                s_variance: 0.2,
                fix_3d: true,
            },
            fix_type: 3,
            satellites: 12,
        }
    }

    /// The IMU every `imu_every_us`, the barometer at 50 Hz, the magnetometer at 100 Hz and
    /// the GPS at 5 Hz, from `from` until `until` [ns].
    fn stream(c: &mut SensorChecks, from: u64, until: u64, imu_every_us: u64, fix: GpsFix) {
        let mut t = from;
        while t < until {
            c.arrived(Stream::Imu, t);
            if t % (20 * MS) < imu_every_us * 1000 {
                c.arrived(Stream::Baro, t);
            }
            if t % (10 * MS) < imu_every_us * 1000 {
                c.arrived(Stream::Mag, t);
            }
            if t % (200 * MS) < imu_every_us * 1000 {
                c.gps_fix(fix, t);
            }
            t += imu_every_us * 1000;
        }
    }

    #[test]
    fn a_board_streaming_everything_at_rate_with_a_good_fix_passes() {
        let mut c = SensorChecks::new(SensorCheckParams::default(), 0);
        stream(&mut c, 0, 3_000 * MS, 1250, good_fix());
        let now = 3_000 * MS;
        assert_eq!(c.failing(now, true), None);
        assert!((c.rate_hz(Stream::Imu, now) - 800.0).abs() <= 1.0);
        assert!((c.rate_hz(Stream::Gps, now) - 5.0).abs() <= 1.0);
    }

    #[test]
    fn an_unsynchronised_clock_fails_first() {
        let mut c = SensorChecks::new(SensorCheckParams::default(), 0);
        stream(&mut c, 0, 3_000 * MS, 1250, good_fix());
        assert_eq!(
            c.failing(3_000 * MS, false).unwrap().check,
            ArmingCheck::SensorsNotSynced
        );
    }

    #[test]
    fn a_slow_imu_is_named_with_its_measured_rate() {
        let mut c = SensorChecks::new(SensorCheckParams::default(), 0);
        // 250 Hz: PX4's HIGHRES_IMU at a rate the board could not keep.
        stream(&mut c, 0, 3_000 * MS, 4000, good_fix());
        let f = c.failing(3_000 * MS, true).unwrap();
        assert_eq!(f.check, ArmingCheck::SensorRateLow);
        assert_eq!(
            f.detail,
            "IMU at 250 Hz, below the 700 Hz it needs (the schedule steps at 800 Hz on every IMU sample: set [schedule] physics_hz to the IMU's rate)"
        );
        // A schedule at the IMU's rate passes.
        let mut c = SensorChecks::new(
            SensorCheckParams {
                min_imu_hz: 225.0,
                step_hz: 250.0,
                ..SensorCheckParams::default()
            },
            0,
        );
        stream(&mut c, 0, 3_000 * MS, 4000, good_fix());
        assert_eq!(c.failing(3_000 * MS, true), None);
    }

    #[test]
    fn a_stream_never_seen_or_gone_quiet_is_missing_naming_it() {
        let mut c = SensorChecks::new(SensorCheckParams::default(), 0);
        let mut t = 0;
        while t < 3_000 * MS {
            c.arrived(Stream::Imu, t);
            c.arrived(Stream::Mag, t);
            c.arrived(Stream::Baro, t);
            t += 1250 * 1000;
        }
        let f = c.failing(3_000 * MS, true).unwrap();
        assert_eq!(f.check, ArmingCheck::SensorMissing);
        assert_eq!(f.detail, "no GPS sample received");
        stream(&mut c, 3_000 * MS, 6_000 * MS, 1250, good_fix());
        assert_eq!(c.failing(6_000 * MS, true), None);
        // The board goes quiet: 600 ms later the IMU (checked first) is missing.
        let f = c.failing(6_600 * MS, true).unwrap();
        assert_eq!(f.check, ArmingCheck::SensorMissing);
        assert!(f.detail.starts_with("no IMU sample for 60"), "{}", f.detail);
    }

    #[test]
    fn a_gps_short_of_px4s_requirements_fails_naming_the_parameter() {
        type Spoil = fn(&mut GpsFix);
        let cases: [(Spoil, &str); 5] = [
            (|f| f.sample.fix_3d = false, "no 3-D fix"),
            (|f| f.satellites = 4, "EKF2_REQ_NSATS"),
            (|f| f.sample.eph = 4.0, "EKF2_REQ_EPH"),
            (|f| f.sample.epv = f32::NAN, "EKF2_REQ_EPV"),
            (|f| f.sample.s_variance = 0.9, "EKF2_REQ_SACC"),
        ];
        for (spoil, name) in cases {
            let mut fix = good_fix();
            spoil(&mut fix);
            let mut c = SensorChecks::new(SensorCheckParams::default(), 0);
            stream(&mut c, 0, 3_000 * MS, 1250, fix);
            let f = c.failing(3_000 * MS, true).unwrap();
            assert_eq!(f.check, ArmingCheck::GpsNotGood, "{name}");
            assert!(f.detail.contains(name), "{name}: {}", f.detail);
        }
    }
}
