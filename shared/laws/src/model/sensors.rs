//! Simulated sensors, with the errors a real vehicle's have: IMU (gyro and accelerometer with
//! a constant bias, a bias random walk, a scale-factor error and white noise), barometer (drift
//! and noise), magnetometer (hard-iron offset and noise; the field from the configured
//! declination) and GPS (white noise plus an error that wanders, a receiver's lag, and the
//! accuracy a receiver would report), each sampled when the schedule says so, all drawing from
//! the plant's one seeded [`Rng`] in a fixed order so that a seed reproduces a run exactly.
//!
//! Parameter names follow ArduPilot's SITL (`SIM_GYR1_BIAS_*`, `SIM_ACC1_SCAL_*`,
//! `SIM_MAG1_OFS_*`, `SIM_GPS1_LAG_MS`; `libraries/SITL/SITL.cpp`) where PX4's SIH has none.

use super::plant::PlantTruth;
use super::rng::Rng;
use crate::geo::MapProjection;
use crate::math::{Vec3, Vec3d};
use serde::{Deserialize, Serialize};

/// One IMU sample, body FRD.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImuSample {
    /// Angular rate [rad/s].
    pub gyro: Vec3,
    /// Specific force [m/s²] (≈ (0, 0, −g) at rest, level).
    pub accel: Vec3,
}

/// Most IMUs one vehicle carries (a Pixhawk 6X or a Cube Orange has three; ArduPilot's
/// `INS_MAX_INSTANCES` is three).
pub const MAX_IMUS: usize = 3;

/// The samples of every IMU at one instant, the first the primary (PX4's `sensor_gyro` and
/// `sensor_accel` instances, before the vote of `sensors/voted_sensors_update.cpp`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSet {
    samples: [ImuSample; MAX_IMUS],
    count: u8,
}

impl Default for ImuSet {
    fn default() -> Self {
        Self::single(ImuSample::default())
    }
}

impl ImuSet {
    /// A vehicle with one IMU.
    pub fn single(sample: ImuSample) -> Self {
        let mut samples = [ImuSample::default(); MAX_IMUS];
        samples[0] = sample;
        Self { samples, count: 1 }
    }

    /// The first `count` of `samples` (1 ..= [`MAX_IMUS`]); `None` for any other count.
    pub fn new(mut samples: [ImuSample; MAX_IMUS], count: u8) -> Option<Self> {
        let used = usize::from(count);
        if !(1..=MAX_IMUS).contains(&used) {
            return None;
        }
        samples[used..].fill(ImuSample::default());
        Some(Self { samples, count })
    }

    /// Every IMU's sample, the primary first.
    pub fn samples(&self) -> &[ImuSample] {
        &self.samples[..usize::from(self.count)]
    }

    /// Every IMU's sample, to change.
    pub fn samples_mut(&mut self) -> &mut [ImuSample] {
        &mut self.samples[..usize::from(self.count)]
    }

    /// The primary IMU's sample.
    pub fn primary(&self) -> ImuSample {
        self.samples[0]
    }

    /// How many IMUs.
    pub fn count(&self) -> usize {
        usize::from(self.count)
    }

    /// All [`MAX_IMUS`] slots (those past [`Self::count`] zero), for the wire.
    pub fn slots(&self) -> &[ImuSample; MAX_IMUS] {
        &self.samples
    }
}

/// One barometer sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BaroSample {
    /// Pressure altitude above mean sea level [m].
    pub altitude: f32,
}

/// One magnetometer sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MagSample {
    /// Magnetic field, body FRD [gauss].
    pub field: Vec3,
}

/// One GPS fix.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GpsSample {
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Altitude above mean sea level [m].
    pub alt: f32,
    /// Velocity, NED [m/s]; down NaN when the receiver reports no vertical speed
    /// (MAVLink's GPS_RAW_INT): it is then not fused.
    pub vel_ned: Vec3,
    /// Horizontal position accuracy (1σ) [m].
    pub eph: f32,
    /// Vertical position accuracy (1σ) [m].
    pub epv: f32,
    /// Speed accuracy (1σ) [m/s].
    pub s_variance: f32,
    /// 3-D fix available.
    pub fix_3d: bool,
}

