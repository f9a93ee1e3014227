use super::*;
use crate::math::{Vec3d, quat_from_euler321, rotate_vector_inverse};
use crate::model::{
    ImuSet, Plant, RigidBodyState, SensorParams, Sensors, SensorsDue, VehicleModel,
};

const DT: f32 = 1.0 / 800.0;

fn sensor_params() -> SensorParams {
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
        gyro_bias: Vec3d::zeros(),
        accel_bias: Vec3d::zeros(),
        gyro_scale_error: Vec3d::zeros(),
        accel_scale_error: Vec3d::zeros(),
        mag_offset: Vec3d::zeros(),
        gps_lag: 0.0,
        gps_wander_horizontal: 0.0,
        gps_wander_vertical: 0.0,
        gps_wander_tau: 30.0,
        mag_field_ned: SensorParams::field_from(0.05, 1.1, 0.5),
        home_lat: 47.397_742,
        home_lon: 8.545_594,
        home_alt: 488.0,
    }
}

fn estimator_params() -> EstimatorParams {
    let mut p = EstimatorParams::default();
    p.attitude.mag_declination = 0.05;
    // Most tests here feed ideal sensors, which repeat themselves.
    p.stale_check = false;
    p
}

fn due(k: u64) -> SensorsDue {
    SensorsDue {
        baro: k.is_multiple_of(16),
        mag: k.is_multiple_of(8),
        gps: k.is_multiple_of(80),
        gps_epoch: k.is_multiple_of(80),
    }
}

/// Runs the estimator on a plant at rest for `steps`, returning the last output.
fn run_static(
    state: RigidBodyState,
    sensors: SensorParams,
    steps: u64,
    est: &mut Estimator,
) -> EstimatorOutput {
    let plant = Plant::new(VehicleModel::x500(), state);
    let mut s = Sensors::new(sensors, 5);
    let mut out = EstimatorOutput::default();
    for k in 0..steps {
        let r = s.sample(&plant.truth(), due(k), f64::from(DT));
        out = est.update(&EstimatorInput::from_readings(0, &r), DT);
    }
    out
}

#[test]
fn noiseless_sensors_give_the_true_attitude_and_position_at_once() {
    let state = RigidBodyState::on_ground(1.0);
    let mut est = Estimator::new(estimator_params());
    let out = run_static(state, sensor_params().noiseless(), 100, &mut est);
    let e = Euler321::from_quat(&out.attitude.q);
    assert!((e.yaw - 1.0).abs() < 1e-3, "{e:?}");
    assert!(e.roll.abs() < 1e-4 && e.pitch.abs() < 1e-4);
    assert!(out.local_position.position.norm() < 1e-3);
    assert!(out.local_position.xy_valid);
    assert!(out.angular_velocity.xyz.norm() < 1e-5);
}

#[test]
fn attitude_converges_from_a_wrong_initial_guess() {
    let state = RigidBodyState::on_ground(-2.0);
    let mut est = Estimator::new(estimator_params());
    run_static(state, sensor_params().noiseless(), 1, &mut est);
    // Disturb the filter: initialise it with a field that points it 23° off in yaw.
    est.attitude = AttitudeEstimator::new(estimator_params().attitude);
    est.attitude
        .initialize(&Vec3::new(0.0, 0.0, -ONE_G), &Vec3::new(0.2, 0.1, 0.4));
    let plant = Plant::new(VehicleModel::x500(), state);
    let mut s = Sensors::new(sensor_params().noiseless(), 5);
    let mut out = EstimatorOutput::default();
    for k in 0..800 * 150 {
        let r = s.sample(&plant.truth(), due(k), f64::from(DT));
        out = est.update(&EstimatorInput::from_readings(k * 1_250_000, &r), DT);
    }
    let e = Euler321::from_quat(&out.attitude.q);
    assert!((e.yaw + 2.0).abs() < 0.02, "{e:?}");
    assert!(e.roll.abs() < 0.01 && e.pitch.abs() < 0.01, "{e:?}");
}

