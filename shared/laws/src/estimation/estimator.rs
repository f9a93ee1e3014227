//! The estimator stage: from IMU, barometer, magnetometer and GPS samples to the estimates
//! the controllers consume — filtered angular velocity and its derivative every IMU sample
//! (PX4 `VehicleAngularVelocity`), attitude (`vehicle_attitude`), local and global position
//! (`vehicle_local_position`, `vehicle_global_position`). Bad samples (NaN, ∞, gated
//! outliers) are rejected and counted, never fused.
//!
//! Every sample is judged first ([`super::sensor_health`]): an implausible one, or one from a
//! stale or out-of-range sensor, is never fused, and each sensor's health is reported.
//!
//! Two filters: PX4's legacy pair (`attitude_estimator_q` and a per-axis position Kalman
//! filter) and the error-state EKF ([`super::ekf`], PX4's EKF2), chosen by
//! [`EstimatorFilter`].

use super::attitude_estimator::{AttitudeEstimator, AttitudeEstimatorParams};
use super::compass_check::CompassGyroCheck;
use super::ekf::FusionCounts;
use super::ekf::{Ekf, EkfParams};
use super::imu_voting::{ImuVote, ImuVoteReport};
use super::position_kf::{Fusion, PositionFilter, PositionFilterParams};
use super::sensor_health::{HealthReport, SensorHealth, SensorRates};
use super::status::{EstimatorStatus, TestRatios, upper_triangle};
use crate::control::filters::{AlphaFilter, LowPassFilter2p};
use crate::geo::MapProjection;
use crate::math::{Euler321, ONE_G, Quat, Vec3, all_finite, rotate_vector};
use crate::model::sensor_faults::FaultySensor;
use crate::model::sensors::ImuSet;
use crate::model::{BaroSample, GpsSample, ImuSample, MagSample};
use serde::{Deserialize, Serialize};

/// The legacy filter's magnetometer heading gate [rad]: 30°, beyond a residual hard iron's
/// few degrees, within a compass mounted wrong or a magnet nearby.
pub const MAG_HEADING_GATE: f32 = 30.0 * core::f32::consts::PI / 180.0;

/// After the heading gate has refused the magnetometer this long, it is taken again [s].
pub const MAG_REJECT_TIMEOUT_S: f64 = 10.0;

/// Time constant of the GPS-derived acceleration used to compensate the accelerometer [s].
const GPS_ACCEL_TIME_CONSTANT: f32 = 0.5;

crate::named_enum! {
    /// Which filter estimates the state (`[estimator] filter`).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum EstimatorFilter: "estimator filter" {
        /// PX4's legacy `attitude_estimator_q` and a per-axis position Kalman filter.
        #[default]
        Complementary => "complementary",
        /// The error-state EKF (PX4's EKF2): biases, delayed fusion, an output predictor.
        Ekf => "ekf",
    }
}

/// Estimator tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorParams {
    /// Which filter runs.
    pub filter: EstimatorFilter,
    /// The EKF's tuning.
    pub ekf: EkfParams,
    /// IMU sample rate [Hz].
    pub imu_rate_hz: f32,
    /// Gyro low-pass cutoff [Hz] (IMU_GYRO_CUTOFF).
    pub gyro_cutoff_hz: f32,
    /// Angular-acceleration (D-term) low-pass cutoff [Hz] (IMU_DGYRO_CUTOFF).
    pub dgyro_cutoff_hz: f32,
    /// Attitude filter tuning.
    pub attitude: AttitudeEstimatorParams,
    /// Position filter tuning.
    pub position: PositionFilterParams,
    /// The sensors' rates, for their health monitors.
    pub sensor_rates: SensorRates,
    /// Declare a sensor that repeats its value stale (off for ideal, noise-free sensors).
    pub stale_check: bool,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            filter: EstimatorFilter::Complementary,
            ekf: EkfParams::default(),
            imu_rate_hz: 800.0,
            gyro_cutoff_hz: 40.0,
            dgyro_cutoff_hz: 20.0,
            attitude: AttitudeEstimatorParams::default(),
            position: PositionFilterParams::default(),
            sensor_rates: SensorRates::default(),
            stale_check: true,
        }
    }
}

/// Filtered body rates (PX4 `vehicle_angular_velocity`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AngularVelocity {
    /// Bias-corrected, low-passed body rates, FRD [rad/s].
    pub xyz: Vec3,
    /// Low-passed angular acceleration, FRD [rad/s²] (for the rate D term).
    pub xyz_derivative: Vec3,
}