impl GpsSample {
    /// What a receiver reports without a fix (GPS_RAW_INT fix_type 0): no position, no
    /// velocity, no accuracy. The schedule publishes a sample at every GPS instant; this is
    /// the one published when there is no fix to give.
    pub fn no_fix() -> Self {
        Self {
            lat: f64::NAN,
            lon: f64::NAN,
            alt: f32::NAN,
            vel_ned: Vec3::repeat(f32::NAN),
            eph: f32::INFINITY,
            epv: f32::INFINITY,
            s_variance: f32::INFINITY,
            fix_3d: false,
        }
    }
}

/// Noise and environment parameters of the simulated sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// IMUs on the vehicle (`SIM_IMU_COUNT`, 1 ..= [`MAX_IMUS`]): the first has the biases
    /// and scale errors below; each other one its own noise, random walk and constant errors of
    /// the same size with seeded random factors in [−1, 1] per axis.
    pub imu_count: u8,
    /// Gyro white noise per sample (1σ) [rad/s].
    pub gyro_noise: f64,
    /// Gyro bias random walk [rad/s/√s].
    pub gyro_bias_random_walk: f64,
    /// Accelerometer white noise per sample (1σ) [m/s²].
    pub accel_noise: f64,
    /// Accelerometer bias random walk [m/s²/√s].
    pub accel_bias_random_walk: f64,
    /// Barometer white noise (1σ) [m].
    pub baro_noise: f64,
    /// Barometer drift random walk [m/√s].
    pub baro_drift_random_walk: f64,
    /// Magnetometer white noise (1σ) [gauss].
    pub mag_noise: f64,
    /// GPS horizontal position noise (1σ) [m].
    pub gps_horizontal_noise: f64,
    /// GPS vertical position noise (1σ) [m].
    pub gps_vertical_noise: f64,
    /// GPS velocity noise (1σ) [m/s].
    pub gps_velocity_noise: f64,
    /// Constant gyro bias, body FRD [rad/s] (`SIM_GYR1_BIAS_*`).
    pub gyro_bias: Vec3d,
    /// Constant accelerometer bias, body FRD [m/s²] (`SIM_ACC1_BIAS_*`).
    pub accel_bias: Vec3d,
    /// Gyro scale-factor error per axis (0.01 reads 1 % high; `SIM_GYR1_SCALE_*`).
    pub gyro_scale_error: Vec3d,
    /// Accelerometer scale-factor error per axis (`SIM_ACC1_SCAL_*`).
    pub accel_scale_error: Vec3d,
    /// Magnetometer hard-iron offset, body FRD [gauss] (`SIM_MAG1_OFS_*`).
    pub mag_offset: Vec3d,
    /// GPS receiver lag: a fix reports the vehicle as it was this long before it is
    /// published [s] (`SIM_GPS1_LAG_MS`).
    pub gps_lag: f64,
    /// GPS error that wanders (first-order Gauss–Markov), horizontal stationary 1σ [m].
    pub gps_wander_horizontal: f64,
    /// Its vertical stationary 1σ [m].
    pub gps_wander_vertical: f64,
    /// Its correlation time [s].
    pub gps_wander_tau: f64,
    /// Earth magnetic field at home, NED [gauss].
    pub mag_field_ned: Vec3d,
    /// Home (where NED z = 0 and the origin are): latitude [deg].
    pub home_lat: f64,
    /// Home longitude [deg].
    pub home_lon: f64,
    /// Home altitude above mean sea level [m].
    pub home_alt: f64,
}

impl SensorParams {
    /// Same environment with every noise and drift source switched off.
    pub fn noiseless(&self) -> Self {
        Self {
            gyro_noise: 0.0,
            gyro_bias_random_walk: 0.0,
            accel_noise: 0.0,
            accel_bias_random_walk: 0.0,
            baro_noise: 0.0,
            baro_drift_random_walk: 0.0,
            mag_noise: 0.0,
            gps_horizontal_noise: 0.0,
            gps_vertical_noise: 0.0,
            gps_velocity_noise: 0.0,
            gyro_bias: Vec3d::zeros(),
            accel_bias: Vec3d::zeros(),
            gyro_scale_error: Vec3d::zeros(),
            accel_scale_error: Vec3d::zeros(),
            mag_offset: Vec3d::zeros(),
            gps_lag: 0.0,
            gps_wander_horizontal: 0.0,
            gps_wander_vertical: 0.0,
            ..*self
        }
    }