#[test]
fn noisy_sensors_stay_close_to_the_truth() {
    let mut state = RigidBodyState::on_ground(0.5);
    state.attitude = crate::math::Quatd::new(0.99, 0.05, -0.03, 0.1).normalize();
    let truth_q = state.attitude;
    let mut est = Estimator::new(estimator_params());
    let out = run_static(state, sensor_params(), 800 * 30, &mut est);
    let q = out.attitude.q;
    let true_q = Quat::new(
        truth_q.w as f32,
        truth_q.i as f32,
        truth_q.j as f32,
        truth_q.k as f32,
    );
    let err = (crate::math::quat_inverse(&true_q) * q).imag().norm() * 2.0;
    assert!(
        err < 3f32.to_radians(),
        "attitude error {} deg",
        err.to_degrees()
    );
    // The local origin is the first (noisy) GPS fix: express the truth (home) in that frame.
    let lp = out.local_position;
    let (n, e) = MapProjection::new(lp.ref_lat, lp.ref_lon)
        .project(sensor_params().home_lat, sensor_params().home_lon);
    let truth = Vec3::new(
        n as f32,
        e as f32,
        lp.ref_alt - sensor_params().home_alt as f32,
    );
    assert!(
        (lp.position - truth).norm() < 0.5,
        "{:?} vs {truth:?}",
        lp.position
    );
    assert!(out.local_position.velocity.norm() < 0.3);
    assert_eq!(est.counters().imu_rejected, 0);
}

#[test]
fn gyro_bias_is_estimated() {
    let state = RigidBodyState::on_ground(0.0);
    let plant = Plant::new(VehicleModel::x500(), state);
    let mut s = Sensors::new(sensor_params().noiseless(), 5);
    let mut est = Estimator::new(estimator_params());
    let bias = Vec3::new(0.02, -0.015, 0.01);
    let mut out = EstimatorOutput::default();
    for k in 0..800 * 120 {
        let mut r = s.sample(&plant.truth(), due(k), f64::from(DT));
        r.imu.samples_mut()[0].gyro += bias;
        out = est.update(&EstimatorInput::from_readings(0, &r), DT);
    }
    assert!(
        out.angular_velocity.xyz.norm() < 2e-3,
        "{:?}",
        out.angular_velocity.xyz
    );
    let e = Euler321::from_quat(&out.attitude.q);
    assert!(
        e.roll.abs() < 0.02 && e.pitch.abs() < 0.02 && e.yaw.abs() < 0.05,
        "{e:?}"
    );
}

#[test]
fn gps_outliers_and_non_finite_samples_are_rejected_and_counted() {
    let state = RigidBodyState::on_ground(0.0);
    let mut est = Estimator::new(estimator_params());
    let out = run_static(state, sensor_params().noiseless(), 800, &mut est);
    let before = out.local_position.position;
    let plant = Plant::new(VehicleModel::x500(), state);
    let mut s = Sensors::new(sensor_params().noiseless(), 5);
    let r = s.sample(
        &plant.truth(),
        SensorsDue {
            baro: true,
            mag: true,
            gps: true,
            gps_epoch: true,
        },
        f64::from(DT),
    );
    // A 100 m jump north.
    let mut jump = r.gps.unwrap();
    jump.lat += 100.0 / 111_000.0;
    let out = est.update(
        &EstimatorInput {
            time_ns: 0,
            imu: r.imu,
            baro: None,
            mag: None,
            gps: Some(jump),
        },
        DT,
    );
    assert_eq!(est.counters().gps_pos_outliers, 1);
    assert!((out.local_position.position - before).norm() < 0.01);
    // NaN GPS, NaN baro, ∞ mag, NaN IMU.
    let mut nan_gps = r.gps.unwrap();
    nan_gps.lat = f64::NAN;
    nan_gps.vel_ned.x = f32::NAN;
    let bad = EstimatorInput {
        time_ns: 0,
        imu: ImuSet::single(ImuSample {
            gyro: Vec3::new(f32::NAN, 0.0, 0.0),
            accel: r.imu.primary().accel,
        }),
        baro: Some(BaroSample { altitude: f32::NAN }),
        mag: Some(MagSample {
            field: Vec3::new(f32::INFINITY, 0.0, 0.0),
        }),
        gps: Some(nan_gps),
    };
    let out = est.update(&bad, DT);
    let c = est.counters();
    assert_eq!(c.imu_rejected, 1);
    assert_eq!(c.mag_rejected, 1);
    assert_eq!(c.baro_non_finite, 1);
    assert!(
        c.gps_pos_non_finite >= 2 && c.gps_vel_non_finite >= 1,
        "{c:?}"
    );
    assert!(out.attitude.q.coords.iter().all(|v| v.is_finite()));
    assert!(all_finite(&out.local_position.position) && all_finite(&out.angular_velocity.xyz));
}

