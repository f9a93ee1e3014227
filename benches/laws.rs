#![allow(
    clippy::expect_used,
    reason = "benchmarks: a failed expect aborts the benchmark with the reason"
)]

//! Time per update of each law and per plant step, and the in-process simulation's
//! real-time factor (criterion; compare figures within one run on one machine).

use criterion::{Criterion, criterion_group, criterion_main};
use rtflight_laws::control::allocation::{ControlAllocator, ControlSetpoint};
use rtflight_laws::control::attitude_control::AttitudeControl;
use rtflight_laws::control::position_control::{
    PositionControl, PositionControlInput, PositionControlLimits, PositionControlStates,
    TrajectorySetpoint,
};
use rtflight_laws::control::rate_control::{RateControl, RateControlInput};
use rtflight_laws::estimation::{Estimator, EstimatorFilter, EstimatorInput, EstimatorParams};
use rtflight_laws::math::{Vec3, quat_from_euler321};
use rtflight_laws::model::{MotorInput, Plant, RigidBodyState, Sensors, SensorsDue};
use rtflight_laws::sim::{ReferenceSim, StackParams};
use std::hint::black_box;
use std::time::Instant;

fn params() -> StackParams {
    let config = rtflight_config::Config::embedded_default().expect("config");
    let mission = rtflight_config::default_mission().expect("mission");
    config.stack_params(&mission).expect("params")
}

fn laws(c: &mut Criterion) {
    let p = params();
    let mut position = PositionControl::new(&p.position.control);
    let input = PositionControlInput {
        setpoint: TrajectorySetpoint::position(Vec3::new(10.0, -5.0, -10.0), 0.3),
        states: PositionControlStates {
            position: Vec3::new(0.0, 0.0, -8.0),
            velocity: Vec3::new(1.0, 0.5, -0.2),
            acceleration: Vec3::zeros(),
            yaw: 0.1,
        },
        limits: PositionControlLimits {
            vel_horizontal: 5.0,
            vel_up: 3.0,
            vel_down: 1.5,
            thr_min: 0.12,
            thr_max: 1.0,
            tilt: 45f32.to_radians(),
        },
    };
    c.bench_function("position_control/update", |b| {
        b.iter(|| black_box(position.update(black_box(&input), 0.01)))
    });

    let attitude = AttitudeControl::new(&p.attitude.attitude);
    let q = quat_from_euler321(0.1, -0.2, 0.3);
    let q_d = quat_from_euler321(-0.3, 0.2, 1.0);
    c.bench_function("attitude_control/update", |b| {
        b.iter(|| black_box(attitude.update(black_box(&q), black_box(&q_d), 0.1)))
    });

    let mut rate = RateControl::new(&p.attitude.rate);
    let rin = RateControlInput {
        rate: Vec3::new(0.1, -0.2, 0.05),
        rate_sp: Vec3::new(0.5, 0.3, -0.2),
        angular_accel: Vec3::new(1.0, 0.0, -1.0),
        landed: false,
        saturation_positive: [false; 3],
        saturation_negative: [false; 3],
    };
    c.bench_function("rate_control/update", |b| {
        b.iter(|| black_box(rate.update(black_box(&rin), 0.00125)))
    });

    let allocator = ControlAllocator::new(&p.geometry, &p.allocator).expect("allocator");
    let sp = ControlSetpoint {
        torque: Vec3::new(0.3, -0.2, 0.1),
        thrust: Vec3::new(0.0, 0.0, -0.8),
    };
    c.bench_function("control_allocation/allocate (saturated)", |b| {
        b.iter(|| black_box(allocator.allocate(black_box(&sp))))
    });

    let mut state = RigidBodyState::on_ground(0.0);
    state.position.z = -100.0;
    let mut plant = Plant::new(p.plant.vehicle, state);
    let mut cmd = MotorInput {
        armed: true,
        command: [0.0; 16],
    };
    cmd.command[..4].fill(0.73);
    c.bench_function("plant/step (RK4)", |b| {
        b.iter(|| plant.step(black_box(&cmd), 1.0 / 800.0))
    });

    // Each filter on the same sensor stream (the plant hovering at 100 m): the complementary
    // pair and the EKF, per 800 Hz IMU sample (the EKF predicts every 8th, fuses what its
    // delayed horizon reached).
    for filter in [EstimatorFilter::Complementary, EstimatorFilter::Ekf] {
        let mut sensors = Sensors::new(p.plant.sensors, 1);
        let truth = plant.truth();
        let mut estimator = Estimator::new(EstimatorParams {
            filter,
            ..p.estimator.estimator
        });
        let mut k = 0u64;
        let name = format!("sensors+estimator/step ({})", filter.name());
        c.bench_function(&name, |b| {
            b.iter(|| {
                k += 1;
                let due = SensorsDue {
                    baro: k.is_multiple_of(16),
                    mag: k.is_multiple_of(8),
                    gps: k.is_multiple_of(80),
                    gps_epoch: k.is_multiple_of(80),
                };
                let r = sensors.sample(&truth, due, 1.0 / 800.0);
                black_box(estimator.update(
                    &EstimatorInput::from_readings(k * 1_250_000, &r),
                    1.0 / 800.0,
                ))
            })
        });
    }

    let mut sim = ReferenceSim::new(&p).expect("sim");
    c.bench_function("reference_sim/step (all stages, 800 Hz)", |b| {
        b.iter(|| black_box(sim.step()))
    });
}

/// The in-process reference's real-time factor over the whole default mission, printed as
/// percentiles of five runs (not a criterion timing: one run takes ~0.1 s).
fn real_time_factor(_: &mut Criterion) {
    let p = params();
    let mut factors = Vec::new();
    for _ in 0..5 {
        let mut sim = ReferenceSim::new(&p).expect("sim");
        let start = Instant::now();
        let mut steps = 0u64;
        while !sim.status().is_some_and(|s| s.mission_completed) && steps < 800 * 300 {
            sim.step();
            steps += 1;
        }
        let sim_s = steps as f64 / 800.0;
        factors.push(sim_s / start.elapsed().as_secs_f64());
    }
    factors.sort_by(f64::total_cmp);
    println!(
        "reference_sim/real_time_factor (default survey mission, 5 runs): min {:.0}x, median {:.0}x, max {:.0}x",
        factors[0], factors[2], factors[4]
    );
}

criterion_group!(benches, laws, real_time_factor);
criterion_main!(benches);
