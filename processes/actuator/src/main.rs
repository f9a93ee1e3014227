//! rtflight-actuator: the output stage. Enforces disarmed outputs (SAFETY-CRITICAL), maps
//! motor commands to pulse widths and fails safe on stale commands. The backend is the
//! simulator's `actuator_outputs` topic; a hardware backend (MAVLink) plugs in where the
//! outputs are published.

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::actuator::{ActuatorInputs, ActuatorStage};
use rtflight_msg as msg;
use rtflight_runtime::{Input, RunOptions};
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Actuator, |p| {
        let motors: Input<msg::MotorCommands> = p.input()?;
        let status: Input<msg::VehicleStatus> = p.input()?;
        let outputs = p.output::<msg::ActuatorOutputs>()?;
        let channels = p.params.geometry.rotors().len();
        let mut stage = ActuatorStage::new(p.params.actuator, channels);
        // Stateless: a restart (or a spare's activation) only waits here.
        p.restore(&mut stage)?;
        // Until the commander's status reaches a restarted process, the safety registers:
        // a restart never disarms a flying vehicle.
        let registers = p.registers_status();
        // The stage ages the motor commands itself (hold for command_timeout_ms, then disarmed
        // outputs), so it reads them whatever their age. In real time it wakes at least every
        // 10 ms, so stale commands fail safe without a trigger (in lockstep the step clocks it
        // while the motor commands' producer is down).
        let options = RunOptions {
            idle_after: Some(Duration::from_millis(10)),
        };
        p.run(&[&motors, &status], options, |s| {
            // SAFETY-CRITICAL: when the supervisor has given up on the commander nobody can
            // land and disarm the vehicle; the outputs go to their disarmed values.
            let status = if s.supervision.disarm {
                None
            } else {
                status.last_sample().or(registers)
            };
            let out = stage.step(&ActuatorInputs {
                now_ns: s.now_ns,
                motors: motors.last_sample(),
                status,
            });
            s.publish(&outputs, &out);
            s.failsafe(msg::FailsafeKind::OutputsDisarmed, out.failsafe);
        })
    })
}