/// Attitude estimate (PX4 `vehicle_attitude`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeEstimate {
    /// Body FRD → NED.
    pub q: Quat,
}

impl Default for AttitudeEstimate {
    fn default() -> Self {
        Self {
            q: Quat::identity(),
        }
    }
}

/// Local position estimate (PX4 `vehicle_local_position`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalPosition {
    /// Position, NED from the origin [m].
    pub position: Vec3,
    /// Velocity, NED [m/s].
    pub velocity: Vec3,
    /// Acceleration, NED [m/s²].
    pub acceleration: Vec3,
    /// Heading [rad].
    pub heading: f32,
    /// Horizontal position valid.
    pub xy_valid: bool,
    /// Vertical position valid.
    pub z_valid: bool,
    /// Horizontal velocity valid.
    pub v_xy_valid: bool,
    /// Vertical velocity valid.
    pub v_z_valid: bool,
    /// Origin latitude [deg].
    pub ref_lat: f64,
    /// Origin longitude [deg].
    pub ref_lon: f64,
    /// Origin altitude above mean sea level [m].
    pub ref_alt: f32,
    /// The filter's state resets: what jumped, and by how much.
    pub resets: Resets,
}

/// State reset counters and the last reset's change (PX4 `vehicle_local_position`'s
/// `*_reset_counter` and `delta_*`): a consumer that holds a setpoint in the estimate's frame
/// moves it by the delta when a counter changes, so a reset is not flown as an error.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Resets {
    /// Horizontal position resets.
    pub xy_counter: u8,
    /// The last one's change, north/east [m].
    pub delta_xy: [f32; 2],
    /// Horizontal velocity resets.
    pub vxy_counter: u8,
    /// The last one's change, north/east [m/s].
    pub delta_vxy: [f32; 2],
    /// Vertical position resets.
    pub z_counter: u8,
    /// The last one's change, down [m].
    pub delta_z: f32,
    /// Vertical velocity resets.
    pub vz_counter: u8,
    /// The last one's change, down [m/s].
    pub delta_vz: f32,
    /// Heading resets.
    pub heading_counter: u8,
    /// The last one's change [rad].
    pub delta_heading: f32,
}

impl Resets {
    /// Counts a horizontal position reset by `delta` [m].
    pub fn reset_xy(&mut self, delta: [f32; 2]) {
        self.xy_counter = self.xy_counter.wrapping_add(1);
        self.delta_xy = delta;
    }

    /// Counts a horizontal velocity reset by `delta` [m/s].
    pub fn reset_vxy(&mut self, delta: [f32; 2]) {
        self.vxy_counter = self.vxy_counter.wrapping_add(1);
        self.delta_vxy = delta;
    }

    /// Counts a vertical position reset by `delta` [m].
    pub fn reset_z(&mut self, delta: f32) {
        self.z_counter = self.z_counter.wrapping_add(1);
        self.delta_z = delta;
    }

    /// Counts a vertical velocity reset by `delta` [m/s].
    pub fn reset_vz(&mut self, delta: f32) {
        self.vz_counter = self.vz_counter.wrapping_add(1);
        self.delta_vz = delta;
    }

    /// Counts a heading reset by `delta` [rad].
    pub fn reset_heading(&mut self, delta: f32) {
        self.heading_counter = self.heading_counter.wrapping_add(1);
        self.delta_heading = delta;
    }

    /// What changed from `before` to `self`: each delta where its counter moved, else 0.
    pub fn since(&self, before: &Resets) -> ResetDeltas {
        fn moved<T: Default>(now: u8, then: u8, delta: T) -> T {
            if now != then { delta } else { T::default() }
        }
        ResetDeltas {
            xy: moved(self.xy_counter, before.xy_counter, self.delta_xy),
            vxy: moved(self.vxy_counter, before.vxy_counter, self.delta_vxy),
            z: moved(self.z_counter, before.z_counter, self.delta_z),
            vz: moved(self.vz_counter, before.vz_counter, self.delta_vz),
            heading: moved(
                self.heading_counter,
                before.heading_counter,
                self.delta_heading,
            ),
        }
    }
}

/// The jumps of one estimate against the previous (zero where nothing was reset).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResetDeltas {
    /// Horizontal position [m].
    pub xy: [f32; 2],
    /// Horizontal velocity [m/s].
    pub vxy: [f32; 2],
    /// Vertical position [m].
    pub z: f32,
    /// Vertical velocity [m/s].
    pub vz: f32,
    /// Heading [rad].
    pub heading: f32,
}

