//! An error-state extended Kalman filter: attitude, velocity, position, gyro and accelerometer
//! biases, earth and body magnetic fields (Solà, "Quaternion kinematics for the error-state
//! Kalman filter", 2017, §5–7, with the attitude error in the body frame; PX4 EKF2,
//! `src/modules/ekf2/EKF/`, for its structure, parameters and behaviour).
//!
//! - **Prediction** on IMU delta angles and delta velocities accumulated over EKF2_PREDICT_US
//!   (10 ms). The sums queue up and the filter runs EKF2_DELAY_MAX behind: it predicts with
//!   the oldest, then fuses every observation whose time (its sample time less the sensor's
//!   EKF2_*_DELAY) it has reached — the **delayed fusion horizon**.
//! - The **output predictor** ([`output_predictor`]) gives the current state at IMU rate.
//! - **Fusion** one scalar at a time: GPS north/east position and NED velocity, barometric
//!   height and GPS height, the 3-axis magnetometer. Each sensor's observations pass its **innovation gate**
//!   together: a test ratio innov² / (gate² · S) above 1 on any axis rejects them all
//!   (EKF2_GPS_P_GATE, _V_GATE, _BARO_GATE, _MAG_GATE).
//! - **The magnetometer** (EKF2_MAG_TYPE, PX4 `mag_control.cpp`): `automatic` fuses its
//!   heading on the ground (the field rotated by the attitude, against EKF2_MAG_DECL, with
//!   EKF2_HEAD_NOISE through EKF2_HDG_GATE) and the 3-axis field once the vehicle is
//!   [`IN_AIR_HEIGHT`] above where it stood, where the body field (hard iron) becomes
//!   observable; `heading` and `3d` fuse one way always.
//! - **Alignment:** tilt from the averaged accelerometer, heading from the magnetometer and
//!   EKF2_MAG_DECL; the earth field from that attitude.
//! - **GPS** fusion starts once the receiver has met EKF2_REQ_EPH, _EPV and _SACC for
//!   EKF2_REQ_GPS_H, and sets the local origin there. Without fused horizontal aiding for
//!   EKF2_NOAID_TOUT the horizontal position is invalid (dead reckoning until then); GPS that
//!   comes back, or that the gate has rejected for as long, **resets** position and velocity
//!   to it, counted with the deltas (`vehicle_local_position`'s `xy_reset_counter`,
//!   `delta_xy`, `vxy_reset_counter`, `delta_vxy`).
//! - Without horizontal aiding a fixed-position observation of EKF2_NOAID_NOISE bounds the
//!   velocity and tilt (`fuseFakePosition`).
//!
//! - **The GPS's correlated error** (no PX4 counterpart): a receiver's fixes wander together
//!   (multipath, atmosphere), so averaging them does not remove it. Three states model it as
//!   a first-order Gauss–Markov process (σ `gps_correlated_error`, time constant
//!   `gps_correlated_error_tau`; Brown & Hwang, "Introduction to Random Signals and Applied
//!   Kalman Filtering", §8.4): a fix measures position plus that error. The position's
//!   uncertainty then never drops below what the wander leaves, and a wandering fix moves
//!   the position without dragging velocity and attitude with it. σ = 0 is PX4's model.
//! - **Height** (PX4 `EKF2_HGT_REF` = GNSS, `HeightBiasEstimator`): the GPS altitude is the
//!   reference and the barometer measures height plus an offset, a random-walk state
//!   (PX4's `baro_bias_nsd`). Until the origin the barometer's first sample is the height's
//!   zero; at the origin the height takes the GPS's frame, whose offset from the
//!   barometer's is as uncertain as the GPS's vertical error, and the covariance says so
//!   ([`Ekf::take_gps_height_frame`]) — the barometer then gives the changes of height, the
//!   GPS its absolute value. A barometer the gate has refused for EKF2_NOAID_TOUT has its
//!   offset reset to it; a GPS height refused as long resets the height (counted,
//!   `z_reset_counter`, `delta_z`), as a GPS position does.
//!
//! Error-state order (25): δθ (body), δv, δp (NED), δb_g, δb_a (body), δm_I (NED), δm_B
//! (body), δe_gps (NED), δb_baro. Pure, fixed size, f32 as PX4 runs it; the covariance is
//! kept symmetric with its variances positive.

pub mod output_predictor;
pub mod ring;

use super::estimator::Resets;
use super::status::{EstimatorStatus, Innovations, STATE_COUNT, TestRatios, upper_triangle};
use crate::geo::MapProjection;
use crate::math::{
    Mat3, ONE_G, Quat, Vec3, dcm_from_quat, quat_from_euler321, quat_normalized, wrap_pi,
};
use crate::model::{BaroSample, GpsSample, ImuSample, MagSample};
use nalgebra::{SMatrix, SVector};
use output_predictor::{OutputPredictor, quat_from_rotation_vector};
use ring::Ring;
use serde::{Deserialize, Serialize};

/// Error-state dimension.
pub const STATES: usize = 25;
type Cov = SMatrix<f32, STATES, STATES>;
type Row = SVector<f32, STATES>;

const THETA: usize = 0;
const VEL: usize = 3;
const POS: usize = 6;
const GYRO_BIAS: usize = 9;
const ACCEL_BIAS: usize = 12;
const MAG_EARTH: usize = 15;
const MAG_BODY: usize = 18;
const GPS_ERROR: usize = 21;
const BARO_BIAS: usize = 24;

/// IMU deltas queued: EKF2_DELAY_MAX / EKF2_PREDICT_US (20) with room.
pub const IMU_QUEUE: usize = 24;
/// GPS fixes queued (10 Hz over EKF2_DELAY_MAX, with room).
pub const GPS_QUEUE: usize = 8;
/// Barometer samples queued (50 Hz over EKF2_DELAY_MAX, with room).
pub const BARO_QUEUE: usize = 16;
/// Magnetometer samples queued (100 Hz over EKF2_DELAY_MAX, with room).
pub const MAG_QUEUE: usize = 24;
/// IMU samples averaged for the tilt alignment (0.1 s at 800 Hz).
const ALIGN_IMU_SAMPLES: u32 = 80;
/// Magnetometer samples averaged for the heading alignment.
const ALIGN_MAG_SAMPLES: u32 = 5;
/// How far above the lowest height it has estimated the vehicle must be for the automatic
/// magnetometer fusion to use all three axes [m] (PX4 `Ekf::checkHaglYawResetReq`'s 1.5 m).
pub const IN_AIR_HEIGHT: f32 = 1.5;

