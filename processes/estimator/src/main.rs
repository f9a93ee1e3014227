//! rtflight-estimator: sensor fusion on every IMU sample; publishes angular velocity every
//! step and attitude, local and global position at their scheduled rates, and says when a
//! sensor turns unhealthy or recovers (events). A restart resumes its state and covariance
//! from the last checkpoint.

use rtflight_laws::model::sensor_faults::FaultySensor;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Stage;
use rtflight_laws::stages::estimator::{EstimateSource, EstimatorInputs, EstimatorStage};
use rtflight_msg as msg;
use rtflight_runtime::{Input, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Estimator, |p| {
        let imu = p.input::<msg::Imu>()?;
        let baro = p.input::<msg::Baro>()?;
        let mag = p.input::<msg::Mag>()?;
        let gps = p.input::<msg::Gps>()?;
        // DEBUG ONLY ([estimator] debug_ground_truth): the simulator's truth as the estimate.
        let debug_truth = !matches!(p.params.estimator.source, EstimateSource::Sensors);
        let truth = if debug_truth {
            Some(p.input::<msg::GroundTruth>()?)
        } else {
            None
        };
        let angular_velocity = p.output::<msg::AngularVelocity>()?;
        let attitude = p.output::<msg::Attitude>()?;
        let local_position = p.output::<msg::LocalPosition>()?;
        let global_position = p.output::<msg::GlobalPosition>()?;
        // The filter's report of itself, for the log and tools.
        let status = p.output::<msg::EstimatorStatus>()?;
        let mut stage = EstimatorStage::new(p.schedule, p.params.estimator);
        p.restore(&mut stage)?;
        p.run(RunOptions::default(), |s| {
            let Some(imu) = imu.fresh_sample() else {
                return;
            };
            let truth = truth.as_deref().and_then(Input::fresh_sample);
            let out = stage.step(&EstimatorInputs {
                step: s.step,
                imu,
                baro: baro.fresh_sample(),
                mag: mag.fresh_sample(),
                gps: gps.fresh_sample(),
                truth,
            });
            if let Some(a) = &out.attitude {
                s.publish(&attitude, a);
            }
            if let Some(l) = &out.local_position {
                s.publish(&local_position, l);
            }
            if let Some(g) = &out.global_position {
                s.publish(&global_position, g);
            }
            if let Some(e) = &out.status {
                s.publish(&status, e);
            }
            s.publish(&angular_velocity, &out.angular_velocity);
            for (sensor, health) in FaultySensor::ALL.into_iter().zip(out.health) {
                s.failsafe(
                    msg::FailsafeKind::sensor_unhealthy(sensor),
                    health.is_some(),
                );
                if let Some(kind) = msg::FailsafeKind::sensor_failover(sensor) {
                    s.failsafe(kind, out.imu_vote.failover(sensor));
                }
            }
            s.checkpoint(&mut stage);
        })
    })
}