impl ResetDeltas {
    /// The position jump, NED [m].
    pub fn position(&self) -> Vec3 {
        Vec3::new(self.xy[0], self.xy[1], self.z)
    }

    /// The velocity jump, NED [m/s].
    pub fn velocity(&self) -> Vec3 {
        Vec3::new(self.vxy[0], self.vxy[1], self.vz)
    }

    /// Nothing was reset.
    pub fn is_none(&self) -> bool {
        *self == ResetDeltas::default()
    }
}

impl Default for LocalPosition {
    fn default() -> Self {
        Self {
            position: Vec3::repeat(f32::NAN),
            velocity: Vec3::repeat(f32::NAN),
            acceleration: Vec3::repeat(f32::NAN),
            heading: f32::NAN,
            xy_valid: false,
            z_valid: false,
            v_xy_valid: false,
            v_z_valid: false,
            ref_lat: f64::NAN,
            ref_lon: f64::NAN,
            ref_alt: f32::NAN,
            resets: Resets::default(),
        }
    }
}

/// Global position estimate (PX4 `vehicle_global_position`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GlobalPosition {
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Altitude above mean sea level [m].
    pub alt: f32,
    /// The estimate is usable.
    pub valid: bool,
}

impl Default for GlobalPosition {
    fn default() -> Self {
        Self {
            lat: f64::NAN,
            lon: f64::NAN,
            alt: f32::NAN,
            valid: false,
        }
    }
}

/// Counters of rejected input (telemetry).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EstimatorCounters {
    /// IMU samples with NaN or ∞ (skipped).
    pub imu_rejected: u32,
    /// Magnetometer samples with NaN or ∞.
    pub mag_rejected: u32,
    /// GPS position axes rejected as non-finite.
    pub gps_pos_non_finite: u32,
    /// GPS position axes rejected by the innovation gate.
    pub gps_pos_outliers: u32,
    /// GPS velocity axes rejected as non-finite.
    pub gps_vel_non_finite: u32,
    /// GPS velocity axes rejected by the innovation gate.
    pub gps_vel_outliers: u32,
    /// Barometer samples rejected as non-finite.
    pub baro_non_finite: u32,
    /// Barometer samples rejected by the innovation gate.
    pub baro_outliers: u32,
}

/// The sensor samples of one IMU step; `None` where the sensor produced nothing new.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorInput {
    /// The IMU sample's time [ns] (the others arrived with it).
    pub time_ns: u64,
    /// Every IMU's sample (voted on when there is more than one: [`super::imu_voting`]).
    pub imu: ImuSet,
    /// New barometer sample.
    pub baro: Option<BaroSample>,
    /// New magnetometer sample.
    pub mag: Option<MagSample>,
    /// New GPS fix.
    pub gps: Option<GpsSample>,
}

impl EstimatorInput {
    /// The samples a sensor model produced at `time_ns`.
    pub fn from_readings(time_ns: u64, r: &crate::model::SensorReadings) -> Self {
        Self {
            time_ns,
            imu: r.imu,
            baro: r.baro,
            mag: r.mag,
            gps: r.gps,
        }
    }
}

/// The samples of one step once judged: the voted IMU sample, and only what may be fused.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Screened {
    time_ns: u64,
    imu: ImuSample,
    baro: Option<BaroSample>,
    mag: Option<MagSample>,
    gps: Option<GpsSample>,
}

/// What the estimator produced at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EstimatorOutput {
    /// Every IMU step.
    pub angular_velocity: AngularVelocity,
    /// Current attitude.
    pub attitude: AttitudeEstimate,
    /// Current local position.
    pub local_position: LocalPosition,
    /// Current global position.
    pub global_position: GlobalPosition,
    /// Each sensor's health (`None`: healthy), in [`FaultySensor::ALL`] order; the gyro's
    /// and the accelerometer's are those of the instance voted for.
    pub health: HealthReport,
    /// The IMU vote.
    pub imu_vote: ImuVoteReport,
}