crate::named_enum! {
    /// How the magnetometer is fused (EKF2_MAG_TYPE).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum MagFusion: "magnetometer fusion" as u8 {
        /// Heading on the ground, the 3-axis field in the air (PX4's 0, its default).
        #[default]
        Automatic = 0 => "automatic",
        /// Heading only (PX4's 1): the field's direction in the horizontal plane.
        Heading = 1 => "heading",
        /// The 3-axis field always (PX4's 2).
        ThreeAxis = 2 => "3d",
    }
}

/// Filter parameters (PX4 EKF2 names; PX4's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EkfParams {
    /// Prediction period [s] (EKF2_PREDICT_US 10 000 µs).
    pub predict_period: f32,
    /// How far the filter runs behind: the largest sensor delay [s] (EKF2_DELAY_MAX).
    pub delay_max: f32,
    /// GPS delay [s] (EKF2_GPS_DELAY 110 ms).
    pub gps_delay: f32,
    /// Barometer delay [s] (EKF2_BARO_DELAY).
    pub baro_delay: f32,
    /// Magnetometer delay [s] (EKF2_MAG_DELAY).
    pub mag_delay: f32,
    /// Output predictor velocity time constant [s] (EKF2_TAU_VEL).
    pub tau_vel: f32,
    /// Output predictor position time constant [s] (EKF2_TAU_POS).
    pub tau_pos: f32,
    /// Gyro noise [rad/s] (EKF2_GYR_NOISE).
    pub gyro_noise: f32,
    /// Accelerometer noise [m/s²] (EKF2_ACC_NOISE).
    pub accel_noise: f32,
    /// Gyro bias random walk [rad/s²] (EKF2_GYR_B_NOISE).
    pub gyro_bias_noise: f32,
    /// Accelerometer bias random walk [m/s³] (EKF2_ACC_B_NOISE).
    pub accel_bias_noise: f32,
    /// Earth field random walk [gauss/s] (EKF2_MAG_E_NOISE).
    pub mag_earth_noise: f32,
    /// Body field random walk [gauss/s] (EKF2_MAG_B_NOISE).
    pub mag_body_noise: f32,
    /// Least GPS position noise [m] (EKF2_GPS_P_NOISE).
    pub gps_pos_noise: f32,
    /// Least GPS velocity noise [m/s] (EKF2_GPS_V_NOISE).
    pub gps_vel_noise: f32,
    /// Barometer noise [m] (EKF2_BARO_NOISE).
    pub baro_noise: f32,
    /// Barometer offset random walk [m/s/√Hz] (PX4's `baro_bias_nsd`, `EKF/common.h`, a
    /// constant there): how fast the barometer's reference may drift from the GPS's.
    pub baro_bias_noise: f32,
    /// Magnetometer noise [gauss] (EKF2_MAG_NOISE).
    pub mag_noise: f32,
    /// Fixed-position noise without aiding [m] (EKF2_NOAID_NOISE).
    pub noaid_noise: f32,
    /// The GPS's correlated error, horizontal and vertical [m] (1σ of the Gauss–Markov
    /// states; no PX4 name; 0 as PX4). Fixes whose errors wander together do not average
    /// out, so the filter must not grow more certain than they are.
    pub gps_correlated_error: [f32; 2],
    /// Its time constant [s].
    pub gps_correlated_error_tau: f32,
    /// GPS position gate [σ] (EKF2_GPS_P_GATE).
    pub gps_pos_gate: f32,
    /// GPS velocity gate [σ] (EKF2_GPS_V_GATE).
    pub gps_vel_gate: f32,
    /// Barometer gate [σ] (EKF2_BARO_GATE).
    pub baro_gate: f32,
    /// Magnetometer gate [σ] (EKF2_MAG_GATE).
    pub mag_gate: f32,
    /// How the magnetometer is fused (EKF2_MAG_TYPE).
    pub mag_fusion: MagFusion,
    /// Heading observation noise [rad] (EKF2_HEAD_NOISE).
    pub heading_noise: f32,
    /// Heading gate [σ] (EKF2_HDG_GATE).
    pub heading_gate: f32,
    /// Largest eph to start GPS fusion [m] (EKF2_REQ_EPH).
    pub req_eph: f32,
    /// Largest epv to start GPS fusion [m] (EKF2_REQ_EPV).
    pub req_epv: f32,
    /// Largest speed accuracy to start GPS fusion [m/s] (EKF2_REQ_SACC).
    pub req_sacc: f32,
    /// How long the GPS must pass its checks before fusion starts [s] (EKF2_REQ_GPS_H).
    pub req_gps_time: f32,
    /// Without horizontal aiding this long the position is invalid [s] (EKF2_NOAID_TOUT).
    pub noaid_timeout: f32,
    /// Magnetic declination [rad], positive east (EKF2_MAG_DECL).
    pub mag_declination: f32,
    /// Initial gyro bias uncertainty [rad/s] (EKF2_GBIAS_INIT).
    pub gyro_bias_init: f32,
    /// Initial accelerometer bias uncertainty [m/s²] (EKF2_ABIAS_INIT).
    pub accel_bias_init: f32,
    /// Accelerometer bias limit [m/s²] (EKF2_ABL_LIM).
    pub accel_bias_limit: f32,
}

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            predict_period: 0.01,
            delay_max: 0.2,
            gps_delay: 0.11,
            baro_delay: 0.0,
            mag_delay: 0.0,
            tau_vel: 0.25,
            tau_pos: 0.25,
            gyro_noise: 0.015,
            accel_noise: 0.35,
            gyro_bias_noise: 0.001,
            accel_bias_noise: 0.003,
            mag_earth_noise: 0.001,
            mag_body_noise: 0.0001,
            gps_pos_noise: 0.5,
            gps_vel_noise: 0.3,
            baro_noise: 3.5,
            baro_bias_noise: 0.13,
            mag_noise: 0.05,
            noaid_noise: 10.0,
            gps_correlated_error: [0.0; 2],
            gps_correlated_error_tau: 30.0,
            gps_pos_gate: 5.0,
            gps_vel_gate: 5.0,
            baro_gate: 5.0,
            mag_gate: 3.0,
            mag_fusion: MagFusion::Automatic,
            heading_noise: 0.3,
            heading_gate: 2.6,
            req_eph: 3.0,
            req_epv: 5.0,
            req_sacc: 0.5,
            req_gps_time: 10.0,
            noaid_timeout: 5.0,
            mag_declination: 0.0,
            gyro_bias_init: 0.1,
            accel_bias_init: 0.2,
            accel_bias_limit: 0.4,
        }
    }
}

