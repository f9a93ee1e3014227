//! One flight's configuration and mission with every override applied, in one place and in
//! one order, before any stage parameter is built: the configuration file, then the mission
//! file's own choice of setpoint generation, then the command line, then PX4 parameters by
//! name (a replayed log's, then the user's `--param`). Each override is validated as the file
//! is; a rejected one changes nothing.

use crate::{Config, ConfigError, MissionFile};
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::sim::StackParams;
use rtflight_laws::stages::position::MissionTrajectory;
use std::path::Path;

/// What overrides the configuration file for one flight, beyond the mission file's own
/// `trajectory`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// The mission setpoint generation (over the mission file's and `[position]
    /// trajectory`).
    pub trajectory: Option<MissionTrajectory>,
    /// The thrust-vector → attitude conversion (`--attitude-setpoint`).
    pub attitude_setpoint: Option<AttitudeSetpointConversion>,
    /// PX4 parameters by name, applied last, in order (a replayed log's, then `--param`).
    pub params: Vec<(String, f64)>,
}

/// What one flight flies: the configuration with every override applied, and the mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// The configuration in force.
    pub config: Config,
    /// The mission.
    pub mission: MissionFile,
}

impl Flight {
    /// Loads the configuration (the embedded default without a file) and the mission (the
    /// embedded survey without one), and applies `overrides` over the mission's own choices.
    pub fn load(
        config: Option<&Path>,
        mission: Option<&Path>,
        overrides: &Overrides,
    ) -> Result<Self, ConfigError> {
        let config = match config {
            Some(p) => Config::load(p)?,
            None => Config::embedded_default()?,
        };
        let mission = match mission {
            Some(p) => crate::load_mission(p)?,
            None => crate::default_mission()?,
        };
        Self::new(config, mission, overrides)
    }

    /// `config` flying `mission`, with the mission's own choices and then `overrides` applied.
    pub fn new(
        mut config: Config,
        mission: MissionFile,
        overrides: &Overrides,
    ) -> Result<Self, ConfigError> {
        let mission_choice = Overrides {
            trajectory: mission.trajectory,
            ..Overrides::default()
        };
        config.apply(&mission_choice)?;
        config.apply(overrides)?;
        Ok(Self { config, mission })
    }

    /// The law and stage parameters of the flight.
    pub fn stack_params(&self) -> Result<StackParams, ConfigError> {
        self.config.stack_params(&self.mission)
    }
}

impl Config {
    /// Applies `overrides`, each checked as the file is; on an error nothing changes.
    pub fn apply(&mut self, overrides: &Overrides) -> Result<(), ConfigError> {
        let before = self.clone();
        let result = self.apply_in_order(overrides);
        if result.is_err() {
            *self = before;
        }
        result
    }

    fn apply_in_order(&mut self, overrides: &Overrides) -> Result<(), ConfigError> {
        if let Some(t) = overrides.trajectory {
            self.position.trajectory = t;
        }
        if let Some(a) = overrides.attitude_setpoint {
            self.position.attitude_setpoint = a;
        }
        for (name, value) in &overrides.params {
            self.set_px4_param(name, *value)?;
        }
        self.validate()
    }
}