#[test]
fn a_gps_without_vertical_speed_starts_the_filter_and_fuses_the_horizontal_only() {
    // MAVLink's GPS_RAW_INT: no vertical speed (NaN down), not a fault.
    let state = RigidBodyState::on_ground(0.0);
    let plant = Plant::new(VehicleModel::x500(), state);
    let mut s = Sensors::new(sensor_params().noiseless(), 5);
    let mut est = Estimator::new(estimator_params());
    let mut out = EstimatorOutput::default();
    for k in 0..800 * 5 {
        let mut r = s.sample(&plant.truth(), due(k), f64::from(DT));
        if let Some(g) = r.gps.as_mut() {
            g.vel_ned.z = f32::NAN;
        }
        out = est.update(&EstimatorInput::from_readings(0, &r), DT);
    }
    let c = est.counters();
    assert_eq!(
        (c.gps_vel_non_finite, c.gps_pos_non_finite),
        (0, 0),
        "{c:?}"
    );
    assert!(out.local_position.xy_valid);
    assert!(
        out.local_position.position.norm() < 0.05,
        "{:?}",
        out.local_position.position
    );
    assert!(
        out.local_position.velocity.norm() < 0.05,
        "{:?}",
        out.local_position.velocity
    );
    assert!(all_finite(&out.local_position.velocity));
}

#[test]
fn tracks_a_constant_climb() {
    // Vehicle climbing at 2 m/s with level attitude (kinematic truth, accelerometer reads 1 g).
    let mut est = Estimator::new(estimator_params());
    let mut s = Sensors::new(sensor_params(), 11);
    let mut out = EstimatorOutput::default();
    for k in 0..800 * 10 {
        let mut state = RigidBodyState::on_ground(0.0);
        let t = f64::from(k as u32) * f64::from(DT);
        state.position.z = -2.0 * t - 1.0;
        state.velocity.z = -2.0;
        let mut plant_truth =
            Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.0)).truth();
        plant_truth.state = state;
        plant_truth.on_ground = false;
        let r = s.sample(&plant_truth, due(k), f64::from(DT));
        out = est.update(&EstimatorInput::from_readings(0, &r), DT);
    }
    let true_z = -2.0 * (800.0 * 10.0 - 1.0) * DT - 1.0;
    // The origin is the first (noisy, σ = 0.5 m) fix at z = −1.
    assert!(
        (out.local_position.position.z - (true_z + 1.0)).abs() < 1.5,
        "{}",
        out.local_position.position.z
    );
    assert!((out.local_position.velocity.z + 2.0).abs() < 0.2);
    let _ = rotate_vector_inverse(&quat_from_euler321(0.0, 0.0, 0.0), &Vec3::zeros());
}

/// The legacy filter's heading gate: a field rotated 90° (a compass mounted wrong) is refused
/// and counted, the heading holds on the gyro, and the health monitor calls the sensor
/// rejected; after MAG_REJECT_TIMEOUT_S the field is taken again.
/// A vehicle at rest heading 0.7 rad, its sensors `sensors`: a function that runs an
/// estimator over IMU steps `from..to`, the compass turned 90° about the body z axis (a
/// compass mounted wrong) when `turned`, and gives the last output.
fn compass_flight(
    sensors: SensorParams,
) -> impl FnMut(&mut Estimator, u64, u64, bool) -> EstimatorOutput {
    let plant = Plant::new(VehicleModel::x500(), RigidBodyState::on_ground(0.7));
    let mut s = Sensors::new(sensors, 5);
    move |est: &mut Estimator, from: u64, to: u64, turned: bool| {
        let mut out = EstimatorOutput::default();
        for k in from..to {
            let mut r = s.sample(&plant.truth(), due(k), f64::from(DT));
            if turned && let Some(m) = r.mag.as_mut() {
                m.field = Vec3::new(m.field.y, -m.field.x, m.field.z);
            }
            out = est.update(&EstimatorInput::from_readings(k * 1_250_000, &r), DT);
        }
        out
    }
}