/// IMU deltas over one prediction period, ending at `time_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct ImuDelta {
    time_ns: u64,
    dt: f32,
    dang: Vec3,
    dvel: Vec3,
}

/// A GPS fix and whether the receiver had passed the start checks for EKF2_REQ_GPS_H by then.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct GpsFix {
    sample: GpsSample,
    checks_passed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct Observation<T> {
    /// When the measured quantity was true (sample time less the delay) [ns].
    time_ns: u64,
    value: T,
}

/// Observations fused and rejected by each sensor's gate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FusionCounts {
    /// GPS fused.
    pub gps_fused: u32,
    /// GPS rejected.
    pub gps_rejected: u32,
    /// Baro fused.
    pub baro_fused: u32,
    /// Baro rejected.
    pub baro_rejected: u32,
    /// Magnetometer fused.
    pub mag_fused: u32,
    /// Magnetometer rejected.
    pub mag_rejected: u32,
}

/// What the filter gives the controllers: the output predictor's current state and the
/// validity flags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOutput {
    /// Attitude, body FRD → NED.
    pub q: Quat,
    /// Velocity, NED [m/s].
    pub velocity: Vec3,
    /// Position, NED from the origin [m].
    pub position: Vec3,
    /// Acceleration, NED [m/s²].
    pub acceleration: Vec3,
    /// Bias-corrected body rates [rad/s].
    pub rate: Vec3,
    /// Horizontal position and velocity are aided (or dead-reckoned within EKF2_NOAID_TOUT).
    pub xy_valid: bool,
    /// Height is aided.
    pub z_valid: bool,
    /// The local origin: latitude, longitude [deg], altitude AMSL [m].
    pub origin: Option<(f64, f64, f32)>,
    /// Reset counters and deltas.
    pub resets: Resets,
}

/// The filter.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ekf {
    params: EkfParams,
    // Nominal state at the delayed horizon.
    q: Quat,
    v: Vec3,
    p: Vec3,
    gyro_bias: Vec3,
    accel_bias: Vec3,
    mag_earth: Vec3,
    mag_body: Vec3,
    /// The GPS's correlated error, NED [m].
    gps_error: Vec3,
    /// The barometer's offset: its height reading less the height, down [m].
    baro_bias: f32,
    covariance: Cov,
    /// Time of the delayed horizon [ns].
    time_ns: u64,
    // The IMU sum of the period in progress.
    accumulating: ImuDelta,
    imu_dt_avg: f32,
    imu_queue: Ring<ImuDelta, IMU_QUEUE>,
    gps_queue: Ring<Observation<GpsFix>, GPS_QUEUE>,
    baro_queue: Ring<Observation<f32>, BARO_QUEUE>,
    mag_queue: Ring<Observation<Vec3>, MAG_QUEUE>,
    output: OutputPredictor,
    // Alignment.
    accel_sum: Vec3,
    accel_count: u32,
    mag_sum: Vec3,
    mag_count: u32,
    aligned: bool,
    baro_offset: Option<f32>,
    /// The local origin: latitude, longitude [deg], altitude AMSL [m].
    origin: Option<(f64, f64, f32)>,
    gps_good_since_ns: Option<u64>,
    /// Σ (GPS altitude + height estimate) and its count since the checks have passed: the
    /// origin's altitude is their mean, not one noisy fix.
    gps_alt_sum: f64,
    gps_alt_count: u32,
    gps_fusing: bool,
    last_gps_fused_ns: Option<u64>,
    last_gps_rejected_since_ns: Option<u64>,
    last_height_fused_ns: Option<u64>,
    /// Since when the gate has refused the barometer, and the GPS height [ns].
    baro_rejected_since_ns: Option<u64>,
    gps_hgt_rejected_since_ns: Option<u64>,
    /// Where the fixed-position observation holds the vehicle without aiding.
    fake_position: [f32; 2],
    /// The lowest height (largest down) the filter has estimated since alignment: the
    /// ground the automatic magnetometer fusion measures its height above [m].
    ground_down: f32,
    resets: Resets,
    /// Test ratios of the last fusions.
    pub test_ratios: TestRatios,
    /// Innovations of the last fusions.
    innovations: Innovations,
    /// Fusion counts.
    pub counts: FusionCounts,
}

fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn set_block(m: &mut Cov, row: usize, col: usize, b: &Mat3) {
    m.fixed_view_mut::<3, 3>(row, col).copy_from(b);
}

impl Ekf {
    /// A filter waiting for the samples to align.
    pub fn new(params: EkfParams) -> Self {
        Self {
            params,
            q: Quat::identity(),
            v: Vec3::zeros(),
            p: Vec3::zeros(),
            gyro_bias: Vec3::zeros(),
            accel_bias: Vec3::zeros(),
            mag_earth: Vec3::zeros(),
            mag_body: Vec3::zeros(),
            gps_error: Vec3::zeros(),
            baro_bias: 0.0,
            covariance: Cov::zeros(),
            time_ns: 0,
            accumulating: ImuDelta::default(),
            imu_dt_avg: 0.00125,
            imu_queue: Ring::new(),
            gps_queue: Ring::new(),
            baro_queue: Ring::new(),
            mag_queue: Ring::new(),
            output: OutputPredictor::default(),
            accel_sum: Vec3::zeros(),
            accel_count: 0,
            mag_sum: Vec3::zeros(),
            mag_count: 0,
            aligned: false,
            baro_offset: None,
            origin: None,
            gps_good_since_ns: None,
            gps_alt_sum: 0.0,
            gps_alt_count: 0,
            gps_fusing: false,
            last_gps_fused_ns: None,
            last_gps_rejected_since_ns: None,
            last_height_fused_ns: None,
            baro_rejected_since_ns: None,
            gps_hgt_rejected_since_ns: None,
            fake_position: [0.0; 2],
            ground_down: 0.0,
            resets: Resets::default(),
            test_ratios: TestRatios::default(),
            innovations: Innovations::default(),
            counts: FusionCounts::default(),
        }
    }

    /// `true` once tilt and heading are aligned.
    pub fn aligned(&self) -> bool {
        self.aligned
    }