/// Attitude filter + position filter + gyro filtering.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Estimator {
    params: EstimatorParams,
    attitude: AttitudeEstimator,
    position: Option<(PositionFilter, MapProjection, f32)>,
    baro_offset: Option<f32>,
    gyro_lpf: LowPassFilter2p<Vec3>,
    dgyro_lpf: LowPassFilter2p<Vec3>,
    last_gyro: Option<Vec3>,
    last_accel: Vec3,
    last_mag: Option<Vec3>,
    gps_accel: AlphaFilter<Vec3>,
    last_gps_vel: Option<(Vec3, f32)>,
    accel_ned: Vec3,
    counters: EstimatorCounters,
    output: EstimatorOutput,
    /// The EKF, when it is the filter.
    ekf: Option<Ekf>,
    health: SensorHealth,
    vote: ImuVote,
    /// The compass against the voted gyro.
    compass: CompassGyroCheck,
    /// The EKF's fusion counts at the last step (their change is the gates' verdict).
    last_counts: FusionCounts,
    /// When the complementary pair last fused a GPS position [ns].
    last_gps_fused_ns: Option<u64>,
    /// Since when the legacy heading gate has refused the magnetometer [ns].
    mag_refused_since_ns: Option<u64>,
    /// The magnetometer is taken again after a long refusal, until the heading agrees.
    mag_retaken: bool,
    /// The legacy filter's last magnetometer heading innovation [rad].
    mag_heading_innovation: f32,
}

impl Estimator {
    /// An uninitialised estimator.
    pub fn new(params: EstimatorParams) -> Self {
        Self {
            params,
            attitude: AttitudeEstimator::new(params.attitude),
            position: None,
            baro_offset: None,
            gyro_lpf: LowPassFilter2p::new(params.imu_rate_hz, params.gyro_cutoff_hz),
            dgyro_lpf: LowPassFilter2p::new(params.imu_rate_hz, params.dgyro_cutoff_hz),
            last_gyro: None,
            last_accel: Vec3::new(0.0, 0.0, -ONE_G),
            last_mag: None,
            // GPS velocity differences are noisy (σ_v·√2 / 0.1 s at 10 Hz); smooth them over
            // half a second before they correct the accelerometer.
            gps_accel: AlphaFilter::new(),
            last_gps_vel: None,
            accel_ned: Vec3::zeros(),
            counters: EstimatorCounters::default(),
            output: EstimatorOutput::default(),
            ekf: (params.filter == EstimatorFilter::Ekf).then(|| Ekf::new(params.ekf)),
            health: SensorHealth::new(params.sensor_rates, params.stale_check),
            vote: ImuVote::new(params.sensor_rates, params.stale_check),
            compass: CompassGyroCheck::default(),
            last_counts: FusionCounts::default(),
            last_gps_fused_ns: None,
            mag_refused_since_ns: None,
            mag_retaken: false,
            mag_heading_innovation: f32::NAN,
        }
    }

    /// The EKF, when it is the filter.
    pub fn ekf(&self) -> Option<&Ekf> {
        self.ekf.as_ref()
    }

    /// Rejection counters.
    pub fn counters(&self) -> EstimatorCounters {
        self.counters
    }

    /// One IMU step of `dt` [s]: the samples judged, the filter run on those that may be
    /// fused, the sensors' health updated.
    pub fn update(&mut self, input: &EstimatorInput, dt: f32) -> EstimatorOutput {
        let screened = self.screen(input, dt);
        self.update_filter(&screened, dt);
        self.gate_verdicts(&screened);
        self.output.health = self.health.update(input.time_ns);
        self.output
    }

    /// The vote over the IMUs: the sample to use, and a failover told to the EKF, whose bias
    /// estimate was of the old instance (PX4 `EKF2::Run` on a new device id), and to the
    /// compass check, whose rotation was the old gyro's.
    fn vote(&mut self, time_ns: u64, imus: &ImuSet) -> ImuSample {
        let before = [self.vote.gyro.selected(), self.vote.accel.selected()];
        let sample = self.vote.select(time_ns, imus);
        let (gyro, accel) = (&self.vote.gyro, &self.vote.accel);
        let (gyro_changed, accel_changed) =
            (gyro.selected() != before[0], accel.selected() != before[1]);
        if gyro_changed {
            self.compass.reset();
        }
        if let Some(ekf) = self.ekf.as_mut() {
            if gyro_changed {
                ekf.reset_gyro_bias();
            }
            if accel_changed {
                ekf.reset_accel_bias();
            }
        }
        self.output.imu_vote = ImuVoteReport {
            count: imus.count() as u8,
            gyro_selected: gyro.selected() as u8,
            accel_selected: accel.selected() as u8,
            gyro_health: gyro.health(),
            accel_health: accel.health(),
            gyro_inconsistency: gyro.inconsistency(),
            accel_inconsistency: accel.inconsistency(),
            switches: [gyro.switches(), accel.switches()],
        };
        sample
    }

