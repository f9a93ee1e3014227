//! rtflight's configuration: one TOML file with a table per stage, keys named after PX4
//! parameters (so tuning carries over), PX4 defaults, PX4 ranges, and errors that name the
//! file, the key and the reason. Every option is typed when it is read (a choice among names
//! is an enumeration, an address an [`Endpoint`]), the code's defaults are those of
//! `config/default.toml` ([`Config::to_toml`] prints every key), every override of a flight
//! comes in through [`Flight::load`], and [`Config::stack_params`] is the one place where
//! parameters become law parameters (degrees → radians and the like), PX4's
//! `parameters_update()`.

pub mod endpoint;
pub mod error;
pub mod links;
pub mod mission_file;
pub mod mixer;
pub mod options;
pub mod overrides;
pub mod params;
pub mod plan;
mod print;
pub mod qgc_params;
pub mod runtime;
pub mod sections;
mod stack_params;

pub use endpoint::Endpoint;
pub use error::ConfigError;
pub use links::{GcsLinks, OutputLink, OutputProtocol, SimulatorEnd, read_signing_key};
pub use mission_file::{
    MissionFile, PAPER_MISSION, default_mission, load_mission, paper_mission, parse_mission,
};
pub use options::{Airframe, EscOnTimeout, OutputBackend, OutputProtocolKind, Profile};
pub use overrides::{Flight, Overrides};
pub use params::ParamNumber;
pub use plan::{PlanFile, parse_plan, parse_plan_mission};
pub use qgc_params::{import_params, read_params, write_params};
pub use runtime::{Placement, RestartPolicy, RoleSection, RuntimeSection, Supervision};
pub use sections::*;

use mixer::MixerSection;
use rtflight_laws::control::allocation::Geometry;
use rtflight_laws::math::{Vec3, Vec3d};
use rtflight_laws::model::{RotorModel, VehicleModel};
use rtflight_laws::schedule::{Rates, Role, Schedule};
use std::collections::BTreeMap;

/// The default configuration (gz x500, PX4 defaults), embedded so `rtflight fly` works
/// from any directory. Every value it sets is the code's default too (a test holds them
/// equal), so a configuration that sets less flies the same stack.
pub const DEFAULT_CONFIG: &str = include_str!("../../../config/default.toml");
/// Name used in errors for the embedded default configuration.
pub const DEFAULT_CONFIG_NAME: &str = "<embedded config/default.toml>";

/// Most output channels a MAVLink output backend drives (HIL_ACTUATOR_CONTROLS carries 16;
/// `rtflight-link` asserts it).
pub const MAX_OUTPUT_CHANNELS: usize = 16;

/// One PX4-named parameter of a configuration (what a ground station lists and sets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Param {
    /// The PX4 name (upper case, at most 16 characters).
    pub name: &'static str,
    /// The TOML section it lives in (`"position"`, `"actuator.mavlink"`, …).
    pub section: &'static str,
    /// Its value.
    pub value: ParamNumber,
}

/// `true` for a PX4 parameter name (no lower-case letter); rtflight's own settings are
/// lower case.
fn is_px4_name(name: &str) -> bool {
    !name.chars().any(|c| c.is_ascii_lowercase())
}

/// `MC_AIRMODE`'s value of an airmode.
fn mc_airmode(airmode: rtflight_laws::control::allocation::Airmode) -> i32 {
    use rtflight_laws::control::allocation::Airmode;
    match airmode {
        Airmode::Disabled => 0,
        Airmode::RollPitch => 1,
        Airmode::RollPitchYaw => 2,
    }
}

/// Calls `$body` with `$s` bound to every `param_section!` section of `$config` and
/// `$section` to its TOML section name (the mixer, declared by hand, is not among them).
macro_rules! each_section {
    ($config:expr, |$s:ident, $section:ident| $body:expr) => {
        each_section!(@ $config, $s, $section, $body;
            vehicle: VehicleSection,
            stack: StackSection,
            simulator_mavlink: SimulatorMavlinkSection,
            gcs: GcsSection,
            logger: LoggerSection,
            schedule: ScheduleSection,
            plant: PlantSection,
            estimator: EstimatorSection,
            commander: CommanderSection,
            position: PositionSection,
            attitude: AttitudeSection,
            rate: RateSection,
            actuator: ActuatorSection,
            actuator_mavlink: ActuatorMavlinkSection,
            runtime: RuntimeSection)
    };
    (@ $config:expr, $s:ident, $section:ident, $body:expr; $($field:ident: $ty:ty),*) => {$(
        {
            let $s = &$config.$field;
            let $section: &'static str = <$ty>::SECTION;
            $body
        }
    )*};
}