    /// `true` while GPS is fused.
    pub fn gps_fusing(&self) -> bool {
        self.gps_fusing
    }

    /// The gyro bias estimate [rad/s].
    pub fn gyro_bias(&self) -> Vec3 {
        self.gyro_bias
    }

    /// The accelerometer bias estimate [m/s²].
    pub fn accel_bias(&self) -> Vec3 {
        self.accel_bias
    }

    /// The delayed state's position, NED [m] (the output predictor's is [`EkfOutput`]'s).
    pub fn delayed_position(&self) -> Vec3 {
        self.p
    }

    /// The barometer's offset estimate: its height reading less the height, down [m].
    pub fn baro_bias(&self) -> f32 {
        self.baro_bias
    }

    /// The error state's variances.
    pub fn variances(&self) -> SVector<f32, STATES> {
        self.covariance.diagonal()
    }

    /// A GPS fix sampled at `time_ns` (it describes the vehicle EKF2_GPS_DELAY earlier).
    pub fn push_gps(&mut self, time_ns: u64, gps: &GpsSample) {
        if !(gps.lat.is_finite() && gps.lon.is_finite() && gps.alt.is_finite()) {
            return;
        }
        let quality = gps.fix_3d
            && gps.eph <= self.params.req_eph
            && gps.epv <= self.params.req_epv
            && gps.s_variance <= self.params.req_sacc;
        self.gps_good_since_ns = if quality {
            Some(self.gps_good_since_ns.unwrap_or(time_ns))
        } else {
            None
        };
        if quality && self.aligned {
            self.gps_alt_sum += f64::from(gps.alt + self.output.current().p.z);
            self.gps_alt_count += 1;
        } else {
            self.gps_alt_sum = 0.0;
            self.gps_alt_count = 0;
        }
        let required = (f64::from(self.params.req_gps_time) * 1e9) as u64;
        let checks_passed = self
            .gps_good_since_ns
            .is_some_and(|since| time_ns.saturating_sub(since) >= required);
        if self.aligned && quality {
            self.gps_queue.push(Observation {
                time_ns: delayed(time_ns, self.params.gps_delay),
                value: GpsFix {
                    sample: *gps,
                    checks_passed,
                },
            });
        }
    }

    /// A barometer sample at `time_ns`.
    pub fn push_baro(&mut self, time_ns: u64, baro: &BaroSample) {
        if !baro.altitude.is_finite() {
            return;
        }
        if self.aligned {
            let offset = *self.baro_offset.get_or_insert(baro.altitude + self.p.z);
            self.baro_queue.push(Observation {
                time_ns: delayed(time_ns, self.params.baro_delay),
                value: -(baro.altitude - offset),
            });
        }
    }

    /// A magnetometer sample at `time_ns`.
    pub fn push_mag(&mut self, time_ns: u64, mag: &MagSample) {
        if !crate::math::all_finite(&mag.field) {
            return;
        }
        if self.aligned {
            self.mag_queue.push(Observation {
                time_ns: delayed(time_ns, self.params.mag_delay),
                value: mag.field,
            });
        } else {
            self.mag_sum += mag.field;
            self.mag_count += 1;
        }
    }

    /// One IMU sample at `time_ns` over `dt` [s]: the output predictor integrates it; every
    /// EKF2_PREDICT_US the filter predicts and fuses what it has reached. `true` if it did.
    pub fn push_imu(&mut self, time_ns: u64, dt: f32, imu: &ImuSample) -> bool {
        if !(dt > 0.0 && crate::math::all_finite(&imu.gyro) && crate::math::all_finite(&imu.accel))
        {
            return false;
        }
        self.imu_dt_avg = 0.98 * self.imu_dt_avg + 0.02 * dt.clamp(0.0001, 0.02);
        if !self.aligned {
            self.accel_sum += imu.accel;
            self.accel_count += 1;
            if self.accel_count >= ALIGN_IMU_SAMPLES && self.mag_count >= ALIGN_MAG_SAMPLES {
                self.align(time_ns);
            }
            return false;
        }
        self.output
            .integrate(dt, &imu.gyro, &imu.accel, &self.gyro_bias, &self.accel_bias);
        let a = &mut self.accumulating;
        a.dang += imu.gyro * dt;
        a.dvel += imu.accel * dt;
        a.dt += dt;
        a.time_ns = time_ns;
        if a.dt < self.params.predict_period - 0.5 * dt {
            return false;
        }
        let delta = core::mem::take(&mut self.accumulating);
        self.imu_queue.push(delta);
        self.output.record(delta.time_ns);
        let depth = (self.params.delay_max / self.params.predict_period)
            .round()
            .max(1.0) as usize;
        let mut updated = false;
        while self.imu_queue.len() > depth.min(IMU_QUEUE - 1) {
            let Some(d) = self.imu_queue.pop_oldest() else {
                break;
            };
            self.predict(&d);
            self.fuse_reached();
            self.output.correct(
                self.time_ns,
                &self.q,
                &self.v,
                &self.p,
                self.imu_dt_avg,
                self.params.predict_period,
                (self.params.tau_vel, self.params.tau_pos),
            );
            updated = true;
        }
        updated
    }

    /// Tilt from the averaged specific force, heading from the averaged field and the
    /// declination (PX4 `Ekf::initialiseFilter`, `resetMagHeading`).
    fn align(&mut self, time_ns: u64) {
        let f = self.accel_sum / self.accel_count as f32;
        let m = self.mag_sum / self.mag_count as f32;
        let roll = (-f.y).atan2(-f.z);
        let pitch = f.x.atan2(f.y.hypot(f.z));
        let level = quat_from_euler321(roll, pitch, 0.0);
        let m_level = dcm_from_quat(&level) * m;
        let yaw = wrap_pi(-m_level.y.atan2(m_level.x) + self.params.mag_declination);
        let yaw_before = crate::math::Euler321::from_quat(&self.q).yaw;
        self.q = quat_from_euler321(roll, pitch, yaw);
        // PX4 counts the heading alignment as a yaw reset (`resetQuatStateYaw`).
        self.resets.reset_heading(wrap_pi(yaw - yaw_before));
        self.mag_earth = dcm_from_quat(&self.q) * m;
        self.time_ns = time_ns;
        let p = &self.params;
        let mut cov = Cov::zeros();
        let diag = [
            (THETA, 0.1f32.powi(2)),
            (VEL, p.gps_vel_noise.powi(2)),
            (POS, p.gps_pos_noise.powi(2)),
            (GYRO_BIAS, p.gyro_bias_init.powi(2)),
            (ACCEL_BIAS, p.accel_bias_init.powi(2)),
            (MAG_EARTH, p.mag_noise.powi(2)),
            (MAG_BODY, p.mag_noise.powi(2)),
        ];
        for (first, var) in diag {
            for i in first..first + 3 {
                cov[(i, i)] = var;
            }
        }
        // Yaw is less certain than tilt.
        cov[(THETA + 2, THETA + 2)] = 0.3f32.powi(2);
        for (i, sigma) in self.gps_error_sigma().iter().enumerate() {
            cov[(GPS_ERROR + i, GPS_ERROR + i)] = sigma * sigma;
        }
        self.gps_error = Vec3::zeros();
        // The barometer's first sample is the height's zero: no offset, known exactly.
        self.baro_bias = 0.0;
        self.covariance = cov;
        self.output.reset(self.q, self.v, self.p);
        self.aligned = true;
    }

