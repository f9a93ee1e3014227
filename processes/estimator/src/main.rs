//! rtflight-estimator: sensor fusion on every IMU sample; publishes angular velocity every
//! step and attitude, local and global position at their scheduled rates. A restart resumes
//! its state and covariance from the last checkpoint.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::estimator::{EstimateSource, EstimatorInputs, EstimatorStage};
use rtflight_msg as msg;
use rtflight_runtime::{Input, InputPort, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Estimator, |p| {
        let imu: Input<msg::Imu> = p.input()?;
        let baro: Input<msg::Baro> = p.input()?;
        let mag: Input<msg::Mag> = p.input()?;
        let gps: Input<msg::Gps> = p.input()?;
        // DEBUG ONLY ([estimator] debug_ground_truth): the simulator's truth as the estimate.
        let debug_truth = !matches!(p.params.estimator.source, EstimateSource::Sensors);
        let truth: Option<Input<msg::GroundTruth>> =
            if debug_truth { Some(p.input()?) } else { None };
        let angular_velocity = p.output::<msg::AngularVelocity>()?;
        let attitude = p.output::<msg::Attitude>()?;
        let local_position = p.output::<msg::LocalPosition>()?;
        let global_position = p.output::<msg::GlobalPosition>()?;
        let mut stage = EstimatorStage::new(p.schedule, p.params.estimator);
        p.restore(&mut stage)?;
        let mut inputs: Vec<&dyn InputPort> = vec![&imu, &baro, &mag, &gps];
        if let Some(t) = &truth {
            inputs.push(t);
        }
        p.run(&inputs, RunOptions::default(), |s| {
            let Some(imu) = imu.sample() else { return };
            let truth = truth.as_ref().and_then(Input::sample);
            let out = stage.step(
                s.step,
                &EstimatorInputs {
                    imu,
                    baro: baro.sample(),
                    mag: mag.sample(),
                    gps: gps.sample(),
                    truth,
                },
            );
            s.publish(&angular_velocity, &out.angular_velocity);
            if let Some(a) = &out.attitude {
                s.publish(&attitude, a);
            }
            if let Some(l) = &out.local_position {
                s.publish(&local_position, l);
            }
            if let Some(g) = &out.global_position {
                s.publish(&global_position, g);
            }
            s.checkpoint(&stage);
        })
    })
}