    /// The horizontal accuracy (1σ) a receiver reports for this error model [m].
    fn reported_eph(&self) -> f64 {
        self.gps_horizontal_noise
            .hypot(self.gps_wander_horizontal)
            .max(0.01)
    }

    /// The vertical accuracy (1σ) a receiver reports [m].
    fn reported_epv(&self) -> f64 {
        self.gps_vertical_noise
            .hypot(self.gps_wander_vertical)
            .max(0.01)
    }

    /// Magnetic field vector from declination and inclination [rad] and strength [gauss].
    pub fn field_from(declination: f64, inclination: f64, strength: f64) -> Vec3d {
        let h = strength * inclination.cos();
        Vec3d::new(
            h * declination.cos(),
            h * declination.sin(),
            strength * inclination.sin(),
        )
    }
}

/// Which sensors produce a sample at this step (from the schedule).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorsDue {
    /// Barometer sample due.
    pub baro: bool,
    /// Magnetometer sample due.
    pub mag: bool,
    /// GPS fix due (published).
    pub gps: bool,
    /// The receiver measures now the fix it publishes [`SensorParams::gps_lag`] later: the
    /// schedule's GPS instant one lag ahead. Equal to `gps` when there is no lag.
    pub gps_epoch: bool,
}

/// Fixes a receiver holds between measuring and publishing them (its lag over the fix
/// period, rounded up, is at most this).
pub const GPS_LAG_QUEUE: usize = 16;

/// The sensor readings of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReadings {
    /// Every IMU, every step.
    pub imu: ImuSet,
    /// Barometer, when due.
    pub baro: Option<BaroSample>,
    /// Magnetometer, when due.
    pub mag: Option<MagSample>,
    /// GPS, when due.
    pub gps: Option<GpsSample>,
}

/// The sensor models with their slowly varying state (biases, drift).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sensors {
    params: SensorParams,
    projection: MapProjection,
    rng: Rng,
    /// Bias random walks (on top of the constant biases).
    gyro_bias: Vec3d,
    accel_bias: Vec3d,
    baro_drift: f64,
    /// The GPS error that wanders, NED [m]; `None` until the first fix is measured.
    gps_wander: Option<Vec3d>,
    /// Time since the last fix was measured [s].
    since_gps_epoch: f64,
    /// Fixes measured and not yet published, oldest first, with their age [s].
    gps_pending: [(GpsSample, f64); GPS_LAG_QUEUE],
    gps_pending_len: usize,
    /// The IMUs past the first ([`SensorParams::imu_count`] − 1 of them in use).
    other_imus: [OtherImu; MAX_IMUS - 1],
}

/// An IMU past the first: its own generator (so that the first's noise is the same with one
/// IMU or three), its constant errors and its bias random walks.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct OtherImu {
    rng: Rng,
    errors: ImuErrors,
    gyro_walk: Vec3d,
    accel_walk: Vec3d,
}

/// Salts the seeds of the IMUs past the first.
const OTHER_IMU_SEED_SALT: u64 = 0x1a0b_5e7d_0000_0100;

impl OtherImu {
    /// The `n`th IMU past the first: constant errors of the first's size, each axis scaled by
    /// a factor drawn uniformly in [−1, 1].
    fn new(p: &SensorParams, seed: u64, n: usize) -> Self {
        let mut rng = Rng::new(seed ^ OTHER_IMU_SEED_SALT.wrapping_mul(n as u64 + 1));
        let mut like = |v: &Vec3d| {
            let mut f = || rng.uniform() * 2.0 - 1.0;
            Vec3d::new(v.x * f(), v.y * f(), v.z * f())
        };
        let gyro_bias = like(&p.gyro_bias);
        let accel_bias = like(&p.accel_bias);
        let gyro_scale = like(&p.gyro_scale_error);
        let accel_scale = like(&p.accel_scale_error);
        Self {
            rng,
            errors: ImuErrors {
                gyro_scale,
                gyro_bias,
                accel_scale,
                accel_bias,
            },
            gyro_walk: Vec3d::zeros(),
            accel_walk: Vec3d::zeros(),
        }
    }