    /// One prediction with `d` (Solà §5.4.3: the nominal state integrated, the error-state
    /// covariance propagated with F and the IMU and random-walk noise).
    fn predict(&mut self, d: &ImuDelta) {
        let dang = d.dang - self.gyro_bias * d.dt;
        let dvel = d.dvel - self.accel_bias * d.dt;
        let r = dcm_from_quat(&self.q);
        let dv_nav = r * dvel + Vec3::new(0.0, 0.0, ONE_G * d.dt);
        let v_prev = self.v;
        self.v += dv_nav;
        self.p += (v_prev + self.v) * (0.5 * d.dt);
        let dq = quat_from_rotation_vector(&dang);
        self.q = quat_normalized(&(self.q * dq));
        self.time_ns = d.time_ns;

        let mut f = Cov::identity();
        set_block(&mut f, THETA, THETA, &dcm_from_quat(&dq).transpose());
        set_block(&mut f, THETA, GYRO_BIAS, &(-Mat3::identity() * d.dt));
        set_block(&mut f, VEL, THETA, &(-r * skew(&dvel)));
        set_block(&mut f, VEL, ACCEL_BIAS, &(-r * d.dt));
        set_block(&mut f, POS, VEL, &(Mat3::identity() * d.dt));
        // The GPS error decays towards zero and is driven to keep its σ (Gauss–Markov).
        let decay = (-d.dt / self.params.gps_correlated_error_tau.max(1e-3)).exp();
        self.gps_error *= decay;
        for i in GPS_ERROR..GPS_ERROR + 3 {
            f[(i, i)] = decay;
        }
        let p = &self.params;
        let mut cov = f * self.covariance * f.transpose();
        for (i, sigma) in self.gps_error_sigma().iter().enumerate() {
            cov[(GPS_ERROR + i, GPS_ERROR + i)] += sigma * sigma * (1.0 - decay * decay);
        }
        let noise = [
            (THETA, (p.gyro_noise * d.dt).powi(2)),
            (VEL, (p.accel_noise * d.dt).powi(2)),
            (GYRO_BIAS, (p.gyro_bias_noise * d.dt).powi(2)),
            (ACCEL_BIAS, (p.accel_bias_noise * d.dt).powi(2)),
            (MAG_EARTH, (p.mag_earth_noise * d.dt).powi(2)),
            (MAG_BODY, (p.mag_body_noise * d.dt).powi(2)),
        ];
        for (first, var) in noise {
            for i in first..first + 3 {
                cov[(i, i)] += var;
            }
        }
        cov[(BARO_BIAS, BARO_BIAS)] += p.baro_bias_noise.powi(2) * d.dt;
        self.covariance = cov;
        self.condition_covariance();
    }

    /// Symmetric, with variances between a floor and a ceiling (PX4 `fixCovarianceErrors`).
    fn condition_covariance(&mut self) {
        let c = &mut self.covariance;
        let t = c.transpose();
        *c = (*c + t) * 0.5;
        for i in 0..STATES {
            c[(i, i)] = c[(i, i)].clamp(1e-12, 1e6);
        }
    }

    /// Fuses every queued observation the delayed horizon has reached, to within half a
    /// prediction period (each is fused at the horizon nearest its time, not the next one).
    fn fuse_reached(&mut self) {
        let t = self.time_ns + (f64::from(self.params.predict_period) * 0.5e9) as u64;
        self.ground_down = self.ground_down.max(self.p.z);
        while let Some(o) = self.mag_queue.pop_if(|o| o.time_ns <= t) {
            if self.fuses_three_axes() {
                self.fuse_mag(&o.value);
            } else {
                self.fuse_heading(&o.value);
            }
        }
        while let Some(o) = self.baro_queue.pop_if(|o| o.time_ns <= t) {
            self.fuse_baro(o.value);
        }
        while let Some(o) = self.gps_queue.pop_if(|o| o.time_ns <= t) {
            self.fuse_gps(&o.value);
        }
        let horizontal_aid = self.horizontal_aiding();
        if !horizontal_aid {
            if self.gps_fusing {
                // Dead reckoning ran out: hold where it got to (PX4 stops GPS fusion).
                self.gps_fusing = false;
                self.fake_position = [self.p.x, self.p.y];
            }
            self.fuse_fake_position();
        }
    }

    /// GPS fused within EKF2_NOAID_TOUT.
    fn horizontal_aiding(&self) -> bool {
        let timeout = (f64::from(self.params.noaid_timeout) * 1e9) as u64;
        self.gps_fusing
            && self
                .last_gps_fused_ns
                .is_some_and(|t| self.time_ns.saturating_sub(t) <= timeout)
    }

    /// Sequential scalar updates of one sensor's observations (`rows`: Jacobian, innovation,
    /// variance) through one gate: all or none. The largest test ratio, and whether fused.
    fn fuse(&mut self, rows: &[(Row, f32, f32)], gate: f32) -> (f32, bool) {
        let mut ratio = 0.0f32;
        for (h, innov, var) in rows {
            let s = h.dot(&(self.covariance * h)) + var;
            if !(s.is_finite() && s > 0.0) {
                return (f32::INFINITY, false);
            }
            ratio = ratio.max(innov * innov / (gate * gate * s));
        }
        if ratio.is_nan() || ratio > 1.0 {
            return (ratio, false);
        }
        let mut dx = Row::zeros();
        for (h, innov, var) in rows {
            let ph = self.covariance * h;
            let s = h.dot(&ph) + var;
            let innov = innov - h.dot(&dx);
            let k = ph / s;
            dx += k * innov;
            self.covariance -= k * ph.transpose();
        }
        self.condition_covariance();
        self.inject(&dx);
        (ratio, true)
    }