    /// The samples that may be fused: the IMU's the vote chose; a GPS sample without a fix
    /// is none; a finite sample the health monitor refuses is dropped (the IMU's half set to
    /// NaN); a non-finite one goes on, to be counted and rejected as before, and is a missed
    /// sample to the monitor (one fewer in its rate, no value to judge).
    fn screen(&mut self, input: &EstimatorInput, dt: f32) -> Screened {
        let t = input.time_ns;
        let imu = self.vote(t, &input.imu);
        let h = &mut self.health;
        let mut out = Screened {
            time_ns: t,
            imu,
            baro: input.baro,
            mag: input.mag,
            gps: input.gps,
        };
        let mut judge = |sensor: FaultySensor, v: &Vec3| {
            let monitor = h.monitor(sensor);
            if all_finite(v) {
                monitor.sample(t, v)
            } else {
                monitor.missed();
                true
            }
        };
        if !judge(FaultySensor::Gyro, &imu.gyro) {
            out.imu.gyro = Vec3::repeat(f32::NAN);
        }
        if !judge(FaultySensor::Accel, &imu.accel) {
            out.imu.accel = Vec3::repeat(f32::NAN);
        }
        self.compass.rotate(&out.imu.gyro, dt);
        let compass = &mut self.compass;
        out.mag = input.mag.filter(|m| {
            let fusable = judge(FaultySensor::Mag, &m.field);
            // Judged only on samples the monitor lets through (a stale compass turns nowhere).
            fusable && compass.sample(t, &m.field)
        });
        out.baro = input
            .baro
            .filter(|b| judge(FaultySensor::Baro, &Vec3::new(b.altitude, 0.0, 0.0)));
        out.gps = input.gps.filter(|g| {
            let position_finite = g.lat.is_finite() && g.lon.is_finite() && g.alt.is_finite();
            let v = horizontal_if_no_vertical(g.vel_ned);
            if g.fix_3d && position_finite {
                judge(FaultySensor::Gps, &v)
            } else {
                // No fix, or none to give: one sample fewer.
                judge(FaultySensor::Gps, &Vec3::repeat(f32::NAN));
                g.fix_3d
            }
        });
        self.health
            .monitor(FaultySensor::Mag)
            .set_inconsistent(self.compass.inconsistent());
        out
    }

    /// The filter's gates' verdicts on the samples of this step, for the monitors.
    fn gate_verdicts(&mut self, input: &Screened) {
        let t = input.time_ns;
        let Some(ekf) = self.ekf.as_ref() else {
            return;
        };
        let (now, before) = (ekf.counts, self.last_counts);
        for (sensor, fused, rejected) in [
            (
                FaultySensor::Gps,
                now.gps_fused > before.gps_fused,
                now.gps_rejected > before.gps_rejected,
            ),
            (
                FaultySensor::Baro,
                now.baro_fused > before.baro_fused,
                now.baro_rejected > before.baro_rejected,
            ),
            (
                FaultySensor::Mag,
                now.mag_fused > before.mag_fused,
                now.mag_rejected > before.mag_rejected,
            ),
        ] {
            if fused || rejected {
                self.health.monitor(sensor).gate(t, fused);
            }
        }
        self.last_counts = now;
    }

    fn update_filter(&mut self, input: &Screened, dt: f32) {
        let imu_ok = all_finite(&input.imu.gyro) && all_finite(&input.imu.accel);
        if !imu_ok {
            self.counters.imu_rejected += 1;
        }
        if self.ekf.is_some() {
            self.update_ekf(input, dt, imu_ok);
            return;
        }
        if let Some(mag) = input.mag {
            if !(all_finite(&mag.field) && mag.field.norm() > 0.0) {
                self.counters.mag_rejected += 1;
            } else if self.attitude.initialized() {
                // A field refused for MAG_REJECT_TIMEOUT_S on end is taken again: a heading
                // that drifted on the gyro alone must come back to the compass.
                // It is taken until the heading agrees with it again.
                let refused_long = self.mag_refused_since_ns.is_some_and(|since| {
                    input.time_ns.saturating_sub(since) as f64 >= MAG_REJECT_TIMEOUT_S * 1e9
                });
                self.mag_heading_innovation = self.mag_heading_innovation(&mag.field);
                let plausible = self.mag_heading_innovation.abs() <= MAG_HEADING_GATE;
                self.mag_retaken = (self.mag_retaken || refused_long) && !plausible;
                let accepted = plausible || self.mag_retaken;
                self.mag_refused_since_ns = if accepted {
                    None
                } else {
                    Some(self.mag_refused_since_ns.unwrap_or(input.time_ns))
                };
                self.health
                    .monitor(FaultySensor::Mag)
                    .gate(input.time_ns, accepted);
                if accepted {
                    self.last_mag = Some(mag.field);
                } else {
                    // Not fused: the heading goes on from the gyro.
                    self.counters.mag_rejected += 1;
                    self.last_mag = None;
                }
            } else {
                self.last_mag = Some(mag.field);
            }
        }
        // As attitude_estimator_q: every update corrects with the latest magnetometer sample.
        let mag_now = self.last_mag;
        if !self.attitude.initialized()
            && let (true, Some(mag)) = (imu_ok, self.last_mag)
        {
            self.attitude.initialize(&input.imu.accel, &mag);
        }
        if let Some(gps) = input.gps {
            self.gps_acceleration(&gps);
        }
        if imu_ok && self.attitude.initialized() {
            self.last_accel = input.imu.accel;
            let gps_accel = self.gps_accel.state();
            self.attitude.update(
                &input.imu.gyro,
                &input.imu.accel,
                mag_now.as_ref(),
                &gps_accel,
                dt,
            );
            self.filter_rates(&input.imu.gyro, dt);
        }
        let q = self.attitude.attitude();
        self.accel_ned = rotate_vector(&q, &self.last_accel) + Vec3::new(0.0, 0.0, ONE_G);
        self.update_position(input, dt);
        self.output.attitude = AttitudeEstimate { q };
    }

