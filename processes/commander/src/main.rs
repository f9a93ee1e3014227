//! rtflight-commander: arming, flight mode, land detection and mission progress; publishes
//! the vehicle status and the position setpoint triplet at the navigator rate.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::commander::{CommanderInputs, CommanderStage};
use rtflight_msg as msg;
use rtflight_runtime::{Input, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Commander, |p| {
        let local_position: Input<msg::LocalPosition> = p.input()?;
        let global_position: Input<msg::GlobalPosition> = p.input()?;
        let attitude_setpoint: Input<msg::AttitudeSetpoint> = p.input()?;
        let command: Input<msg::OperatorCommand> = p.input()?;
        let status = p.output::<msg::VehicleStatus>()?;
        let setpoint = p.output::<msg::PositionSetpoint>()?;
        let mut stage = CommanderStage::new(p.params.commander, p.params.mission);
        p.run(
            &[
                &local_position,
                &global_position,
                &attitude_setpoint,
                &command,
            ],
            RunOptions::default(),
            |s| {
                let Some(local_position) = local_position.sample() else {
                    return;
                };
                let out = stage.step(&CommanderInputs {
                    local_position,
                    global_position: global_position.sample(),
                    attitude_setpoint: attitude_setpoint.sample(),
                    command: command.latest().map(|c| c.value),
                });
                s.publish(&status, &out.status);
                s.publish(&setpoint, &out.setpoint);
            },
        )
    })
}