    /// Its sample of `truth`, then its walks advanced by `dt` [s].
    fn sample(&mut self, p: &SensorParams, truth: &PlantTruth, dt: f64) -> ImuSample {
        let rng = &mut self.rng;
        let noise = (noise3(rng, p.gyro_noise), noise3(rng, p.accel_noise));
        let reading = imu_reading(
            truth,
            &self.errors,
            (&self.gyro_walk, &self.accel_walk),
            noise,
        );
        let walk = dt.max(0.0).sqrt();
        self.gyro_walk += noise3(rng, p.gyro_bias_random_walk * walk);
        self.accel_walk += noise3(rng, p.accel_bias_random_walk * walk);
        reading
    }
}

impl Sensors {
    /// Sensors drawing from a generator seeded with `seed`.
    pub fn new(params: SensorParams, seed: u64) -> Self {
        Self {
            params,
            projection: MapProjection::new(params.home_lat, params.home_lon),
            rng: Rng::new(seed),
            gyro_bias: Vec3d::zeros(),
            accel_bias: Vec3d::zeros(),
            baro_drift: 0.0,
            gps_wander: None,
            since_gps_epoch: 0.0,
            gps_pending: [(GpsSample::default(), 0.0); GPS_LAG_QUEUE],
            gps_pending_len: 0,
            other_imus: core::array::from_fn(|n| OtherImu::new(&params, seed, n)),
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// The gyro's and the accelerometer's biases now (constant and walk): the truth an
    /// estimator's bias estimates are judged by (scale-factor errors aside).
    pub fn biases(&self) -> (Vec3d, Vec3d) {
        (
            self.params.gyro_bias + self.gyro_bias,
            self.params.accel_bias + self.accel_bias,
        )
    }

    /// Samples the sensors at the instant of `truth`, then advances the bias random walks by
    /// `dt` [s]. Draw order is fixed: gyro, accel, baro, mag, GPS (when measured), then the
    /// walks.
    pub fn sample(&mut self, truth: &PlantTruth, due: SensorsDue, dt: f64) -> SensorReadings {
        let p = self.params;
        let s = &truth.state;
        let noise = (self.noise3(p.gyro_noise), self.noise3(p.accel_noise));
        let errors = ImuErrors {
            gyro_scale: p.gyro_scale_error,
            gyro_bias: p.gyro_bias,
            accel_scale: p.accel_scale_error,
            accel_bias: p.accel_bias,
        };
        let mut imu = ImuSet::single(imu_reading(
            truth,
            &errors,
            (&self.gyro_bias, &self.accel_bias),
            noise,
        ));
        let count = usize::from(p.imu_count).clamp(1, MAX_IMUS);
        imu.count = count as u8;
        for (slot, other) in imu.samples[1..count].iter_mut().zip(&mut self.other_imus) {
            *slot = other.sample(&p, truth, dt);
        }

        let baro = if due.baro {
            let alt = p.home_alt - s.position.z + self.baro_drift + self.rng.gaussian(p.baro_noise);
            Some(BaroSample {
                altitude: alt as f32,
            })
        } else {
            None
        };
        let mag = if due.mag {
            let field = super::plant::rotate_inverse(&s.attitude, &p.mag_field_ned)
                + p.mag_offset
                + self.noise3(p.mag_noise);
            Some(MagSample {
                field: to_f32(&field),
            })
        } else {
            None
        };
        self.since_gps_epoch += dt;
        for (_, age) in self.gps_pending.iter_mut().take(self.gps_pending_len) {
            *age += dt;
        }
        if due.gps_epoch {
            let fix = self.measure_gps(truth);
            self.since_gps_epoch = 0.0;
            if self.gps_pending_len == GPS_LAG_QUEUE {
                self.gps_pending.copy_within(1.., 0);
                self.gps_pending_len -= 1;
            }
            self.gps_pending[self.gps_pending_len] = (fix, 0.0);
            self.gps_pending_len += 1;
        }
        // Published once it is one lag old (to within half a step); before the first, the
        // receiver has no fix to give.
        let ripe = self.gps_pending_len > 0 && self.gps_pending[0].1 >= p.gps_lag - 0.5 * dt;
        let gps = match (due.gps, ripe) {
            (false, _) => None,
            (true, false) => Some(GpsSample::no_fix()),
            (true, true) => {
                let (fix, _) = self.gps_pending[0];
                self.gps_pending.copy_within(1..self.gps_pending_len, 0);
                self.gps_pending_len -= 1;
                Some(fix)
            }
        };

        let walk = dt.max(0.0).sqrt();
        let gyro_step = self.noise3(p.gyro_bias_random_walk * walk);
        let accel_step = self.noise3(p.accel_bias_random_walk * walk);
        self.gyro_bias += gyro_step;
        self.accel_bias += accel_step;
        self.baro_drift += self.rng.gaussian(p.baro_drift_random_walk * walk);
        SensorReadings {
            imu,
            baro,
            mag,
            gps,
        }
    }

    /// The fix a receiver computes now: truth plus white noise plus the wandering error
    /// (Gauss–Markov, advanced over the time since the last fix; drawn from its stationary
    /// distribution at the first), with the accuracy the error model has.
    fn measure_gps(&mut self, truth: &PlantTruth) -> GpsSample {
        let p = self.params;
        let s = &truth.state;
        let sigma = Vec3d::new(
            p.gps_wander_horizontal,
            p.gps_wander_horizontal,
            p.gps_wander_vertical,
        );
        let draw = self.noise3(1.0).component_mul(&sigma);
        let wander = match self.gps_wander {
            None => draw,
            Some(previous) => {
                let a = if p.gps_wander_tau > 0.0 {
                    (-self.since_gps_epoch / p.gps_wander_tau).exp()
                } else {
                    0.0
                };
                previous * a + draw * (1.0 - a * a).sqrt()
            }
        };
        self.gps_wander = Some(wander);
        let north = s.position.x + wander.x + self.rng.gaussian(p.gps_horizontal_noise);
        let east = s.position.y + wander.y + self.rng.gaussian(p.gps_horizontal_noise);
        let alt = p.home_alt - s.position.z - wander.z + self.rng.gaussian(p.gps_vertical_noise);
        let vel = s.velocity + self.noise3(p.gps_velocity_noise);
        let (lat, lon) = self.projection.reproject(north, east);
        GpsSample {
            lat,
            lon,
            alt: alt as f32,
            vel_ned: to_f32(&vel),
            eph: p.reported_eph() as f32,
            epv: p.reported_epv() as f32,
            s_variance: p.gps_velocity_noise.max(0.01) as f32,
            fix_3d: true,
        }
    }

    fn noise3(&mut self, sigma: f64) -> Vec3d {
        noise3(&mut self.rng, sigma)
    }
}

/// Three independent draws of N(0, σ²), x then y then z.
fn noise3(rng: &mut Rng, sigma: f64) -> Vec3d {
    let x = rng.gaussian(sigma);
    let y = rng.gaussian(sigma);
    let z = rng.gaussian(sigma);
    Vec3d::new(x, y, z)
}

/// One IMU's constant errors: scale factors and biases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct ImuErrors {
    gyro_scale: Vec3d,
    gyro_bias: Vec3d,
    accel_scale: Vec3d,
    accel_bias: Vec3d,
}

/// What an IMU with `errors`, bias walks `walks` (gyro, accel) and this sample's white noise
/// `noise` (gyro, accel) reads of `truth`: scale × truth + bias + walk + noise.
fn imu_reading(
    truth: &PlantTruth,
    errors: &ImuErrors,
    walks: (&Vec3d, &Vec3d),
    noise: (Vec3d, Vec3d),
) -> ImuSample {
    let gyro = truth
        .state
        .angular_velocity
        .component_mul(&(Vec3d::repeat(1.0) + errors.gyro_scale))
        + errors.gyro_bias
        + walks.0
        + noise.0;
    let accel = truth
        .specific_force_body
        .component_mul(&(Vec3d::repeat(1.0) + errors.accel_scale))
        + errors.accel_bias
        + walks.1
        + noise.1;
    ImuSample {
        gyro: to_f32(&gyro),
        accel: to_f32(&accel),
    }
}

fn to_f32(v: &Vec3d) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::{Plant, RigidBodyState, VehicleModel};

