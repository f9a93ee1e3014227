//! rtflight-attitude: the attitude law on every attitude estimate and the rate law on every
//! angular-velocity sample (PX4 mc_att_control + mc_rate_control); publishes torque and thrust.
//! A restart resumes the rate integrators and filters from the last checkpoint. A ground
//! station's gain change (`tuning`) applies between two steps.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::attitude::{AttitudeInputs, AttitudeStage};
use rtflight_msg as msg;
use rtflight_runtime::{Input, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Attitude, |p| {
        let angular_velocity: Input<msg::AngularVelocity> = p.input()?;
        let attitude: Input<msg::Attitude> = p.input()?;
        let attitude_setpoint: Input<msg::AttitudeSetpoint> = p.input()?;
        let status: Input<msg::VehicleStatus> = p.input()?;
        let allocator_status: Input<msg::AllocatorStatus> = p.input()?;
        let tuning: Input<msg::TuningMsg> = p.input()?;
        let torque_thrust = p.output::<msg::TorqueThrustSetpoint>()?;
        let mut stage = AttitudeStage::new(p.params.attitude);
        p.restore(&mut stage)?;
        // Until the commander's status reaches a restarted process, the safety registers.
        let registers = p.registers_status();
        let mut applied_tuning = 0;
        let inputs: [&dyn rtflight_runtime::InputPort; 6] = [
            &angular_velocity,
            &attitude,
            &attitude_setpoint,
            &status,
            &allocator_status,
            &tuning,
        ];
        p.run(&inputs, RunOptions::default(), |s| {
            if let Some(t) = rtflight_runtime::process::new_tuning(&tuning, &mut applied_tuning) {
                stage.retune(&t);
                s.applied_tuning(t.revision);
            }
            let Some(angular_velocity) = angular_velocity.sample() else {
                return;
            };
            let out = stage.step(&AttitudeInputs {
                angular_velocity,
                attitude: attitude.sample(),
                attitude_setpoint: attitude_setpoint.sample(),
                status: status.last_sample().or(registers),
                allocator_status: allocator_status.sample(),
            });
            s.publish(&torque_thrust, &out);
            s.failsafe(msg::FailsafeKind::LevelDescent, stage.on_failsafe());
            s.checkpoint(&stage);
        })
    })
}
