//! rtflight-attitude: the attitude law on every attitude estimate and the rate law on every
//! angular-velocity sample (PX4 mc_att_control + mc_rate_control); publishes torque and thrust.
//! A restart resumes the rate integrators and filters from the last checkpoint. A ground
//! station's gain change (`tuning`) applies between two steps.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Stage;
use rtflight_laws::stages::attitude::{AttitudeInputs, AttitudeStage};
use rtflight_msg as msg;
use rtflight_runtime::RunOptions;
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Attitude, |p| {
        let angular_velocity = p.input::<msg::AngularVelocity>()?;
        let attitude = p.input::<msg::Attitude>()?;
        let attitude_setpoint = p.input::<msg::AttitudeSetpoint>()?;
        let status = p.input::<msg::VehicleStatus>()?;
        let allocator_status = p.input::<msg::AllocatorStatus>()?;
        let tuning = p.input::<msg::TuningMsg>()?;
        // A companion program's setpoints (the ground-station endpoint's); flown in Offboard.
        let offboard = p.input::<msg::OffboardSetpoint>()?;
        let torque_thrust = p.output::<msg::TorqueThrustSetpoint>()?;
        let mut stage = AttitudeStage::new(p.params.attitude);
        p.restore(&mut stage)?;
        // Until the commander's status reaches a restarted process, the safety registers.
        let registers = p.registers_status();
        let mut applied_tuning = 0;
        p.run(RunOptions::default(), |s| {
            if let Some(t) = rtflight_runtime::process::new_tuning(&tuning, &mut applied_tuning) {
                stage.retune(&t);
                s.applied_tuning(t.revision);
            }
            let Some(angular_velocity) = angular_velocity.fresh_sample() else {
                return;
            };
            let out = stage.step(&AttitudeInputs {
                angular_velocity,
                attitude: attitude.fresh_sample(),
                attitude_setpoint: attitude_setpoint.fresh_sample(),
                status: status.sample_any_age().or(registers),
                allocator_status: allocator_status.fresh_sample(),
                offboard: offboard.sample_any_age(),
            });
            s.publish(&torque_thrust, &out);
            s.failsafe(msg::FailsafeKind::LevelDescent, stage.on_failsafe());
            s.checkpoint(&mut stage);
        })
    })
}