    pub(crate) fn params() -> SensorParams {
        SensorParams {
            imu_count: 1,
            gyro_noise: 0.005,
            gyro_bias_random_walk: 1e-4,
            accel_noise: 0.03,
            accel_bias_random_walk: 1e-3,
            baro_noise: 0.1,
            baro_drift_random_walk: 0.01,
            mag_noise: 0.005,
            gps_horizontal_noise: 0.3,
            gps_vertical_noise: 0.5,
            gps_velocity_noise: 0.05,
            gyro_bias: Vec3d::new(0.003, -0.002, 0.004),
            accel_bias: Vec3d::new(0.12, -0.08, 0.15),
            gyro_scale_error: Vec3d::new(0.005, -0.003, 0.004),
            accel_scale_error: Vec3d::new(0.004, -0.005, 0.003),
            mag_offset: Vec3d::new(0.008, -0.005, 0.006),
            gps_lag: 0.0,
            gps_wander_horizontal: 0.4,
            gps_wander_vertical: 0.6,
            gps_wander_tau: 30.0,
            mag_field_ned: SensorParams::field_from(0.05, 1.1, 0.5),
            home_lat: 47.397_742,
            home_lon: 8.545_594,
            home_alt: 488.0,
        }
    }

    const ALL: SensorsDue = SensorsDue {
        baro: true,
        mag: true,
        gps: true,
        gps_epoch: true,
    };

