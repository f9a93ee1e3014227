//! rtflight-position: the position controller (PX4 mc_pos_control) with the mission flight
//! task; turns the setpoint triplet and the local position into an attitude setpoint. A
//! restart resumes its integrators, hover thrust and takeoff state from the last checkpoint
//! (warm), or knows, cold, that an armed and airborne vehicle is flying. A ground station's
//! gain change (`tuning`) applies between two steps.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Stage;
use rtflight_laws::stages::position::{PositionInputs, PositionStage};
use rtflight_msg as msg;
use rtflight_runtime::{Restored, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Position, |p| {
        let local_position = p.input::<msg::LocalPosition>()?;
        let setpoint = p.input::<msg::PositionSetpoint>()?;
        let status = p.input::<msg::VehicleStatus>()?;
        let tuning = p.input::<msg::TuningMsg>()?;
        // A companion program's setpoints (the ground-station endpoint's); flown in Offboard.
        let offboard = p.input::<msg::OffboardSetpoint>()?;
        let attitude_setpoint = p.output::<msg::AttitudeSetpoint>()?;
        let local_setpoint = p.output::<msg::LocalPositionSetpoint>()?;
        let mut stage = PositionStage::new(p.params.position);
        if let Restored::Cold { .. } = p.restore(&mut stage)? {
            stage.resume_cold();
        }
        // Until the commander's status reaches a restarted process, the safety registers.
        let registers = p.registers_status();
        let mut applied_tuning = 0;
        p.run(RunOptions::default(), |s| {
            if let Some(t) = rtflight_runtime::process::new_tuning(&tuning, &mut applied_tuning) {
                stage.retune(&t);
                s.applied_tuning(t.revision);
            }
            let Some(local_position) = local_position.fresh_sample() else {
                return;
            };
            let out = stage.step(&PositionInputs {
                local_position,
                setpoint: setpoint.fresh_sample(),
                status: status.sample_any_age().or(registers),
                offboard: offboard.sample_any_age(),
            });
            s.publish(&attitude_setpoint, &out.attitude_setpoint);
            s.publish(&local_setpoint, &out.local_setpoint);
            s.failsafe(msg::FailsafeKind::PositionFallback, out.failsafe);
            s.checkpoint(&mut stage);
        })
    })
}