/// `[logger]`: its own keys, and the per-topic intervals of `[logger.interval_ms]` (a
/// negative or non-integral interval is an error here; the logged topics' names are the
/// logger's, which checks them: `rtflight_ulog::topics::log_intervals_us`).
type LoggerTables = (Option<toml::Table>, BTreeMap<String, u32>);

fn read_logger(table: Option<&toml::Table>, file: &str) -> Result<LoggerTables, ConfigError> {
    let mut intervals = BTreeMap::new();
    let Some(table) = table else {
        return Ok((None, intervals));
    };
    match table.get("interval_ms") {
        None => {}
        Some(toml::Value::Table(t)) => {
            for (name, value) in t {
                let ms = value
                    .as_integer()
                    .filter(|ms| (0..=3_600_000).contains(ms))
                    .ok_or_else(|| {
                        ConfigError::new(
                            file,
                            format!("[logger.interval_ms] {name}"),
                            format!(
                                "= {value} must be a whole number of milliseconds in [0, 3600000]"
                            ),
                        )
                    })?;
                intervals.insert(name.clone(), ms as u32);
            }
        }
        Some(other) => {
            return Err(ConfigError::new(
                file,
                "[logger.interval_ms]",
                format!("must be a table, not {}", other.type_str()),
            ));
        }
    }
    let own = table
        .iter()
        .filter(|(k, _)| k.as_str() != "interval_ms")
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    Ok((Some(own), intervals))
}

/// The tables of `[<name>.<sub>]`: `name`'s own keys, and the sub-table `sub` (which must be
/// a table).
type SplitTable = (Option<toml::Table>, Option<toml::Table>);

fn split_table(
    table: Option<&toml::Table>,
    name: &str,
    sub: &str,
    file: &str,
) -> Result<SplitTable, ConfigError> {
    let Some(table) = table else {
        return Ok((None, None));
    };
    let inner = match table.get(sub) {
        None => None,
        Some(toml::Value::Table(m)) => Some(m.clone()),
        Some(other) => {
            return Err(ConfigError::new(
                file,
                format!("[{name}.{sub}]"),
                format!("must be a table, not {}", other.type_str()),
            ));
        }
    };
    let own = table
        .iter()
        .filter(|(k, _)| k.as_str() != sub)
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    Ok((Some(own), inner))
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Where it was read from.
    pub file: String,
    /// `[vehicle]`.
    pub vehicle: VehicleSection,
    /// `[schedule]`.
    pub schedule: ScheduleSection,
    /// `[plant]`.
    pub plant: PlantSection,
    /// `[estimator]`.
    pub estimator: EstimatorSection,
    /// `[commander]`.
    pub commander: CommanderSection,
    /// `[position]`.
    pub position: PositionSection,
    /// `[attitude]`.
    pub attitude: AttitudeSection,
    /// `[rate]`.
    pub rate: RateSection,
    /// `[mixer]`.
    pub mixer: MixerSection,
    /// `[actuator]`.
    pub actuator: ActuatorSection,
    /// `[actuator.mavlink]`.
    pub actuator_mavlink: ActuatorMavlinkSection,
    /// `[stack]`: which processes form the stack.
    pub stack: StackSection,
    /// `[simulator.mavlink]`: PX4's simulator MAVLink API.
    pub simulator_mavlink: SimulatorMavlinkSection,
    /// `[gcs]`: the ground-station endpoint.
    pub gcs: GcsSection,
    /// `[logger]`: the flight logger.
    pub logger: LoggerSection,
    /// `[logger.interval_ms]`: the least interval between two logged samples of a topic,
    /// by PX4 topic name [ms] (a topic not listed: every sample).
    pub log_intervals_ms: BTreeMap<String, u32>,
    /// `[runtime]`.
    pub runtime: RuntimeSection,
    /// `[runtime.<role>]`, indexed by `Role as usize`.
    pub roles: [RoleSection; Role::COUNT],
}

