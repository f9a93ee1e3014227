//! The actuator stage: the last safety gate before the ESCs. It maps motor commands through
//! the thrust curve to pulse widths, outputs the disarmed value when the commander has not
//! armed the vehicle, and fails safe when motor commands stop arriving: it holds the last
//! command for a bounded time, then outputs the disarmed value. A command older than the
//! last one it took (out of order, a replay) or with a non-finite value is refused: the last
//! valid command stays in force, ageing towards the timeout.
//!
//! SAFETY-CRITICAL: the commander decides `armed`; this stage enforces it.

use super::Stage;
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
    /// The last command taken.
    accepted: Option<Sample<MotorCommands>>,
    /// Commands refused (out of order or non-finite).
    refused: u64,
}

impl ActuatorStage {
    /// A stage driving `channels` outputs.
    pub fn new(params: ActuatorStageParams, channels: usize) -> Self {
        Self {
            params,
            channels: channels.min(MAX_ROTORS) as u8,
            accepted: None,
            refused: 0,
        }
    }

    /// Commands refused so far (out of order or non-finite).
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// `command` if it is newer than (or the same as) the last one taken and finite;
    /// otherwise the last one taken.
    fn take(&mut self, command: Option<Sample<MotorCommands>>) -> Option<Sample<MotorCommands>> {
        let m = command?;
        if self.accepted == Some(m) {
            return self.accepted;
        }
        let n = usize::from(m.value.count).min(MAX_ROTORS);
        let in_order = self
            .accepted
            .is_none_or(|a| m.timestamp_ns > a.timestamp_ns);
        let finite = m.value.control[..n].iter().all(|u| u.is_finite());
        if in_order && finite {
            self.accepted = Some(m);
        } else {
            self.refused += 1;
        }
        self.accepted
    }
}

impl Stage for ActuatorStage {
    type Inputs = ActuatorInputs;
    type Outputs = ActuatorOutputs;

    /// One output update.
    fn step(&mut self, inputs: &ActuatorInputs) -> ActuatorOutputs {
        let mapping = self.params.mapping;
        // SAFETY-CRITICAL: outputs are armed only if the commander says so…
        let armed = inputs.status.is_some_and(|s| s.value.armed);
        // …and only while motor commands are fresh.
        let fresh = self.take(inputs.motors).filter(|m| {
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
                *pwm = motor_to_pwm(*u, true, &mapping);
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
    fn a_non_finite_command_is_refused_and_the_last_valid_one_held_until_the_timeout() {
        let mut s = stage();
        let out = s.step(&ActuatorInputs {
            now_ns: 0,
            motors: motors(0, f32::NAN),
            status: status(true),
        });
        assert_eq!(&out.pwm_us[..4], &[1000; 4], "nothing valid yet: disarmed");
        assert!(!out.armed && out.failsafe);
        s.step(&ActuatorInputs {
            now_ns: 10,
            motors: motors(10, 0.5),
            status: status(true),
        });
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let out = s.step(&ActuatorInputs {
                now_ns: 20,
                motors: motors(20, bad),
                status: status(true),
            });
            assert!(out.armed);
            assert_eq!(
                &out.pwm_us[..4],
                &[1500; 4],
                "{bad}: the last valid command"
            );
        }
        assert_eq!(s.refused(), 4);
        let out = s.step(&ActuatorInputs {
            now_ns: 100_000_011,
            motors: motors(30, f32::NAN),
            status: status(true),
        });
        assert!(!out.armed && out.failsafe, "the held command timed out");
        assert_eq!(&out.pwm_us[..4], &[1000; 4]);
    }

    #[test]
    fn an_out_of_order_command_is_refused() {
        let mut s = stage();
        let run = |s: &mut ActuatorStage, t: u64, u: f32| {
            s.step(&ActuatorInputs {
                now_ns: 50,
                motors: motors(t, u),
                status: status(true),
            })
            .pwm_us[0]
        };
        assert_eq!(run(&mut s, 40, 0.5), 1500);
        assert_eq!(run(&mut s, 30, 0.2), 1500, "older: refused");
        assert_eq!(
            run(&mut s, 40, 0.2),
            1500,
            "a replay of the same time: refused"
        );
        assert_eq!(
            run(&mut s, 40, 0.5),
            1500,
            "the same command again is no news"
        );
        assert_eq!(s.refused(), 2);
        assert_eq!(run(&mut s, 45, 0.2), 1200, "newer: taken");
    }
}