    /// Moves the nominal state by the error estimate (Solà §6.2; the reset Jacobian ≈ I).
    fn inject(&mut self, dx: &Row) {
        let part = |i: usize| Vec3::new(dx[i], dx[i + 1], dx[i + 2]);
        self.q = quat_normalized(&(self.q * quat_from_rotation_vector(&part(THETA))));
        self.v += part(VEL);
        self.p += part(POS);
        self.gyro_bias += part(GYRO_BIAS);
        let limit = self.params.accel_bias_limit;
        self.accel_bias = (self.accel_bias + part(ACCEL_BIAS)).map(|b| b.clamp(-limit, limit));
        self.mag_earth += part(MAG_EARTH);
        self.mag_body += part(MAG_BODY);
        self.gps_error += part(GPS_ERROR);
        self.baro_bias += dx[BARO_BIAS];
    }

    /// σ of the GPS's correlated error per NED axis [m].
    fn gps_error_sigma(&self) -> [f32; 3] {
        let [h, v] = self.params.gps_correlated_error;
        [h, h, v]
    }

    /// A GPS observation of position axis `i`: the position plus the GPS's own error.
    fn gps_row(i: usize) -> Row {
        let mut h = Self::unit(POS + i);
        h[GPS_ERROR + i] = 1.0;
        h
    }

    fn unit(i: usize) -> Row {
        let mut h = Row::zeros();
        h[i] = 1.0;
        h
    }

    /// The barometer measures the height plus its offset (PX4 `controlBaroHeightFusion`
    /// with the GPS as the height reference); refused for EKF2_NOAID_TOUT, its offset is
    /// reset to what it reads (PX4 resets a non-reference source's bias).
    fn fuse_baro(&mut self, height_down: f32) {
        let innov = height_down - self.p.z - self.baro_bias;
        self.innovations.baro_vpos = innov;
        let var = self.params.baro_noise.powi(2);
        let mut h = Self::unit(POS + 2);
        h[BARO_BIAS] = 1.0;
        let (ratio, ok) = self.fuse(&[(h, innov, var)], self.params.baro_gate);
        self.test_ratios.baro = ratio;
        if ok {
            self.counts.baro_fused += 1;
            self.last_height_fused_ns = Some(self.time_ns);
            self.baro_rejected_since_ns = None;
            return;
        }
        self.counts.baro_rejected += 1;
        let since = *self.baro_rejected_since_ns.get_or_insert(self.time_ns);
        if self.time_ns.saturating_sub(since) >= self.noaid_timeout_ns() {
            self.baro_bias = height_down - self.p.z;
            self.reset_block_scalar(BARO_BIAS, self.params.baro_noise);
            self.baro_rejected_since_ns = None;
        }
    }

    fn noaid_timeout_ns(&self) -> u64 {
        (f64::from(self.params.noaid_timeout) * 1e9) as u64
    }

    /// Whether the magnetometer is fused on three axes now (EKF2_MAG_TYPE).
    pub fn fuses_three_axes(&self) -> bool {
        match self.params.mag_fusion {
            MagFusion::ThreeAxis => true,
            MagFusion::Heading => false,
            MagFusion::Automatic => self.p.z < self.ground_down - IN_AIR_HEIGHT,
        }
    }

    /// The field's heading: measured with the body field removed and rotated by the
    /// attitude, it should point EKF2_MAG_DECL east of north; what it points more is yaw the
    /// estimate has too much (PX4 `fuseYaw` on a magnetic heading). The Jacobian of the
    /// heading to the body-frame attitude error is the NED z row of the rotation.
    fn fuse_heading(&mut self, field: &Vec3) {
        let r = dcm_from_quat(&self.q);
        let in_ned = r * (field - self.mag_body);
        let innov = wrap_pi(self.params.mag_declination - in_ned.y.atan2(in_ned.x));
        let mut h = Row::zeros();
        for j in 0..3 {
            h[THETA + j] = r[(2, j)];
        }
        self.innovations.heading = innov;
        self.innovations.mag_field = [f32::NAN; 3];
        let var = self.params.heading_noise.powi(2);
        let (ratio, ok) = self.fuse(&[(h, innov, var)], self.params.heading_gate);
        self.test_ratios.mag = ratio;
        if ok {
            self.counts.mag_fused += 1;
        } else {
            self.counts.mag_rejected += 1;
        }
    }

    fn fuse_mag(&mut self, field: &Vec3) {
        let rt = dcm_from_quat(&self.q).transpose();
        let from_earth = rt * self.mag_earth;
        let predicted = from_earth + self.mag_body;
        let h_theta = skew(&from_earth);
        let var = self.params.mag_noise.powi(2);
        let mut rows = [(Row::zeros(), 0.0, var); 3];
        for (i, (h, innov, _)) in rows.iter_mut().enumerate() {
            for j in 0..3 {
                h[THETA + j] = h_theta[(i, j)];
                h[MAG_EARTH + j] = rt[(i, j)];
            }
            h[MAG_BODY + i] = 1.0;
            *innov = field[i] - predicted[i];
            self.innovations.mag_field[i] = *innov;
        }
        self.innovations.heading = f32::NAN;
        let (ratio, ok) = self.fuse(&rows, self.params.mag_gate);
        self.test_ratios.mag = ratio;
        if ok {
            self.counts.mag_fused += 1;
        } else {
            self.counts.mag_rejected += 1;
        }
    }

    fn fuse_fake_position(&mut self) {
        let var = self.params.noaid_noise.powi(2);
        let rows = [
            (Self::unit(POS), self.fake_position[0] - self.p.x, var),
            (Self::unit(POS + 1), self.fake_position[1] - self.p.y, var),
        ];
        // A loose hold: never gated out.
        self.fuse(&rows, f32::MAX.sqrt());
    }