    /// The EKF's step: the samples in, the output predictor's state out (PX4 `EKF2::Run` and
    /// `PublishLocalPosition`).
    fn update_ekf(&mut self, input: &Screened, dt: f32, imu_ok: bool) {
        let Some(ekf) = self.ekf.as_mut() else {
            return;
        };
        let t = input.time_ns;
        if let Some(mag) = input.mag {
            if all_finite(&mag.field) && mag.field.norm() > 0.0 {
                ekf.push_mag(t, &mag);
            } else {
                self.counters.mag_rejected += 1;
            }
        }
        if let Some(baro) = input.baro {
            if baro.altitude.is_finite() {
                ekf.push_baro(t, &baro);
            } else {
                self.counters.baro_non_finite += 1;
            }
        }
        if let Some(gps) = input.gps {
            ekf.push_gps(t, &gps);
        }
        if !imu_ok {
            return;
        }
        ekf.push_imu(t, dt, &input.imu);
        let bias = ekf.gyro_bias();
        let out = ekf.output();
        let counts = ekf.counts;
        self.counters.gps_pos_outliers = counts.gps_rejected;
        self.counters.baro_outliers = counts.baro_rejected;
        self.filter_rates_with_bias(&input.imu.gyro, &bias, dt);
        self.output.attitude = AttitudeEstimate { q: out.q };
        let (ref_lat, ref_lon, ref_alt) = out.origin.unwrap_or((f64::NAN, f64::NAN, f32::NAN));
        self.output.local_position = LocalPosition {
            position: out.position,
            velocity: out.velocity,
            acceleration: out.acceleration,
            heading: Euler321::from_quat(&out.q).yaw,
            xy_valid: out.xy_valid,
            z_valid: out.z_valid,
            v_xy_valid: out.xy_valid,
            v_z_valid: out.z_valid,
            ref_lat,
            ref_lon,
            ref_alt,
            resets: out.resets,
        };
        self.output.global_position = match out.origin {
            Some((lat0, lon0, alt0)) => {
                let (lat, lon) = MapProjection::new(lat0, lon0)
                    .reproject(f64::from(out.position.x), f64::from(out.position.y));
                GlobalPosition {
                    lat,
                    lon,
                    alt: alt0 - out.position.z,
                    valid: out.xy_valid && out.z_valid,
                }
            }
            None => GlobalPosition::default(),
        };
    }

    /// The legacy filter's heading gate (attitude_estimator_q has none; EKF2_HDG_GATE plays
    /// this role in the EKF): the field, levelled by the current attitude, must point within
    /// [`MAG_HEADING_GATE`] of the declination. Its innovation [rad].
    fn mag_heading_innovation(&self, field: &Vec3) -> f32 {
        let ned = rotate_vector(&self.attitude.attitude(), field);
        let heading = ned.y.atan2(ned.x);
        crate::math::wrap_pi(heading - self.params.attitude.mag_declination)
    }

