//! The actuator stage: the last safety gate before the ESCs. It maps motor commands through
//! the thrust curve to pulse widths, outputs the disarmed value when the commander has not
//! armed the vehicle, and fails safe when motor commands stop arriving: it holds the last
//! command for a bounded time, then outputs the disarmed value.
//!
//! SAFETY-CRITICAL: the commander decides `armed`; this stage enforces it.

use super::types::{ActuatorOutputs, MotorCommands, Sample, VehicleStatus};
use crate::control::output_mapping::{OutputMappingParams, motor_to_pwm};
use crate::model::MAX_ROTORS;
use serde::{Deserialize, Serialize};

/// Actuator stage configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorStageParams {
    /// Thrust curve and PWM range (THR_MDL_FAC, PWM_MAIN_MIN/MAX/DIS).
    pub mapping: OutputMappingParams,
    /// Hold the last motor command at most this long when no new one arrives [ns]; then
    /// output disarmed values.
    pub command_timeout_ns: u64,
}

/// Inputs of one actuator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorInputs {
    /// Time now, in the same clock as sample times [ns].
    pub now_ns: u64,
    /// Latest motor commands.
    pub motors: Option<Sample<MotorCommands>>,
    /// Latest vehicle status.
    pub status: Option<Sample<VehicleStatus>>,
}

/// Actuator stage.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ActuatorStage {
    params: ActuatorStageParams,
    channels: u8,
}

impl ActuatorStage {
    /// A stage driving `channels` outputs.
    pub fn new(params: ActuatorStageParams, channels: usize) -> Self {
        Self {
            params,
            channels: channels.min(MAX_ROTORS) as u8,
        }
    }

    /// One output update.
    pub fn step(&mut self, inputs: &ActuatorInputs) -> ActuatorOutputs {
        let mapping = &self.params.mapping;
        // SAFETY-CRITICAL: outputs are armed only if the commander says so…
        let armed = inputs.status.is_some_and(|s| s.value.armed);
        // …and only while motor commands are fresh.
        let fresh = inputs.motors.filter(|m| {
            inputs.now_ns.saturating_sub(m.timestamp_ns) <= self.params.command_timeout_ns
        });
        let mut out = ActuatorOutputs {
            armed: false,
            failsafe: armed && fresh.is_none(),
            pwm_us: [0; MAX_ROTORS],
            count: self.channels,
        };
        for pwm in out.pwm_us.iter_mut().take(usize::from(self.channels)) {
            *pwm = mapping.pwm_disarmed;
        }
        if let (true, Some(m)) = (armed, fresh) {
            out.armed = true;
            let n = usize::from(self.channels.min(m.value.count));
            for (pwm, u) in out.pwm_us.iter_mut().zip(m.value.control.iter()).take(n) {
                *pwm = motor_to_pwm(*u, true, mapping);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::types::FlightMode;

    fn stage() -> ActuatorStage {
        ActuatorStage::new(
            ActuatorStageParams {
                mapping: OutputMappingParams::default(),
                command_timeout_ns: 100_000_000,
            },
            4,
        )
    }

    fn motors(t: u64, u: f32) -> Option<Sample<MotorCommands>> {
        let mut m = MotorCommands {
            count: 4,
            ..MotorCommands::default()
        };
        m.control[..4].fill(u);
        Some(Sample::new(0, t, m))
    }

    fn status(armed: bool) -> Option<Sample<VehicleStatus>> {
        Some(Sample::new(
            0,
            0,
            VehicleStatus {
                armed,
                mode: FlightMode::Mission,
                ..VehicleStatus::default()
            },
        ))
    }

    #[test]
    fn disarmed_outputs_the_disarmed_value_whatever_the_command() {
        let out = stage().step(&ActuatorInputs {
            now_ns: 0,
            motors: motors(0, 0.8),
            status: status(false),
        });
        assert!(!out.armed && !out.failsafe);
        assert_eq!(&out.pwm_us[..4], &[1000; 4]);
        let out = stage().step(&ActuatorInputs {
            now_ns: 0,
            motors: motors(0, 0.8),
            status: None,
        });
        assert!(!out.armed);
    }

    #[test]
    fn armed_maps_commands_to_pulse_widths() {
        let out = stage().step(&ActuatorInputs {
            now_ns: 0,
            motors: motors(0, 0.5),
            status: status(true),
        });
        assert!(out.armed);
        assert_eq!(&out.pwm_us[..4], &[1500; 4]);
        assert_eq!(out.pwm_us[4], 0);
    }

    #[test]
    fn stale_commands_are_held_for_the_timeout_then_disarmed() {
        let mut s = stage();
        let held = s.step(&ActuatorInputs {
            now_ns: 100_000_000,
            motors: motors(0, 0.5),
            status: status(true),
        });
        assert!(held.armed && !held.failsafe);
        let stale = s.step(&ActuatorInputs {
            now_ns: 100_000_001,
            motors: motors(0, 0.5),
            status: status(true),
        });
        assert!(!stale.armed && stale.failsafe);
        assert_eq!(&stale.pwm_us[..4], &[1000; 4]);
        let none = s.step(&ActuatorInputs {
            now_ns: 0,
            motors: None,
            status: status(true),
        });
        assert!(!none.armed && none.failsafe);
    }

    #[test]
    fn nan_commands_output_the_disarmed_value() {
        let out = stage().step(&ActuatorInputs {
            now_ns: 0,
            motors: motors(0, f32::NAN),
            status: status(true),
        });
        assert_eq!(&out.pwm_us[..4], &[1000; 4]);
    }
}