    /// GPS: fusion starts once the checks have passed for EKF2_REQ_GPS_H; a fix the gate has
    /// rejected for EKF2_NOAID_TOUT, or the first after aiding was lost, resets to it.
    fn fuse_gps(&mut self, fix: &GpsFix) {
        let gps = &fix.sample;
        if self.origin.is_none() {
            if !fix.checks_passed {
                return;
            }
            // The local origin where GPS fusion starts, its altitude consistent with the
            // height estimate (PX4 `setEkfGlobalOrigin`), averaged over the health period.
            let alt = if self.gps_alt_count > 0 {
                (self.gps_alt_sum / f64::from(self.gps_alt_count)) as f32
            } else {
                gps.alt + self.p.z
            };
            self.origin = Some((gps.lat, gps.lon, alt));
            self.take_gps_height_frame();
        }
        let Some((lat0, lon0, alt0)) = self.origin else {
            return;
        };
        let (n, e) = MapProjection::new(lat0, lon0).project(gps.lat, gps.lon);
        let measured = [n as f32, e as f32];
        if !self.gps_fusing {
            if !fix.checks_passed {
                return;
            }
            self.reset_to_gps(measured, &gps.vel_ned);
            self.gps_fusing = true;
            self.last_gps_fused_ns = Some(self.time_ns);
            return;
        }
        let p = self.params;
        let pos_var = gps.eph.max(p.gps_pos_noise).powi(2);
        let vel_var = gps.s_variance.max(p.gps_vel_noise).powi(2);
        let e = self.gps_error;
        let pos_rows = [
            (Self::gps_row(0), measured[0] - self.p.x - e.x, pos_var),
            (Self::gps_row(1), measured[1] - self.p.y - e.y, pos_var),
        ];
        self.innovations.gps_hpos = [pos_rows[0].1, pos_rows[1].1];
        let (pos_gate, vel_gate) = (p.gps_pos_gate, p.gps_vel_gate);
        let (pos_ratio, pos_ok) = self.fuse(&pos_rows, pos_gate);
        let mut vel_rows = [(Row::zeros(), 0.0, vel_var); 3];
        let mut n_vel = 0;
        for i in 0..3 {
            if gps.vel_ned[i].is_finite() {
                vel_rows[n_vel] = (Self::unit(VEL + i), gps.vel_ned[i] - self.v[i], vel_var);
                n_vel += 1;
            }
        }
        let innov_v = |i: usize| gps.vel_ned[i] - self.v[i];
        self.innovations.gps_hvel = [innov_v(0), innov_v(1)];
        self.innovations.gps_vvel = innov_v(2);
        let (vel_ratio, _) = self.fuse(&vel_rows[..n_vel], vel_gate);
        // GPS height beside the barometer's (PX4 EKF2_GPS_CTRL's altitude bit, on by
        // default): its noise at least 1.5 × EKF2_GPS_P_NOISE, as PX4's.
        let hgt_var = gps.epv.max(1.5 * p.gps_pos_noise).powi(2);
        let hgt_row = [(Self::gps_row(2), (alt0 - gps.alt) - self.p.z - e.z, hgt_var)];
        self.innovations.gps_vpos = hgt_row[0].1;
        let (hgt_ratio, hgt_ok) = self.fuse(&hgt_row, pos_gate);
        self.test_ratios.gps_hgt = hgt_ratio;
        if hgt_ok {
            self.last_height_fused_ns = Some(self.time_ns);
            self.gps_hgt_rejected_since_ns = None;
        } else {
            let since = *self.gps_hgt_rejected_since_ns.get_or_insert(self.time_ns);
            if self.time_ns.saturating_sub(since) >= self.noaid_timeout_ns() {
                // The reference has disagreed for as long as dead reckoning may last.
                self.reset_height_to_gps(alt0 - gps.alt, hgt_var);
                self.last_height_fused_ns = Some(self.time_ns);
                self.gps_hgt_rejected_since_ns = None;
            }
        }
        self.test_ratios.gps_pos = pos_ratio;
        self.test_ratios.gps_vel = vel_ratio;
        // The position is the aiding that counts: a fix whose position fails its gate is
        // rejected whatever its velocity did.
        if pos_ok {
            self.counts.gps_fused += 1;
            self.last_gps_fused_ns = Some(self.time_ns);
            self.last_gps_rejected_since_ns = None;
        } else {
            self.counts.gps_rejected += 1;
            let since = *self.last_gps_rejected_since_ns.get_or_insert(self.time_ns);
            let timeout = (f64::from(p.noaid_timeout) * 1e9) as u64;
            if self.time_ns.saturating_sub(since) >= timeout {
                // The GPS has disagreed for as long as dead reckoning may last: believe it.
                self.reset_to_gps(measured, &gps.vel_ned);
                self.last_gps_fused_ns = Some(self.time_ns);
                self.last_gps_rejected_since_ns = None;
            }
        }
    }

    /// Position and velocity set to the GPS's (PX4 `resetHorizontalPositionToGps`,
    /// `resetVelocityToGps`), their variances to its noise; counted with the deltas, and the
    /// output predictor moved by them.
    fn reset_to_gps(&mut self, measured: [f32; 2], vel: &Vec3) {
        let dp = Vec3::new(measured[0] - self.p.x, measured[1] - self.p.y, 0.0);
        let new_v = Vec3::new(
            vel.x,
            vel.y,
            if vel.z.is_finite() { vel.z } else { self.v.z },
        );
        let dv = new_v - self.v;
        self.p += dp;
        self.v = new_v;
        let p = &self.params;
        let reset = [
            (POS, p.gps_pos_noise),
            (POS + 1, p.gps_pos_noise),
            (VEL, p.gps_vel_noise),
            (VEL + 1, p.gps_vel_noise),
            (VEL + 2, p.gps_vel_noise),
        ];
        for (k, sigma) in reset {
            if k == VEL + 2 && !vel.z.is_finite() {
                continue;
            }
            self.covariance.row_mut(k).fill(0.0);
            self.covariance.column_mut(k).fill(0.0);
            self.covariance[(k, k)] = sigma * sigma;
        }
        // The position is now the fix, whose own error is unknown again: position and
        // GPS error each σ_gps off, in opposite directions (their sum is the fix's noise).
        let [sigma, _] = p.gps_correlated_error;
        for i in 0..2 {
            let e = GPS_ERROR + i;
            self.gps_error[i] = 0.0;
            self.covariance.row_mut(e).fill(0.0);
            self.covariance.column_mut(e).fill(0.0);
            let var = sigma * sigma;
            self.covariance[(e, e)] = var;
            self.covariance[(POS + i, POS + i)] += var;
            self.covariance[(POS + i, e)] = -var;
            self.covariance[(e, POS + i)] = -var;
        }
        self.resets.reset_xy([dp.x, dp.y]);
        self.resets.reset_vxy([dv.x, dv.y]);
        if vel.z.is_finite() {
            self.resets.reset_vz(dv.z);
        }
        self.output.shift(&dv, &dp);
        self.fake_position = [self.p.x, self.p.y];
    }

