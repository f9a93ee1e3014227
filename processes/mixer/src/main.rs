//! rtflight-mixer: control allocation (PX4 control_allocator) of every torque/thrust setpoint
//! to motor commands, with the allocator status fed back to the rate law.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Stage;
use rtflight_laws::stages::mixer::{MixerInputs, MixerStage};
use rtflight_msg as msg;
use rtflight_runtime::{RunOptions, StartError};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Mixer, |p| {
        let setpoint = p.input::<msg::TorqueThrustSetpoint>()?;
        let motors = p.output::<msg::MotorCommands>()?;
        let status = p.output::<msg::AllocatorStatus>()?;
        let mut stage = MixerStage::new(&p.params.geometry, &p.params.allocator).map_err(|e| {
            StartError::Law {
                what: format!("{}: [mixer]", p.config.file),
                reason: e.to_string(),
            }
        })?;
        // Stateless: a restart (or a spare's activation) only waits here.
        p.restore(&mut stage)?;
        p.run(RunOptions::default(), |s| {
            let Some(sp) = setpoint.fresh_sample() else {
                return;
            };
            let out = stage.step(&MixerInputs { setpoint: sp.value });
            s.publish(&motors, &out.motors);
            s.publish(&status, &out.status);
        })
    })
}