    fn truth_at(position: Vec3d, velocity: Vec3d, rate: Vec3d) -> PlantTruth {
        let mut s = RigidBodyState::on_ground(0.4);
        s.position = position;
        s.velocity = velocity;
        s.angular_velocity = rate;
        Plant::new(VehicleModel::x500(), s).truth()
    }

    /// Only the constant errors (biases, scale factors, hard iron), no random ones.
    fn constant_errors_only() -> SensorParams {
        let p = params();
        SensorParams {
            gyro_bias: p.gyro_bias,
            accel_bias: p.accel_bias,
            gyro_scale_error: p.gyro_scale_error,
            accel_scale_error: p.accel_scale_error,
            mag_offset: p.mag_offset,
            ..p.noiseless()
        }
    }

    #[test]
    fn more_imus_leave_the_first_as_it_was_and_read_the_truth_with_their_own_errors() {
        let truth = truth_at(Vec3d::zeros(), Vec3d::zeros(), Vec3d::new(0.5, -0.3, 0.2));
        let one = params();
        let three = SensorParams {
            imu_count: 3,
            ..one
        };
        let (mut a, mut b) = (Sensors::new(one, 4), Sensors::new(three, 4));
        let mut sum = [Vec3d::zeros(); MAX_IMUS];
        let n = 8000;
        for _ in 0..n {
            let ra = a.sample(&truth, ALL, 0.00125);
            let rb = b.sample(&truth, ALL, 0.00125);
            assert_eq!((ra.imu.count(), rb.imu.count()), (1, 3));
            // The first IMU's noise, and every other sensor's, is the same with three.
            assert_eq!(ra.imu.primary(), rb.imu.primary());
            assert_eq!((ra.baro, ra.mag, ra.gps), (rb.baro, rb.mag, rb.gps));
            for (s, imu) in sum.iter_mut().zip(rb.imu.samples()) {
                *s += imu.gyro.map(f64::from);
            }
        }
        let rate = Vec3d::new(0.5, -0.3, 0.2);
        let means = sum.map(|s| s / f64::from(n));
        assert_ne!(
            b.other_imus[0].errors.gyro_bias,
            b.other_imus[1].errors.gyro_bias
        );
        for (i, m) in means.iter().enumerate() {
            // Each within its constant errors (at most the first's) of the truth.
            let bound = one.gyro_bias.abs() + rate.component_mul(&one.gyro_scale_error).abs();
            let e = (m - rate).abs();
            assert!(
                (0..3).all(|k| e[k] <= bound[k] + 1e-3),
                "IMU {i}: {m:?} against {rate:?}"
            );
        }
        assert!((means[1] - means[2]).norm() > 1e-4, "independent errors");
        let set = ImuSet::new([ImuSample::default(); MAX_IMUS], 0);
        assert!(set.is_none(), "no IMU is no set");
    }