    /// The filter's report of itself (see [`EstimatorStatus`]).
    pub fn status(&self) -> EstimatorStatus {
        if let Some(ekf) = &self.ekf {
            return EstimatorStatus {
                imu_vote: self.output.imu_vote,
                ..ekf.status()
            };
        }
        let mut status = EstimatorStatus {
            filter: EstimatorFilter::Complementary,
            gps_fusing: self.last_gps_fused_ns.is_some(),
            imu_vote: self.output.imu_vote,
            ..EstimatorStatus::default()
        };
        let q = self.attitude.attitude();
        status.states[..4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        let bias = -self.attitude.gyro_bias_correction();
        status.states[10..13].copy_from_slice(bias.as_slice());
        status.test_ratios.mag = (self.mag_heading_innovation / MAG_HEADING_GATE).powi(2);
        status.innovations.heading = self.mag_heading_innovation;
        if let Some((filter, ..)) = &self.position {
            let (p, v) = (filter.position(), filter.velocity());
            for i in 0..3 {
                status.states[4 + i] = v[i] as f32;
                status.states[7 + i] = p[i] as f32;
            }
            status.states[15] = filter.accel_bias_down() as f32;
            let m = filter.pos_vel_covariance();
            for i in 0..3 {
                status.variances[3 + i] = m[(3 + i, 3 + i)];
                status.variances[6 + i] = m[(i, i)];
            }
            status.pos_vel_covariance = upper_triangle(&m);
            let [pos, vel, baro, hgt] = filter.test_ratios().map(|r| r as f32);
            status.test_ratios = TestRatios {
                gps_pos: pos,
                gps_vel: vel,
                gps_hgt: hgt,
                baro,
                ..status.test_ratios
            };
            let ([gps_pos, gps_vel], baro_innovation) = filter.innovations();
            let f = |x: f64| x as f32;
            status.innovations.gps_hpos = [f(gps_pos[0]), f(gps_pos[1])];
            status.innovations.gps_vpos = f(gps_pos[2]);
            status.innovations.gps_hvel = [f(gps_vel[0]), f(gps_vel[1])];
            status.innovations.gps_vvel = f(gps_vel[2]);
            status.innovations.baro_vpos = f(baro_innovation);
        }
        status
    }

    fn filter_rates(&mut self, gyro: &Vec3, dt: f32) {
        let correction = self.attitude.gyro_bias_correction();
        self.filter_rates_with_bias(gyro, &(-correction), dt);
    }

    /// Low-passed rates and their derivative of `gyro` less `bias`.
    fn filter_rates_with_bias(&mut self, gyro: &Vec3, bias: &Vec3, dt: f32) {
        let raw = gyro - bias;
        let rates = self.gyro_lpf.apply(raw);
        let accel_raw = match self.last_gyro {
            Some(prev) if dt > 0.0 => (raw - prev) / dt,
            _ => Vec3::zeros(),
        };
        self.last_gyro = Some(raw);
        let derivative = self.dgyro_lpf.apply(accel_raw);
        self.output.angular_velocity = AngularVelocity {
            xyz: rates,
            xyz_derivative: derivative,
        };
    }

    /// Vehicle acceleration from successive GPS velocities (attitude_estimator_q ATT_ACC_COMP).
    fn gps_acceleration(&mut self, gps: &GpsSample) {
        let vel = horizontal_if_no_vertical(gps.vel_ned);
        if !all_finite(&vel) {
            return;
        }
        if let Some((prev, age)) = self.last_gps_vel
            && age > 0.0
        {
            let a = (vel - prev) / age;
            if all_finite(&a) {
                self.gps_accel.set_parameters(age, GPS_ACCEL_TIME_CONSTANT);
                self.gps_accel.update(a);
            }
        }
        self.last_gps_vel = Some((vel, 0.0));
    }

    fn update_position(&mut self, input: &Screened, dt: f32) {
        if let Some((_, age)) = self.last_gps_vel.as_mut() {
            *age += dt;
        }
        if self.position.is_none()
            && let Some(gps) = input.gps
        {
            self.initialize_position(&gps);
        }
        let Some((filter, projection, ref_alt)) = self.position.as_mut() else {
            return;
        };
        let a = self.accel_ned;
        let (mut gps_verdict, mut baro_verdict) = (None, None);
        filter.predict(
            [f64::from(a.x), f64::from(a.y), f64::from(a.z)],
            f64::from(dt),
        );
        if let Some(gps) = input.gps {
            let (north, east) = projection.project(gps.lat, gps.lon);
            let down = f64::from(*ref_alt - gps.alt);
            let pos = filter.fuse_gps_position(
                [north, east, down],
                f64::from(gps.eph),
                f64::from(gps.epv),
            );
            count(
                &pos,
                &mut self.counters.gps_pos_non_finite,
                &mut self.counters.gps_pos_outliers,
            );
            gps_verdict = verdict(&pos);
            let v = gps.vel_ned;
            let vel = filter.fuse_gps_velocity(
                [f64::from(v.x), f64::from(v.y), f64::from(v.z)],
                f64::from(gps.s_variance),
            );
            // A receiver without vertical speed (NaN down) fuses the horizontal only; its
            // missing axis is no fault.
            let fused = if v.z.is_nan() && v.x.is_finite() && v.y.is_finite() {
                &vel[..2]
            } else {
                &vel[..]
            };
            count(
                fused,
                &mut self.counters.gps_vel_non_finite,
                &mut self.counters.gps_vel_outliers,
            );
        }
        if let Some(baro) = input.baro {
            if self.baro_offset.is_none() && baro.altitude.is_finite() {
                // Height of the origin as the barometer sees it.
                let p = filter.position();
                self.baro_offset = Some(baro.altitude + p[2] as f32);
            }
            if let Some(offset) = self.baro_offset {
                let down = f64::from(offset - baro.altitude);
                let r = filter.fuse_baro(down);
                count(
                    &[r],
                    &mut self.counters.baro_non_finite,
                    &mut self.counters.baro_outliers,
                );
                baro_verdict = verdict(&[r]);
            }
        }
        let t = input.time_ns;
        if gps_verdict == Some(true) {
            self.last_gps_fused_ns = Some(t);
        }
        // Dead reckoning ends after EKF2_NOAID_TOUT without a fused GPS position, as the EKF's.
        let timeout = (f64::from(self.params.ekf.noaid_timeout) * 1e9) as u64;
        let xy_valid = self
            .last_gps_fused_ns
            .is_none_or(|last| t.saturating_sub(last) <= timeout);
        let p = filter.position();
        let v = filter.velocity();
        let bias = filter.accel_bias_down() as f32;
        let q = self.attitude.attitude();
        let position = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
        let (lat, lon) = projection.reproject(p[0], p[1]);
        self.output.local_position = LocalPosition {
            position,
            velocity: Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32),
            acceleration: a - Vec3::new(0.0, 0.0, bias),
            heading: Euler321::from_quat(&q).yaw,
            xy_valid,
            z_valid: true,
            v_xy_valid: xy_valid,
            v_z_valid: true,
            ref_lat: projection.ref_lat(),
            ref_lon: projection.ref_lon(),
            ref_alt: *ref_alt,
            resets: Resets::default(),
        };
        self.output.global_position = GlobalPosition {
            lat,
            lon,
            alt: *ref_alt - position.z,
            valid: xy_valid,
        };
        for (sensor, accepted) in [
            (FaultySensor::Gps, gps_verdict),
            (FaultySensor::Baro, baro_verdict),
        ] {
            if let Some(accepted) = accepted {
                self.health.monitor(sensor).gate(t, accepted);
            }
        }
    }

