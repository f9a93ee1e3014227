//! Simulated sensors: IMU (gyro + accelerometer with white noise and bias random walk),
//! barometer, magnetometer and GPS (latitude/longitude/altitude around a configurable home),
//! each sampled when the schedule says so, all drawing from the plant's one seeded [`Rng`] in
//! a fixed order so that a seed reproduces a run exactly.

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

/// Noise and environment parameters of the simulated sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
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
            ..*self
        }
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
    /// GPS fix due.
    pub gps: bool,
}

/// The sensor readings of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReadings {
    /// IMU, every step.
    pub imu: ImuSample,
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
    gyro_bias: Vec3d,
    accel_bias: Vec3d,
    baro_drift: f64,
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
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// Samples the sensors at the instant of `truth`, then advances the bias random walks by
    /// `dt` [s]. Draw order is fixed: gyro, accel, baro, mag, GPS, then the walks.
    pub fn sample(&mut self, truth: &PlantTruth, due: SensorsDue, dt: f64) -> SensorReadings {
        let p = self.params;
        let s = &truth.state;
        let gyro = s.angular_velocity + self.gyro_bias + self.noise3(p.gyro_noise);
        let accel = truth.specific_force_body + self.accel_bias + self.noise3(p.accel_noise);
        let imu = ImuSample {
            gyro: to_f32(&gyro),
            accel: to_f32(&accel),
        };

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
                + self.noise3(p.mag_noise);
            Some(MagSample {
                field: to_f32(&field),
            })
        } else {
            None
        };
        let gps = if due.gps {
            let north = s.position.x + self.rng.gaussian(p.gps_horizontal_noise);
            let east = s.position.y + self.rng.gaussian(p.gps_horizontal_noise);
            let alt = p.home_alt - s.position.z + self.rng.gaussian(p.gps_vertical_noise);
            let vel = s.velocity + self.noise3(p.gps_velocity_noise);
            let (lat, lon) = self.projection.reproject(north, east);
            Some(GpsSample {
                lat,
                lon,
                alt: alt as f32,
                vel_ned: to_f32(&vel),
                eph: p.gps_horizontal_noise.max(0.01) as f32,
                epv: p.gps_vertical_noise.max(0.01) as f32,
                s_variance: p.gps_velocity_noise.max(0.01) as f32,
                fix_3d: true,
            })
        } else {
            None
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

    fn noise3(&mut self, sigma: f64) -> Vec3d {
        let x = self.rng.gaussian(sigma);
        let y = self.rng.gaussian(sigma);
        let z = self.rng.gaussian(sigma);
        Vec3d::new(x, y, z)
    }
}

fn to_f32(v: &Vec3d) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Plant, RigidBodyState, VehicleModel};

    fn params() -> SensorParams {
        SensorParams {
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
    };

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
        assert!((r.imu.gyro - Vec3::new(0.1, -0.2, 0.3)).norm() < 1e-6);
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
        let mut sensors = Sensors::new(p, 3);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let g = sensors
                .sample(&truth, SensorsDue::default(), 0.00125)
                .imu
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