    #[test]
    fn the_imu_reads_scale_times_truth_plus_bias() {
        let truth = truth_at(Vec3d::zeros(), Vec3d::zeros(), Vec3d::new(1.0, -2.0, 0.5));
        let p = constant_errors_only();
        let r = Sensors::new(p, 1).sample(&truth, SensorsDue::default(), 0.00125);
        let gyro = Vec3d::new(
            1.0 * 1.005 + 0.003,
            -2.0 * 0.997 - 0.002,
            0.5 * 1.004 + 0.004,
        );
        assert!(
            (r.imu.primary().gyro - to_f32(&gyro)).norm() < 1e-6,
            "{:?}",
            r.imu.primary().gyro
        );
        let f = truth.specific_force_body;
        let accel = Vec3d::new(f.x * 1.004 + 0.12, f.y * 0.995 - 0.08, f.z * 1.003 + 0.15);
        assert!(
            (r.imu.primary().accel - to_f32(&accel)).norm() < 1e-5,
            "{:?}",
            r.imu.primary().accel
        );
    }

    #[test]
    fn the_magnetometer_reads_the_rotated_field_plus_the_hard_iron_offset() {
        let truth = truth_at(Vec3d::zeros(), Vec3d::zeros(), Vec3d::zeros());
        let p = constant_errors_only();
        let r = Sensors::new(p, 1).sample(&truth, ALL, 0.00125);
        let expected = crate::model::plant::rotate_inverse(&truth.state.attitude, &p.mag_field_ned)
            + p.mag_offset;
        assert!((r.mag.unwrap().field - to_f32(&expected)).norm() < 1e-6);
    }

    #[test]
    fn a_lagged_receiver_publishes_the_fix_it_measured_one_lag_earlier() {
        let mut p = params().noiseless();
        p.gps_lag = 0.002;
        let mut sensors = Sensors::new(p, 1);
        let (epoch, publish) = (
            SensorsDue {
                gps_epoch: true,
                ..Default::default()
            },
            SensorsDue {
                gps: true,
                ..Default::default()
            },
        );
        let at =
            |north: f64| truth_at(Vec3d::new(north, 0.0, -5.0), Vec3d::zeros(), Vec3d::zeros());
        let dt = 0.001;
        // Nothing measured yet: a publish instant gives no fix.
        let mut no_fix =
            |north: f64, due: SensorsDue| sensors.sample(&at(north), due, dt).gps.map(|f| f.fix_3d);
        assert_eq!(no_fix(9.0, publish), Some(false));
        assert_eq!(no_fix(10.0, epoch), None, "not a publish instant");
        // One step later the fix is not one lag old: the instant passes without it.
        assert_eq!(no_fix(10.1, publish), Some(false));
        let fix = sensors.sample(&at(10.2), publish, dt).gps.unwrap();
        let (n, _) = MapProjection::new(p.home_lat, p.home_lon).project(fix.lat, fix.lon);
        assert!(
            fix.fix_3d && (n - 10.0).abs() < 1e-6,
            "{n}: the vehicle where it was"
        );
        assert!(!sensors.sample(&at(10.3), publish, dt).gps.unwrap().fix_3d);
    }