    /// The height moves from the barometer's frame (its first sample is zero) to the GPS's
    /// (the origin's altitude is the GPS's averaged, chosen so that the fix reads the
    /// estimate): the height's error is now the GPS's vertical error e, not yet observed,
    /// and the noise n̄ left in that average, δz' = −δe − n̄; the barometer's offset takes
    /// what the height's error was and is, δb' = δb + δz − δz'. The covariance is carried
    /// through that map. Without it the height would be as sure in the GPS's frame as it was
    /// in the barometer's, which the origin's altitude does not allow (PX4
    /// `HeightBiasEstimator`, initialised with the reference's uncertainty).
    fn take_gps_height_frame(&mut self) {
        let (z, e, b) = (POS + 2, GPS_ERROR + 2, BARO_BIAS);
        let fixes = self.gps_alt_count.max(1) as f32;
        let average_noise = (1.5 * self.params.gps_pos_noise).powi(2) / fixes;
        self.gps_error.z = 0.0;
        let mut t = Cov::identity();
        t[(z, z)] = 0.0;
        t[(z, e)] = -1.0;
        t[(b, z)] = 1.0;
        t[(b, e)] = 1.0;
        let mut g = Row::zeros();
        g[z] = -1.0;
        g[b] = 1.0;
        self.covariance = t * self.covariance * t.transpose() + g * g.transpose() * average_noise;
        self.condition_covariance();
    }

    /// The height set to the GPS's `measured` (down, noise variance `var`), its error
    /// unknown again as at a horizontal reset; the barometer's offset moves with it
    /// (PX4 `resetHeightToGps`). Counted with the delta; the output predictor moved by it.
    fn reset_height_to_gps(&mut self, measured: f32, var: f32) {
        let dz = measured - self.p.z;
        self.p.z = measured;
        self.baro_bias -= dz;
        let (z, e) = (POS + 2, GPS_ERROR + 2);
        let sigma = self.gps_error_sigma()[2];
        self.reset_block_scalar(z, var.sqrt());
        self.reset_block_scalar(e, sigma);
        self.gps_error.z = 0.0;
        self.covariance[(z, z)] += sigma * sigma;
        self.covariance[(z, e)] = -sigma * sigma;
        self.covariance[(e, z)] = -sigma * sigma;
        self.reset_block_scalar(BARO_BIAS, self.params.baro_noise);
        self.resets.reset_z(dz);
        self.output.shift(&Vec3::zeros(), &Vec3::new(0.0, 0.0, dz));
    }

    /// The gyro changed (the IMU vote failed over): its bias estimate to zero with its
    /// initial uncertainty (PX4 `EKF2::Run` on a new `gyro_device_id`: `resetGyroBias`).
    pub fn reset_gyro_bias(&mut self) {
        self.gyro_bias = Vec3::zeros();
        self.reset_block(GYRO_BIAS, self.params.gyro_bias_init);
    }

    /// The accelerometer changed: its bias estimate to zero with its initial uncertainty
    /// (PX4 `resetAccelBias`).
    pub fn reset_accel_bias(&mut self) {
        self.accel_bias = Vec3::zeros();
        self.reset_block(ACCEL_BIAS, self.params.accel_bias_init);
    }

    /// The three states from `first` uncorrelated from the rest, with variance `sigma`².
    fn reset_block(&mut self, first: usize, sigma: f32) {
        for k in first..first + 3 {
            self.reset_block_scalar(k, sigma);
        }
    }

    /// State `k` uncorrelated from the rest, with variance `sigma`².
    fn reset_block_scalar(&mut self, k: usize, sigma: f32) {
        self.covariance.row_mut(k).fill(0.0);
        self.covariance.column_mut(k).fill(0.0);
        self.covariance[(k, k)] = sigma * sigma;
    }

    /// The filter's report (PX4 `estimator_status`, `_innovations`, `_states`): the states
    /// and covariance at the delayed horizon, as PX4 logs them.
    pub fn status(&self) -> EstimatorStatus {
        let q = self.q;
        let mut states = [0.0f32; STATE_COUNT];
        let parts: [&[f32]; 7] = [
            &[q.w, q.i, q.j, q.k],
            self.v.as_slice(),
            self.p.as_slice(),
            self.gyro_bias.as_slice(),
            self.accel_bias.as_slice(),
            self.mag_earth.as_slice(),
            self.mag_body.as_slice(),
        ];
        let mut k = 0;
        for part in parts {
            states[k..k + part.len()].copy_from_slice(part);
            k += part.len();
        }
        let mut variances = [0.0f32; super::status::VARIANCE_COUNT];
        for (i, v) in variances.iter_mut().enumerate() {
            *v = self.covariance[(i, i)];
        }
        // [position; velocity] from the error-state order [θ, v, p, …].
        let index = [POS, POS + 1, POS + 2, VEL, VEL + 1, VEL + 2];
        let block = SMatrix::<f32, 6, 6>::from_fn(|i, j| self.covariance[(index[i], index[j])]);
        EstimatorStatus {
            filter: super::EstimatorFilter::Ekf,
            test_ratios: self.test_ratios,
            innovations: self.innovations,
            states,
            variances,
            pos_vel_covariance: upper_triangle(&block),
            gps_fusing: self.gps_fusing,
            imu_vote: Default::default(),
        }
    }

    /// The current state and its validity.
    pub fn output(&self) -> EkfOutput {
        let o = self.output.current();
        let height_timeout = (f64::from(self.params.noaid_timeout) * 1e9) as u64;
        EkfOutput {
            q: o.q,
            velocity: o.v,
            position: o.p,
            acceleration: self.output.acceleration(),
            rate: self.output.rate(),
            xy_valid: self.aligned && self.horizontal_aiding(),
            z_valid: self.aligned
                && self
                    .last_height_fused_ns
                    .is_some_and(|t| self.time_ns.saturating_sub(t) <= height_timeout),
            origin: self.origin,
            resets: self.resets,
        }
    }
}

/// `time_ns` less `delay` [s].
fn delayed(time_ns: u64, delay: f32) -> u64 {
    time_ns.saturating_sub((f64::from(delay.max(0.0)) * 1e9) as u64)
}

#[cfg(test)]
#[path = "ekf/tests.rs"]
mod tests;