#[test]
fn the_complementary_pair_refuses_a_compass_pointing_elsewhere() {
    let mut est = Estimator::new(estimator_params());
    let mut run = compass_flight(sensor_params().noiseless());
    run(&mut est, 0, 800, false);
    let before = est.counters().mag_rejected;
    // The turn the gyro did not see: out at once, for the compass check's hold (2 s) ...
    let out = run(&mut est, 800, 800 * 2, true);
    assert_eq!(
        out.health[FaultySensor::Mag as usize],
        Some(crate::estimation::sensor_health::Unhealthy::Inconsistent)
    );
    // Only its first sample reached the filter (a lone outlier is no fault to the check).
    assert_eq!(est.counters().mag_rejected, before + 1);
    // ... then the heading gate refuses it.
    let out = run(&mut est, 800 * 2, 800 * 6, true);
    assert!(
        est.counters().mag_rejected > before + 250,
        "{:?}",
        est.counters()
    );
    let yaw = Euler321::from_quat(&out.attitude.q).yaw;
    assert!((yaw - 0.7).abs() < 0.01, "the heading held: {yaw}");
    assert_eq!(
        out.health[FaultySensor::Mag as usize],
        Some(crate::estimation::sensor_health::Unhealthy::Rejected)
    );
    // Ten seconds of refusals: the field is taken again (no longer counted as refused).
    run(&mut est, 800 * 6, 800 * 12, true);
    let refused = est.counters().mag_rejected;
    run(&mut est, 800 * 12, 800 * 14, true);
    assert_eq!(
        est.counters().mag_rejected,
        refused,
        "taken again after 10 s"
    );
}

#[test]
fn a_compass_turned_where_the_gyro_saw_no_turn_is_kept_from_the_ekf_until_it_is_back() {
    let mut est = Estimator::new(EstimatorParams {
        filter: EstimatorFilter::Ekf,
        ..estimator_params()
    });
    let mut run = compass_flight(sensor_params());
    let mag = FaultySensor::Mag as usize;
    let fused = |est: &Estimator| est.ekf.as_ref().map_or(0, |e| e.counts.mag_fused);
    let out = run(&mut est, 0, 800 * 3, false);
    assert_eq!(out.health[mag], None);
    let before = fused(&est);
    assert!(before > 100, "the compass is fused");
    // Turned 90° about the body z axis: out from the second sample (two 100 Hz periods).
    let out = run(&mut est, 800 * 3, 800 * 3 + 17, true);
    assert_eq!(
        out.health[mag],
        Some(crate::estimation::sensor_health::Unhealthy::Inconsistent)
    );
    // The EKF runs EKF2_DELAY_MAX (0.2 s) behind: what it fuses after that is the fault's.
    run(&mut est, 800 * 3 + 17, 800 * 3 + 200, true);
    let queued = fused(&est);
    let out = run(&mut est, 800 * 3 + 200, 800 * 4, true);
    assert_eq!(
        out.health[mag],
        Some(crate::estimation::sensor_health::Unhealthy::Inconsistent)
    );
    // Its first sample went in before the check had a second opinion; no other.
    let during = fused(&est);
    assert!(during <= queued + 1, "{before} {queued} {during}");
    // Back: consistent with the reference it held, healthy and fused again at once.
    let out = run(&mut est, 800 * 4, 800 * 4 + 16, false);
    assert_eq!(out.health[mag], None);
    run(&mut est, 800 * 4 + 16, 800 * 5, false);
    assert!(fused(&est) > during + 50);
}