    #[test]
    fn the_gps_error_wanders_slowly_with_its_stationary_deviation_and_is_reported() {
        let truth = truth_at(Vec3d::zeros(), Vec3d::zeros(), Vec3d::zeros());
        let mut p = params().noiseless();
        p.gps_wander_horizontal = 0.4;
        p.gps_wander_vertical = 0.6;
        p.gps_wander_tau = 30.0;
        let projection = MapProjection::new(p.home_lat, p.home_lon);
        let mut sensors = Sensors::new(p, 5);
        // 10 Hz fixes for 2 hours: many correlation times.
        let (mut sum2, mut lag1, mut previous, mut n) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..72_000 {
            let fix = sensors.sample(&truth, ALL, 0.1).gps.unwrap();
            let (north, _) = projection.project(fix.lat, fix.lon);
            if k > 0 {
                lag1 += north * previous;
            }
            sum2 += north * north;
            previous = north;
            n += 1.0;
            assert!((fix.eph - 0.4).abs() < 1e-6 && (fix.epv - 0.6).abs() < 1e-6);
        }
        let sigma = (sum2 / n).sqrt();
        assert!((sigma - 0.4).abs() < 0.1, "{sigma}");
        // Correlation over one 0.1 s fix period: exp(-0.1/30) ≈ 0.997, white noise would be 0.
        let rho = lag1 / sum2;
        assert!(rho > 0.99, "{rho}");
    }

    #[test]
    fn noiseless_sensors_read_the_truth() {
        let mut s = RigidBodyState::on_ground(0.4);
        s.position = Vec3d::new(10.0, -5.0, -20.0);
        s.velocity = Vec3d::new(1.0, 2.0, -0.5);
        s.angular_velocity = Vec3d::new(0.1, -0.2, 0.3);
        let plant = Plant::new(VehicleModel::x500(), s);
        let truth = plant.truth();
        let mut sensors = Sensors::new(params().noiseless(), 1);
        let r = sensors.sample(&truth, ALL, 0.00125);
        assert!((r.imu.primary().gyro - Vec3::new(0.1, -0.2, 0.3)).norm() < 1e-6);
        let baro = r.baro.unwrap();
        assert!((baro.altitude - 508.0).abs() < 1e-3);
        let gps = r.gps.unwrap();
        let (n, e) = MapProjection::new(47.397_742, 8.545_594).project(gps.lat, gps.lon);
        assert!((n - 10.0).abs() < 1e-6 && (e + 5.0).abs() < 1e-6);
        assert!((gps.vel_ned - Vec3::new(1.0, 2.0, -0.5)).norm() < 1e-6);
        // Mag: the field rotated into the body (yaw 0.4 rad).
        let mag = r.mag.unwrap().field;
        let expected = crate::model::plant::rotate_inverse(&s.attitude, &params().mag_field_ned);
        assert!((mag - to_f32(&expected)).norm() < 1e-6);
    }

    #[test]
    fn only_due_sensors_are_sampled() {
        let plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.0));
        let mut sensors = Sensors::new(params(), 1);
        let r = sensors.sample(
            &plant.truth(),
            SensorsDue {
                baro: true,
                ..Default::default()
            },
            0.00125,
        );
        assert!(r.baro.is_some() && r.mag.is_none() && r.gps.is_none());
    }

    #[test]
    fn gyro_noise_has_the_configured_deviation() {
        let plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.0));
        let truth = plant.truth();
        let mut p = params();
        p.gyro_bias_random_walk = 0.0;
        p.gyro_bias = Vec3d::zeros();
        let mut sensors = Sensors::new(p, 3);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let g = sensors
                .sample(&truth, SensorsDue::default(), 0.00125)
                .imu
                .primary()
                .gyro;
            sum2 += f64::from(g.x) * f64::from(g.x);
        }
        let sigma = (sum2 / f64::from(n)).sqrt();
        assert!((sigma - 0.005).abs() < 0.0002, "{sigma}");
    }

    #[test]
    fn same_seed_gives_identical_readings() {
        let plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.0));
        let mut a = Sensors::new(params(), 9);
        let mut b = Sensors::new(params(), 9);
        for _ in 0..100 {
            assert_eq!(
                a.sample(&plant.truth(), ALL, 0.00125),
                b.sample(&plant.truth(), ALL, 0.00125)
            );
        }
        let mut c = Sensors::new(params(), 10);
        assert_ne!(
            a.sample(&plant.truth(), ALL, 0.00125),
            c.sample(&plant.truth(), ALL, 0.00125)
        );
    }
}
