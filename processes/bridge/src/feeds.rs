//! What the board and iio sources share: the arming checks' parameters from `[sensors]`,
//! and the GPS from gpsd (`[sensors.gps] source = "gpsd"`).

use rtflight_config::{Config, ConfigError};
use rtflight_devices::gpsd::GpsdClient;
use rtflight_laws::stages::ArmingCheck;
use rtflight_link::sensor_checks::{SensorCheckParams, SensorChecks};
use rtflight_link::sensor_stream::GpsFix;
use rtflight_runtime::clock::monotonic_ns;

/// The sensor checks' limits (`[sensors]`, PX4's `EKF2_REQ_*`) for a schedule stepping at
/// `physics_hz`.
pub fn check_params(config: &Config, physics_hz: u32) -> SensorCheckParams {
    let s = &config.sensors;
    SensorCheckParams {
        min_imu_hz: if s.min_imu_hz > 0.0 {
            s.min_imu_hz
        } else {
            0.9 * physics_hz as f32
        },
        step_hz: physics_hz as f32,
        min_baro_hz: s.min_baro_mag_hz,
        min_mag_hz: s.min_baro_mag_hz,
        min_gps_hz: s.min_gps_hz,
        max_gap_ns: u64::from(s.max_gap_ms) * 1_000_000,
        req_eph: s.EKF2_REQ_EPH,
        req_epv: s.EKF2_REQ_EPV,
        req_sacc: s.EKF2_REQ_SACC,
        req_nsats: s.EKF2_REQ_NSATS as u8,
    }
}

/// The arming check a source judges at most every `period_ns`, printed when it changes.
pub struct Judge {
    period_ns: u64,
    next_ns: u64,
    failing: ArmingCheck,
    reported: Option<ArmingCheck>,
    /// What a pass is printed as.
    pass: &'static str,
}

impl Judge {
    /// A judge that has judged nothing (a sensor is missing until the first judgement).
    pub fn new(period_ns: u64, now: u64, pass: &'static str) -> Self {
        Self {
            period_ns,
            next_ns: now,
            failing: ArmingCheck::SensorMissing,
            reported: None,
            pass,
        }
    }

    /// The current check; `judge` is asked for a new one once a period (a failing check
    /// formats its detail: not on every step).
    pub fn check(
        &mut self,
        now: u64,
        judge: impl FnOnce() -> (ArmingCheck, String),
    ) -> ArmingCheck {
        if now < self.next_ns {
            return self.failing;
        }
        self.next_ns = now + self.period_ns;
        let (check, detail) = judge();
        if self.reported != Some(check) {
            if check == ArmingCheck::Pass {
                eprintln!("rtflight-bridge: {}", self.pass);
            } else if !detail.is_empty() {
                eprintln!("rtflight-bridge: arming check {}: {detail}", check.name());
            }
            self.reported = Some(check);
        }
        self.failing = check;
        check
    }

    /// The last judgement.
    pub fn failing(&self) -> ArmingCheck {
        self.failing
    }
}

/// gpsd's fixes, fed to the checks and into the step.
pub struct GpsdFeed {
    client: GpsdClient,
}

impl GpsdFeed {
    /// Starts reading gpsd at `[sensors.gps] gpsd`.
    pub fn open(config: &Config) -> Result<Self, String> {
        let address = config
            .gpsd_address()
            .map_err(|e: ConfigError| e.to_string())?;
        Ok(Self {
            client: GpsdClient::spawn(&address, monotonic_ns)?,
        })
    }

    /// The fix read since the last step, given to `checks`; the estimator's sample when it
    /// is a fix at all.
    pub fn take(&self, checks: &mut SensorChecks) -> Option<rtflight_laws::model::GpsSample> {
        let (fix, arrived): (GpsFix, u64) = self.client.take()?;
        checks.gps_fix(fix, arrived);
        (fix.fix_type >= 2).then_some(fix.sample)
    }

    /// The closing line's part.
    pub fn describe(&self) -> String {
        let c = self.client.counts();
        format!(
            "gpsd at {}: {} reports, {} fixes ({} completed later), {} not used{}, {} connects, {} disconnects",
            self.client.address(),
            c.reports,
            c.fixes,
            c.updates,
            c.rejected,
            c.last_rejection
                .map_or(String::new(), |r| format!(" (last: {r})")),
            c.connects,
            c.disconnects
        )
    }
}