const SECTIONS: [&str; 15] = [
    "vehicle",
    "gcs",
    "logger",
    "stack",
    "simulator",
    "schedule",
    "plant",
    "estimator",
    "commander",
    "position",
    "attitude",
    "rate",
    "mixer",
    "actuator",
    "runtime",
];

impl Config {
    /// Reads and validates a configuration file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(&file, "", format!("cannot read: {e}")))?;
        Self::parse(&text, &file)
    }

    /// The embedded default configuration.
    pub fn embedded_default() -> Result<Self, ConfigError> {
        Self::parse(DEFAULT_CONFIG, DEFAULT_CONFIG_NAME)
    }

    /// Parses and validates `text`; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        let root: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ConfigError::new(file, "", format!("is not valid TOML: {e}"))
        })?;
        for key in root.keys() {
            if !SECTIONS.contains(&key.as_str()) {
                return Err(ConfigError::new(
                    file,
                    format!("[{key}]"),
                    format!(
                        "is not a known section (expected one of {})",
                        SECTIONS.join(", ")
                    ),
                ));
            }
        }
        let t = |name: &str| params::sub_table(&root, name, file);
        let runtime_table = t("runtime")?;
        let runtime_globals: Option<toml::Table> = runtime_table.map(|rt| {
            rt.iter()
                .filter(|(k, _)| Role::from_name(k).is_none())
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        let mut roles = Role::ALL.map(RoleSection::default_for);
        for role in Role::ALL {
            let table = match runtime_table.and_then(|rt| rt.get(role.name())) {
                None => None,
                Some(toml::Value::Table(t)) => Some(t),
                Some(_) => {
                    return Err(ConfigError::new(
                        file,
                        format!("[runtime.{role}]"),
                        "must be a table",
                    ));
                }
            };
            roles[role as usize] = RoleSection::read_role(role, table, file)?;
        }
        let (actuator_own, actuator_mavlink) =
            split_table(t("actuator")?, "actuator", "mavlink", file)?;
        let (logger_own, log_intervals_ms) = read_logger(t("logger")?, file)?;
        let (simulator_own, simulator_mavlink) =
            split_table(t("simulator")?, "simulator", "mavlink", file)?;
        if let Some(other) = simulator_own.iter().flat_map(|t| t.keys()).next() {
            return Err(ConfigError::new(
                file,
                format!("[simulator] {other}"),
                "is not a known key (the section holds [simulator.mavlink])",
            ));
        }
        let config = Self {
            file: file.to_owned(),
            stack: StackSection::read(t("stack")?, file)?,
            simulator_mavlink: SimulatorMavlinkSection::read(simulator_mavlink.as_ref(), file)?,
            gcs: GcsSection::read(t("gcs")?, file)?,
            logger: LoggerSection::read(logger_own.as_ref(), file)?,
            log_intervals_ms,
            vehicle: VehicleSection::read(t("vehicle")?, file)?,
            schedule: ScheduleSection::read(t("schedule")?, file)?,
            plant: PlantSection::read(t("plant")?, file)?,
            estimator: EstimatorSection::read(t("estimator")?, file)?,
            commander: CommanderSection::read(t("commander")?, file)?,
            position: PositionSection::read(t("position")?, file)?,
            attitude: AttitudeSection::read(t("attitude")?, file)?,
            rate: RateSection::read(t("rate")?, file)?,
            mixer: MixerSection::read(t("mixer")?, file)?,
            actuator: ActuatorSection::read(actuator_own.as_ref(), file)?,
            actuator_mavlink: ActuatorMavlinkSection::read(actuator_mavlink.as_ref(), file)?,
            runtime: RuntimeSection::read(runtime_globals.as_ref(), file)?,
            roles,
        };
        config.validate()?;
        Ok(config)
    }

    pub(crate) fn err(&self, location: &str, reason: impl Into<String>) -> ConfigError {
        ConfigError::new(&self.file, location, reason)
    }

    /// Checks that need more than one key.
    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        let name = &self.vehicle.name;
        if name.is_empty()
            || name.len() > 32
            || !name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-')
        {
            return Err(self.err(
                "[vehicle] name",
                format!("= {name:?} must be 1–32 characters of a–z, 0–9, '_' or '-' (it names shared-memory services)"),
            ));
        }
        self.vehicle_model()?;
        self.schedule()?;
        let a = &self.actuator;
        if a.PWM_MAIN_MIN >= a.PWM_MAIN_MAX {
            return Err(self.err(
                "[actuator] PWM_MAIN_MIN",
                format!(
                    "= {} must be below PWM_MAIN_MAX = {}",
                    a.PWM_MAIN_MIN, a.PWM_MAIN_MAX
                ),
            ));
        }
        self.output_link()?;
        self.gcs_links()?;
        if self.stack.profile == Profile::Companion
            && self.actuator.backend != OutputBackend::Mavlink
        {
            return Err(self.err(
                "[stack] profile",
                "= \"companion\" has no built-in plant to feed: it needs [actuator] backend = \"mavlink\"",
            ));
        }
        self.simulator_link(SimulatorEnd::Bridge)?;
        self.simulator_link(SimulatorEnd::Server)?;
        if self.plant.esc_pwm_min >= self.plant.esc_pwm_max {
            return Err(self.err("[plant] esc_pwm_min", "must be below esc_pwm_max"));
        }
        let p = &self.position;
        if p.MPC_THR_MIN >= p.MPC_THR_MAX {
            return Err(self.err(
                "[position] MPC_THR_MIN",
                format!(
                    "= {} must be below MPC_THR_MAX = {}",
                    p.MPC_THR_MIN, p.MPC_THR_MAX
                ),
            ));
        }
        if p.MPC_LAND_ALT2 > p.MPC_LAND_ALT1 {
            return Err(self.err("[position] MPC_LAND_ALT2", "must not exceed MPC_LAND_ALT1"));
        }
        if p.MPC_XY_CRUISE > p.MPC_XY_VEL_MAX {
            return Err(self.err(
                "[position] MPC_XY_CRUISE",
                format!(
                    "= {} must not exceed MPC_XY_VEL_MAX = {}",
                    p.MPC_XY_CRUISE, p.MPC_XY_VEL_MAX
                ),
            ));
        }
        Ok(())
    }

    /// The step schedule.
    pub fn schedule(&self) -> Result<Schedule, ConfigError> {
        let s = &self.schedule;
        if 1_000_000 % s.EKF2_PREDICT_US != 0 {
            return Err(self.err(
                "[schedule] EKF2_PREDICT_US",
                format!(
                    "= {} must divide one second (e.g. 10000 for 100 Hz)",
                    s.EKF2_PREDICT_US
                ),
            ));
        }
        Schedule::new(Rates {
            physics_hz: s.physics_hz,
            baro_hz: s.baro_hz,
            mag_hz: s.mag_hz,
            gps_hz: s.gps_hz,
            angular_velocity_hz: s.IMU_GYRO_RATEMAX,
            attitude_hz: s.IMU_INTEG_RATE,
            local_position_hz: 1_000_000 / s.EKF2_PREDICT_US,
            commander_hz: s.commander_hz,
            actuator_hz: s.actuator_hz,
        })
        .map_err(|e| self.err("[schedule]", e.to_string()))
    }

    /// The simulated airframe.
    pub fn vehicle_model(&self) -> Result<VehicleModel, ConfigError> {
        let mut model = self.plant.model.model();
        if self.plant.rotors_from_mixer {
            let rotors = &self.mixer.rotors;
            model.rotor_count = rotors.len();
            for (dst, r) in model.rotors.iter_mut().zip(rotors) {
                let f = |v: &Vec3| Vec3d::new(f64::from(v.x), f64::from(v.y), f64::from(v.z));
                *dst = RotorModel {
                    position: f(&r.position),
                    axis: f(&r.axis),
                    turning: if r.moment_ratio >= 0.0 { 1.0 } else { -1.0 },
                };
            }
        }
        if model.hover_command().is_none() {
            return Err(self.err(
                "[plant] model",
                "the motors of this airframe cannot lift it",
            ));
        }
        Ok(model)
    }

    /// The allocation geometry.
    pub fn geometry(&self) -> Result<Geometry, ConfigError> {
        Geometry::from_rotors(&self.mixer.rotors).map_err(|e| self.err("[mixer]", e.to_string()))
    }

    /// Placement of `role` (`[runtime.<role>]`).
    pub fn placement(&self, role: Role) -> Placement {
        self.roles[role as usize].placement()
    }

    /// Supervision of `role` (`[runtime.<role>]`).
    pub fn supervision(&self, role: Role) -> Supervision {
        self.roles[role as usize].supervision()
    }

    /// Every PX4-named parameter (a name without lower-case letters) of every section,
    /// as numbers, sorted by name: what a ground station's parameter list shows.
    pub fn px4_params(&self) -> Vec<Px4Param> {
        let mut out = Vec::new();
        each_section!(self, |s, section| {
            out.extend(
                s.param_numbers()
                    .into_iter()
                    .filter(|(name, _)| is_px4_name(name))
                    .map(|(name, value)| Px4Param {
                        name,
                        section,
                        value,
                    }),
            );
        });
        out.push(Px4Param {
            name: "MC_AIRMODE",
            section: "mixer",
            value: ParamNumber::Int(mc_airmode(self.mixer.airmode)),
        });
        out.sort_by(|a, b| a.name.cmp(b.name));
        out
    }

    /// Sets the PX4-named parameter `name` (see [`px4_params`](Self::px4_params)) to `value`,
    /// checked as a configuration file is: the section's range and type (an integer
    /// parameter takes only integral values, a boolean 0 or 1), then the whole configuration
    /// as [`Config::load`] validates it. On any error nothing changes.
    pub fn set_px4_param(&mut self, name: &str, value: f64) -> Result<(), ConfigError> {
        let unknown = || ConfigError::new("", "", format!("unknown parameter {name}"));
        if !is_px4_name(name) {
            return Err(unknown());
        }
        let old = self.clone();
        let set = self.set_section_number(name, value).and_then(|known| {
            if known {
                self.validate()
            } else {
                Err(unknown())
            }
        });
        set.map_err(|mut e| {
            *self = old;
            if e.file.is_empty() {
                e.file = self.file.clone();
            }
            e
        })
    }

    /// Sets `name` in whichever section has it; `Ok(false)` if none has.
    fn set_section_number(&mut self, name: &str, value: f64) -> Result<bool, ConfigError> {
        if name == "MC_AIRMODE" {
            let at = "[mixer] MC_AIRMODE";
            if value.fract() != 0.0 {
                return Err(ConfigError::new("", at, "must be an integer, not float"));
            }
            if !(0.0..=2.0).contains(&value) {
                return Err(ConfigError::new(
                    "",
                    at,
                    format!("= {value} is outside [0, 2]"),
                ));
            }
            self.mixer.airmode =
                rtflight_laws::control::allocation::Airmode::from_mc_airmode(value as i32);
            return Ok(true);
        }
        macro_rules! try_sections {
            ($($field:ident),*) => {$(
                if self.$field.set_param_number(name, value)? {
                    return Ok(true);
                }
            )*};
        }
        try_sections!(
            vehicle,
            stack,
            simulator_mavlink,
            gcs,
            logger,
            schedule,
            plant,
            estimator,
            commander,
            position,
            attitude,
            rate,
            actuator,
            actuator_mavlink,
            runtime
        );
        Ok(false)
    }

    /// The value of `[section] key` as TOML text (for writing a configuration file); `None`
    /// for an unknown section or key. The mixer section has only `MC_AIRMODE` here.
    pub fn param_text(&self, section: &str, key: &str) -> Option<String> {
        if section == "mixer" {
            return (key == "MC_AIRMODE").then(|| mc_airmode(self.mixer.airmode).to_string());
        }
        let mut found = None;
        each_section!(self, |s, name| {
            if found.is_none() && name == section {
                found = s.param_text(key);
            }
        });
        found
    }
}

#[cfg(test)]
mod tests;