    fn initialize_position(&mut self, gps: &GpsSample) {
        let v = horizontal_if_no_vertical(gps.vel_ned);
        let finite =
            gps.lat.is_finite() && gps.lon.is_finite() && gps.alt.is_finite() && all_finite(&v);
        if !gps.fix_3d || !finite {
            return;
        }
        let projection = MapProjection::new(gps.lat, gps.lon);
        let filter = PositionFilter::new(
            self.params.position,
            [0.0, 0.0, 0.0],
            [f64::from(v.x), f64::from(v.y), f64::from(v.z)],
            f64::from(gps.eph.max(self.params.position.gps_pos_noise)),
            f64::from(gps.s_variance.max(self.params.position.gps_vel_noise)),
        );
        self.position = Some((filter, projection, gps.alt));
    }
}

/// A GPS velocity whose unknown vertical speed (NaN) is taken as 0, for what needs all three
/// axes (the acceleration estimate, the filter's start); any other value as it is.
fn horizontal_if_no_vertical(v: Vec3) -> Vec3 {
    if v.z.is_nan() {
        Vec3::new(v.x, v.y, 0.0)
    } else {
        v
    }
}

/// A gate's verdict on one sample's axes: accepted unless an axis was an outlier; `None` when
/// nothing finite was tested.
fn verdict(results: &[Fusion]) -> Option<bool> {
    let tested = results.iter().any(|r| *r != Fusion::RejectedNonFinite);
    tested.then(|| !results.contains(&Fusion::RejectedOutlier))
}

fn count(results: &[Fusion], non_finite: &mut u32, outliers: &mut u32) {
    for r in results {
        match r {
            Fusion::Accepted => {}
            Fusion::RejectedNonFinite => *non_finite += 1,
            Fusion::RejectedOutlier => *outliers += 1,
        }
    }
}

#[cfg(test)]
mod tests;
