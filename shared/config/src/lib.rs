//! rtflight's configuration: one TOML file with a table per stage, keys named after PX4
//! parameters (so tuning carries over), PX4 defaults, PX4 ranges, and errors that name the
//! file, the key and the reason. [`Config::stack_params`] is the one place where parameters
//! become law parameters (degrees → radians and the like), PX4's `parameters_update()`.

pub mod error;
pub mod mission_file;
pub mod mixer;
pub mod params;
pub mod plan;
pub mod qgc_params;
pub mod runtime;
pub mod sections;

pub use error::ConfigError;
pub use mission_file::{
    MissionFile, PAPER_MISSION, TRAJECTORIES, default_mission, load_mission, paper_mission,
    parse_mission,
};
pub use params::ParamNumber;
pub use plan::{PlanFile, parse_plan, parse_plan_mission};
pub use qgc_params::{import_params, read_params, write_params};
pub use runtime::{Placement, RestartPolicy, RuntimeSection, Supervision};
pub use sections::*;

use mixer::MixerSection;
use rtflight_laws::control::allocation::{AllocatorParams, Geometry};
use rtflight_laws::control::attitude_control::AttitudeControlParams;
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::control::hover_thrust_estimator::HoverThrustEstimatorParams;
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::control::position_control::PositionControlParams;
use rtflight_laws::control::rate_control::RateControlParams;
use rtflight_laws::control::takeoff::TakeoffParams;
use rtflight_laws::estimation::{AttitudeEstimatorParams, EstimatorParams, PositionFilterParams};
use rtflight_laws::math::{Vec3, Vec3d};
use rtflight_laws::mission::{LandDetectorParams, Mission, NavigatorParams, ReturnParams};
use rtflight_laws::model::{RotorModel, SensorParams, VehicleModel};
use rtflight_laws::schedule::{Rates, Role, Schedule};
use rtflight_laws::sim::StackParams;
use rtflight_laws::stages::actuator::ActuatorStageParams;
use rtflight_laws::stages::attitude::AttitudeStageParams;
use rtflight_laws::stages::commander::CommanderParams;
use rtflight_laws::stages::estimator::{EstimateSource, EstimatorStageParams};
use rtflight_laws::stages::plant::PlantStageParams;
use rtflight_laws::stages::position::PositionStageParams;

/// The default configuration (gz x500, PX4 defaults), embedded so `rtflight fly` works
/// from any directory.
pub const DEFAULT_CONFIG: &str = include_str!("../../../config/default.toml");
/// Name used in errors for the embedded default configuration.
pub const DEFAULT_CONFIG_NAME: &str = "<embedded config/default.toml>";

/// Which processes form a stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// The built-in plant over iceoryx2.
    Sim,
    /// The simulator bridge in the plant's place, on PX4's simulator MAVLink API.
    MavlinkSim,
    /// A companion computer: the bridge feeds the sensors, the actuator drives a MAVLink
    /// output board; no built-in plant.
    Companion,
}

impl Profile {
    /// The name in config.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::MavlinkSim => "mavlink-sim",
            Self::Companion => "companion",
        }
    }

    /// The binary that takes the source's (the plant role's) place.
    pub fn source_binary(self) -> &'static str {
        match self {
            Self::Sim => "rtflight-plant",
            Self::MavlinkSim | Self::Companion => "rtflight-bridge",
        }
    }
}

/// One end of the simulator link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimulatorEnd {
    /// The bridge (the stack's side).
    Bridge,
    /// The simulator serving the API.
    Server,
}

/// What the MAVLink output backend speaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputProtocol {
    /// HIL_ACTUATOR_CONTROLS (simulators, HIL rigs).
    Hil,
    /// RC_CHANNELS_OVERRIDE to an ArduPilot board with RCIN passthrough outputs.
    RcOverride {
        /// The board's system id.
        target_system: u8,
        /// The board's component id.
        target_component: u8,
        /// Override rate [Hz].
        rate_hz: u32,
        /// Longest safe RC_OVERRIDE_TIME [s].
        max_override_time_s: f64,
    },
}

/// The MAVLink output backend's settings, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLink {
    /// What it speaks.
    pub protocol: OutputProtocol,
    /// Where the link goes.
    pub endpoint: rtflight_link::Endpoint,
    /// The vehicle's system id.
    pub system_id: u8,
    /// The actuator's component id.
    pub component_id: u8,
    /// The output channel (0-based) of each motor.
    pub channels: Vec<usize>,
    /// Also feed the built-in plant.
    pub mirror: bool,
}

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

/// `[logger]`: its own keys, and the per-topic intervals of `[logger.interval_ms]` (PX4
/// topic names; an unknown name, a negative or non-integral interval is an error).
type LoggerTables = (
    Option<toml::Table>,
    [u64; rtflight_ulog::topics::Topic::ALL.len()],
);

fn read_logger(table: Option<&toml::Table>, file: &str) -> Result<LoggerTables, ConfigError> {
    use rtflight_ulog::topics::Topic;
    let mut intervals = [0u64; Topic::ALL.len()];
    let Some(table) = table else {
        return Ok((None, intervals));
    };
    match table.get("interval_ms") {
        None => {}
        Some(toml::Value::Table(t)) => {
            for (name, value) in t {
                let at = format!("[logger.interval_ms] {name}");
                let topic = Topic::ALL
                    .into_iter()
                    .find(|topic| topic.name() == name)
                    .ok_or_else(|| {
                        let names: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
                        ConfigError::new(
                            file,
                            &at,
                            format!(
                                "is not a logged topic (expected one of {})",
                                names.join(", ")
                            ),
                        )
                    })?;
                let ms = value
                    .as_integer()
                    .filter(|ms| (0..=3_600_000).contains(ms))
                    .ok_or_else(|| {
                        ConfigError::new(
                            file,
                            &at,
                            format!(
                                "= {value} must be a whole number of milliseconds in [0, 3600000]"
                            ),
                        )
                    })?;
                intervals[topic as usize] = ms as u64 * 1000;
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
    /// `[logger.interval_ms]`: the least interval between two logged samples of a topic [µs],
    /// indexed by `rtflight_ulog::topics::Topic as usize` (0: every sample).
    pub log_intervals_us: [u64; rtflight_ulog::topics::Topic::ALL.len()],
    /// `[runtime]`.
    pub runtime: RuntimeSection,
    /// `[runtime.<role>]` placement, indexed by `Role as usize`.
    pub placements: [Placement; Role::COUNT],
    /// `[runtime.<role>]` supervision, indexed by `Role as usize`.
    pub supervision: [Supervision; Role::COUNT],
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

/// The ground-station endpoint's validated settings ([`Config::gcs_links`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GcsLinks {
    /// Our system id.
    pub system_id: u8,
    /// The links.
    pub links: Vec<rtflight_link::Endpoint>,
    /// System ids allowed to change the vehicle (empty: everyone).
    pub accept_system_ids: Vec<u8>,
    /// MAVLink 2 signing key.
    pub signing_key: Option<[u8; 32]>,
}

/// Reads a signing key file: 32 raw bytes, or 64 hex digits (surrounding whitespace ignored).
pub fn read_signing_key(path: &str) -> Result<[u8; 32], String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() == 32 {
        let mut key = [0u8; 32];
        key.copy_from_slice(&bytes);
        return Ok(key);
    }
    let text = String::from_utf8_lossy(&bytes);
    let hex = text.trim();
    if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!(
            "holds {} bytes: a key is 32 raw bytes or 64 hex digits",
            bytes.len()
        ));
    }
    let mut key = [0u8; 32];
    for (i, k) in key.iter_mut().enumerate() {
        *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
            .map_err(|_| "is not hexadecimal".to_owned())?;
    }
    Ok(key)
}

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
        let (placements, supervision) = runtime::read_roles(runtime_table, file)?;
        // `[actuator.mavlink]` is a table inside `[actuator]`.
        let actuator_table = t("actuator")?;
        let actuator_mavlink = match actuator_table.and_then(|a| a.get("mavlink")) {
            None => None,
            Some(toml::Value::Table(m)) => Some(m.clone()),
            Some(other) => {
                return Err(ConfigError::new(
                    file,
                    "[actuator.mavlink]",
                    format!("must be a table, not {}", other.type_str()),
                ));
            }
        };
        let actuator_own: Option<toml::Table> = actuator_table.map(|a| {
            a.iter()
                .filter(|(k, _)| k.as_str() != "mavlink")
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        });
        let (logger_own, log_intervals_us) = read_logger(t("logger")?, file)?;
        let simulator_table = t("simulator")?;
        let mut simulator_mavlink = None;
        for (key, value) in simulator_table.into_iter().flatten() {
            match (key.as_str(), value) {
                ("mavlink", toml::Value::Table(m)) => simulator_mavlink = Some(m.clone()),
                ("mavlink", other) => {
                    return Err(ConfigError::new(
                        file,
                        "[simulator.mavlink]",
                        format!("must be a table, not {}", other.type_str()),
                    ));
                }
                (other, _) => {
                    return Err(ConfigError::new(
                        file,
                        format!("[simulator] {other}"),
                        "is not a known key (the section holds [simulator.mavlink])",
                    ));
                }
            }
        }
        let config = Self {
            file: file.to_owned(),
            stack: StackSection::read(t("stack")?, file)?,
            simulator_mavlink: SimulatorMavlinkSection::read(simulator_mavlink.as_ref(), file)?,
            gcs: GcsSection::read(t("gcs")?, file)?,
            logger: LoggerSection::read(logger_own.as_ref(), file)?,
            log_intervals_us,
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
            placements,
            supervision,
        };
        config.validate()?;
        Ok(config)
    }

    fn err(&self, location: &str, reason: impl Into<String>) -> ConfigError {
        ConfigError::new(&self.file, location, reason)
    }

    /// Checks that need more than one key.
    fn validate(&self) -> Result<(), ConfigError> {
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
        self.attitude_setpoint_conversion()?;
        self.mission_trajectory()?;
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
        self.profile()?;
        self.simulator_link(SimulatorEnd::Bridge)?;
        self.simulator_link(SimulatorEnd::Server)?;
        if !["stop", "hold"].contains(&self.plant.esc_on_timeout.as_str()) {
            return Err(self.err(
                "[plant] esc_on_timeout",
                format!(
                    "= {:?} is not \"stop\" or \"hold\"",
                    self.plant.esc_on_timeout
                ),
            ));
        }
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

    /// The attitude setpoint conversion from `[position] attitude_setpoint`.
    pub fn attitude_setpoint_conversion(&self) -> Result<AttitudeSetpointConversion, ConfigError> {
        match self.position.attitude_setpoint.as_str() {
            "geometric" => Ok(AttitudeSetpointConversion::Geometric),
            "linearized" => Ok(AttitudeSetpointConversion::Linearized),
            other => Err(self.err(
                "[position] attitude_setpoint",
                format!("= {other:?} is not \"geometric\" or \"linearized\""),
            )),
        }
    }

    /// The mission-mode setpoint generation (`[position] trajectory`).
    pub fn mission_trajectory(
        &self,
    ) -> Result<rtflight_laws::stages::position::MissionTrajectory, ConfigError> {
        use rtflight_laws::stages::position::MissionTrajectory;
        match self.position.trajectory.as_str() {
            "step" => Ok(MissionTrajectory::Step),
            "v1.6.5" => Ok(MissionTrajectory::V165),
            "px4" => Ok(MissionTrajectory::Px4),
            other => Err(self.err(
                "[position] trajectory",
                format!("= {other:?} is not \"step\", \"v1.6.5\" or \"px4\""),
            )),
        }
    }

    /// The simulated airframe.
    pub fn vehicle_model(&self) -> Result<VehicleModel, ConfigError> {
        let mut model = match self.plant.model.as_str() {
            "x500" => VehicleModel::x500(),
            "iris" => VehicleModel::iris(),
            "sih_quadx" => VehicleModel::sih_quadx(),
            other => {
                return Err(self.err(
                    "[plant] model",
                    format!("= {other:?} is not one of \"x500\", \"iris\", \"sih_quadx\""),
                ));
            }
        };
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

    /// Placement of `role`.
    pub fn placement(&self, role: Role) -> Placement {
        self.placements[role as usize]
    }

    /// The stack's profile (`[stack] profile`).
    pub fn profile(&self) -> Result<Profile, ConfigError> {
        let profile = match self.stack.profile.as_str() {
            "sim" => Profile::Sim,
            "mavlink-sim" => Profile::MavlinkSim,
            "companion" => Profile::Companion,
            other => {
                return Err(self.err(
                    "[stack] profile",
                    format!("= {other:?} is not \"sim\", \"mavlink-sim\" or \"companion\""),
                ));
            }
        };
        if profile == Profile::Companion && self.actuator.backend != "mavlink" {
            return Err(self.err(
                "[stack] profile",
                "= \"companion\" has no built-in plant to feed: it needs [actuator] backend = \"mavlink\"",
            ));
        }
        Ok(profile)
    }

    /// The address of one end of the simulator link (`[simulator.mavlink] connect` for the
    /// bridge, `serve` for the built-in plant serving the API); both are TCP.
    pub fn simulator_link(
        &self,
        end: SimulatorEnd,
    ) -> Result<rtflight_link::Endpoint, ConfigError> {
        let (key, value) = match end {
            SimulatorEnd::Bridge => ("connect", &self.simulator_mavlink.connect),
            SimulatorEnd::Server => ("serve", &self.simulator_mavlink.serve),
        };
        let what = format!("[simulator.mavlink] {key}");
        let endpoint = rtflight_link::Endpoint::parse(value).map_err(|e| self.err(&what, e))?;
        if !matches!(
            endpoint,
            rtflight_link::Endpoint::TcpIn(_) | rtflight_link::Endpoint::TcpOut(_)
        ) {
            return Err(self.err(
                &what,
                format!(
                    "= {value:?}: PX4's simulator protocol is one TCP connection (tcpout:HOST:PORT or tcpin:HOST:PORT)"
                ),
            ));
        }
        Ok(endpoint)
    }

    /// The ground-station endpoint's settings, validated: links, accepted system ids, and
    /// the signing key (read from its file).
    pub fn gcs_links(&self) -> Result<GcsLinks, ConfigError> {
        let g = &self.gcs;
        let mut links = Vec::new();
        for (key, value) in [
            ("link_0", &g.link_0),
            ("link_1", &g.link_1),
            ("link_2", &g.link_2),
            ("link_3", &g.link_3),
        ] {
            if value.trim().is_empty() {
                continue;
            }
            let endpoint = rtflight_link::Endpoint::parse(value.trim())
                .map_err(|e| self.err(&format!("[gcs] {key}"), e))?;
            links.push(endpoint);
        }
        let mut accept = Vec::new();
        for id in g
            .accept_system_ids
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
        {
            match id.parse::<u8>() {
                Ok(n) if n > 0 => accept.push(n),
                _ => {
                    return Err(self.err(
                        "[gcs] accept_system_ids",
                        format!(
                            "= {:?}: {id:?} is not a system id in 1..=255",
                            g.accept_system_ids
                        ),
                    ));
                }
            }
        }
        let signing_key = if g.signing_key_file.trim().is_empty() {
            None
        } else {
            Some(read_signing_key(g.signing_key_file.trim()).map_err(|e| {
                self.err(
                    "[gcs] signing_key_file",
                    format!("= {:?}: {e}", g.signing_key_file),
                )
            })?)
        };
        Ok(GcsLinks {
            system_id: g.MAV_SYS_ID as u8,
            links,
            accept_system_ids: accept,
            signing_key,
        })
    }

    /// The MAVLink output link, when `[actuator] backend = "mavlink"`: the endpoint and the
    /// output channel (0-based) of each motor.
    pub fn output_link(&self) -> Result<Option<OutputLink>, ConfigError> {
        match self.actuator.backend.as_str() {
            "sim" => return Ok(None),
            "mavlink" => {}
            other => {
                return Err(self.err(
                    "[actuator] backend",
                    format!("= {other:?} is not \"sim\" or \"mavlink\""),
                ));
            }
        }
        let m = &self.actuator_mavlink;
        let protocol = match m.protocol.as_str() {
            "hil" => OutputProtocol::Hil,
            "rc-override" => OutputProtocol::RcOverride {
                target_system: m.target_system as u8,
                target_component: m.target_component as u8,
                rate_hz: m.rc_override_hz,
                max_override_time_s: m.max_override_time_s,
            },
            other => {
                return Err(self.err(
                    "[actuator.mavlink] protocol",
                    format!("= {other:?} is not \"hil\" or \"rc-override\""),
                ));
            }
        };
        let endpoint = rtflight_link::Endpoint::parse(&m.url)
            .map_err(|e| self.err("[actuator.mavlink] url", e))?;
        let motors = self.mixer.rotors.len();
        let channels: Vec<usize> = if m.channels.trim().is_empty() {
            (0..motors).collect()
        } else {
            m.channels
                .split(',')
                .map(|c| match c.trim().parse::<usize>() {
                    Ok(n) if (1..=rtflight_link::messages::HIL_CHANNELS).contains(&n) => Ok(n - 1),
                    _ => Err(self.err(
                        "[actuator.mavlink] channels",
                        format!(
                            "= {:?}: {c:?} is not a channel from 1 to {}",
                            m.channels,
                            rtflight_link::messages::HIL_CHANNELS
                        ),
                    )),
                })
                .collect::<Result<_, _>>()?
        };
        if channels.len() != motors {
            return Err(self.err(
                "[actuator.mavlink] channels",
                format!(
                    "= {:?} names {} channels for {motors} motors",
                    m.channels,
                    channels.len()
                ),
            ));
        }
        let mut seen = channels.clone();
        seen.sort_unstable();
        seen.dedup();
        if seen.len() != channels.len() {
            return Err(self.err(
                "[actuator.mavlink] channels",
                format!("= {:?} names a channel twice", m.channels),
            ));
        }
        Ok(Some(OutputLink {
            protocol,
            endpoint,
            system_id: m.system_id as u8,
            component_id: m.component_id as u8,
            channels,
            mirror: m.mirror,
        }))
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

    /// Supervision of `role`.
    pub fn supervision(&self, role: Role) -> Supervision {
        self.supervision[role as usize]
    }

    /// Law and stage parameters for the whole stack, flying `mission`.
    pub fn stack_params(&self, mission: &Mission) -> Result<StackParams, ConfigError> {
        let schedule = self.schedule()?;
        let pl = &self.plant;
        let sensors = SensorParams {
            gyro_noise: pl.gyro_noise,
            gyro_bias_random_walk: pl.gyro_bias_random_walk,
            accel_noise: pl.accel_noise,
            accel_bias_random_walk: pl.accel_bias_random_walk,
            baro_noise: pl.baro_noise,
            baro_drift_random_walk: pl.baro_drift_random_walk,
            mag_noise: pl.mag_noise,
            gps_horizontal_noise: pl.gps_horizontal_noise,
            gps_vertical_noise: pl.gps_vertical_noise,
            gps_velocity_noise: pl.gps_velocity_noise,
            mag_field_ned: SensorParams::field_from(
                pl.mag_declination_deg.to_radians(),
                pl.mag_inclination_deg.to_radians(),
                pl.mag_strength,
            ),
            home_lat: pl.home_lat,
            home_lon: pl.home_lon,
            home_alt: pl.home_alt,
        };
        let sensors = if pl.noise {
            sensors
        } else {
            sensors.noiseless()
        };
        let plant = PlantStageParams {
            vehicle: self.vehicle_model()?,
            sensors,
            seed: pl.seed,
            initial_yaw: pl.initial_yaw_deg.to_radians(),
            esc: OutputMappingParams {
                thr_mdl_fac: 0.0,
                pwm_min: pl.esc_pwm_min as u16,
                pwm_max: pl.esc_pwm_max as u16,
                pwm_disarmed: pl.esc_pwm_min as u16,
            },
            esc_timeout: rtflight_laws::stages::plant::EscTimeout {
                steps: (u64::from(pl.esc_timeout_ms) * u64::from(schedule.rates().physics_hz))
                    .div_ceil(1000),
                hold: match pl.esc_on_timeout.as_str() {
                    "stop" => false,
                    "hold" => true,
                    other => {
                        return Err(self.err(
                            "[plant] esc_on_timeout",
                            format!("= {other:?} is not \"stop\" or \"hold\""),
                        ));
                    }
                },
            },
        };
        let e = &self.estimator;
        let estimator = EstimatorStageParams {
            estimator: EstimatorParams {
                imu_rate_hz: schedule.rates().physics_hz as f32,
                gyro_cutoff_hz: e.IMU_GYRO_CUTOFF,
                dgyro_cutoff_hz: e.IMU_DGYRO_CUTOFF,
                attitude: AttitudeEstimatorParams {
                    w_accel: e.ATT_W_ACC,
                    w_mag: e.ATT_W_MAG,
                    w_gyro_bias: e.ATT_W_GYRO_BIAS,
                    bias_max: e.ATT_BIAS_MAX,
                    mag_declination: e.ATT_MAG_DECL.to_radians(),
                },
                position: PositionFilterParams {
                    accel_noise: e.EKF2_ACC_NOISE,
                    accel_bias_noise: e.EKF2_ACC_B_NOISE,
                    gps_pos_noise: e.EKF2_GPS_P_NOISE,
                    gps_vel_noise: e.EKF2_GPS_V_NOISE,
                    baro_noise: e.EKF2_BARO_NOISE,
                    gps_pos_gate: e.EKF2_GPS_P_GATE,
                    gps_vel_gate: e.EKF2_GPS_V_GATE,
                    baro_gate: e.EKF2_BARO_GATE,
                },
            },
            source: if e.debug_ground_truth {
                EstimateSource::DebugGroundTruth {
                    home_lat: pl.home_lat,
                    home_lon: pl.home_lon,
                    home_alt: pl.home_alt as f32,
                }
            } else {
                EstimateSource::Sensors
            },
        };
        let p = &self.position;
        let c = &self.commander;
        let commander = CommanderParams {
            navigator: NavigatorParams {
                acceptance_radius: c.NAV_ACC_RAD,
                altitude_acceptance_radius: c.NAV_MC_ALT_RAD,
                yaw_error: c.MIS_YAW_ERR.to_radians(),
            },
            land_detector: LandDetectorParams {
                max_vertical_speed: c.LNDMC_Z_VEL_MAX,
                max_horizontal_speed: c.LNDMC_XY_VEL_MAX,
                trigger_time: c.LNDMC_TRIG_TIME,
                thrust_min: p.MPC_THR_MIN,
                thrust_hover: p.MPC_THR_HOVER,
                low_thrust_threshold: c.LNDMC_LOW_T_THR,
            },
            rtl: ReturnParams {
                return_altitude: c.RTL_RETURN_ALT,
                descend_altitude: c.RTL_DESCEND_ALT,
                acceptance_radius: c.NAV_ACC_RAD,
                altitude_acceptance_radius: c.NAV_MC_ALT_RAD,
            },
            disarm_land_delay: c.COM_DISARM_LAND,
            disarm_preflight_delay: c.COM_DISARM_PRFLT,
            preflight_settle_time: c.preflight_settle_time,
            takeoff_altitude: c.MIS_TAKEOFF_ALT,
        };
        let position = PositionStageParams {
            control: PositionControlParams {
                gain_pos_p: Vec3::new(p.MPC_XY_P, p.MPC_XY_P, p.MPC_Z_P),
                gain_vel_p: Vec3::new(p.MPC_XY_VEL_P_ACC, p.MPC_XY_VEL_P_ACC, p.MPC_Z_VEL_P_ACC),
                gain_vel_i: Vec3::new(p.MPC_XY_VEL_I_ACC, p.MPC_XY_VEL_I_ACC, p.MPC_Z_VEL_I_ACC),
                gain_vel_d: Vec3::new(p.MPC_XY_VEL_D_ACC, p.MPC_XY_VEL_D_ACC, p.MPC_Z_VEL_D_ACC),
                lim_thr_xy_margin: p.MPC_THR_XY_MARG,
                decouple_horizontal_and_vertical_acceleration: p.MPC_ACC_DECOUPLE,
                hover_thrust: p.MPC_THR_HOVER,
                attitude_setpoint_conversion: self.attitude_setpoint_conversion()?,
            },
            takeoff: TakeoffParams {
                spoolup_time: p.COM_SPOOLUP_TIME,
                ramp_time: p.MPC_TKO_RAMP_T,
                z_vel_p_acc: p.MPC_Z_VEL_P_ACC,
            },
            hover_thrust_estimator: p.MPC_USE_HTE.then_some(HoverThrustEstimatorParams {
                hover_thrust_noise: p.HTE_HT_NOISE,
                accel_gate: p.HTE_ACC_GATE,
                initial_error: p.HTE_HT_ERR_INIT,
                max_vertical_speed: p.HTE_VZ_THR,
                max_horizontal_speed: p.HTE_VXY_THR,
                ..HoverThrustEstimatorParams::default()
            }),
            tilt_max_air: p.MPC_TILTMAX_AIR.min(89.0).to_radians(),
            tilt_max_land: p.MPC_TILTMAX_LND.to_radians(),
            thr_min: p.MPC_THR_MIN,
            thr_max: p.MPC_THR_MAX,
            vel_xy_max: p.MPC_XY_VEL_MAX,
            vel_up_max: p.MPC_Z_VEL_MAX_UP,
            vel_down_max: p.MPC_Z_VEL_MAX_DN,
            cruise_speed: p.MPC_XY_CRUISE,
            auto_up_speed: p.MPC_Z_V_AUTO_UP,
            auto_down_speed: p.MPC_Z_V_AUTO_DN,
            takeoff_speed: p.MPC_TKO_SPEED,
            land_speed: p.MPC_LAND_SPEED,
            land_alt1: p.MPC_LAND_ALT1,
            land_alt2: p.MPC_LAND_ALT2,
            target_threshold: p.MPC_TARGET_THRE,
            yaw_rate_auto_max: p.MPC_YAWRAUTO_MAX.to_radians(),
            vel_deriv_cutoff_hz: p.MPC_VELD_LP,
            trajectory: self.mission_trajectory()?,
            smoothing: rtflight_laws::trajectory::PositionSmoothingParams {
                max_jerk: p.MPC_JERK_AUTO,
                max_acceleration: Vec3::new(p.MPC_ACC_HOR, p.MPC_ACC_HOR, p.MPC_ACC_UP_MAX),
                max_velocity: Vec3::new(p.MPC_XY_VEL_MAX, p.MPC_XY_VEL_MAX, p.MPC_Z_V_AUTO_UP),
                max_allowed_horizontal_error: p.MPC_XY_ERR_MAX,
                vertical_acceptance_radius: self.commander.NAV_MC_ALT_RAD,
                cruise_speed: p.MPC_XY_CRUISE,
                horizontal_trajectory_gain: p.MPC_XY_TRAJ_P,
                target_acceptance_radius: self.commander.NAV_ACC_RAD,
            },
            acc_up_max: p.MPC_ACC_UP_MAX,
            acc_down_max: p.MPC_ACC_DOWN_MAX,
            slew: rtflight_laws::trajectory::legacy::SlewLimits {
                acc_hor_max: p.MPC_ACC_HOR_MAX,
                dec_hor_max: p.MPC_DEC_HOR_MAX,
                acc_up_max: p.MPC_ACC_UP_MAX,
                acc_down_max: p.MPC_ACC_DOWN_MAX,
            },
            cruise_90: p.MPC_CRUISE_90,
            yaw_error_max: self.commander.MIS_YAW_ERR.to_radians(),
        };
        let a = &self.attitude;
        let r = &self.rate;
        let attitude = AttitudeStageParams {
            attitude: AttitudeControlParams {
                proportional_gain: Vec3::new(a.MC_ROLL_P, a.MC_PITCH_P, a.MC_YAW_P),
                yaw_weight: a.MC_YAW_WEIGHT,
                rate_limit: Vec3::new(a.MC_ROLLRATE_MAX, a.MC_PITCHRATE_MAX, a.MC_YAWRATE_MAX)
                    .map(f32::to_radians),
            },
            rate: RateControlParams {
                gain_p: Vec3::new(r.MC_ROLLRATE_P, r.MC_PITCHRATE_P, r.MC_YAWRATE_P),
                gain_i: Vec3::new(r.MC_ROLLRATE_I, r.MC_PITCHRATE_I, r.MC_YAWRATE_I),
                gain_d: Vec3::new(r.MC_ROLLRATE_D, r.MC_PITCHRATE_D, r.MC_YAWRATE_D),
                gain_ff: Vec3::new(r.MC_ROLLRATE_FF, r.MC_PITCHRATE_FF, r.MC_YAWRATE_FF),
                gain_k: Vec3::new(r.MC_ROLLRATE_K, r.MC_PITCHRATE_K, r.MC_YAWRATE_K),
                integrator_limit: Vec3::new(r.MC_RR_INT_LIM, r.MC_PR_INT_LIM, r.MC_YR_INT_LIM),
            },
            yaw_torque_cutoff_hz: r.MC_YAW_TQ_CUTOFF,
            failsafe_thrust: 0.9 * p.MPC_THR_HOVER,
        };
        let act = &self.actuator;
        Ok(StackParams {
            schedule,
            plant,
            estimator,
            commander,
            mission: *mission,
            position,
            attitude,
            geometry: self.geometry()?,
            allocator: AllocatorParams {
                airmode: self.mixer.airmode,
                normalize_rpy: true,
            },
            actuator: ActuatorStageParams {
                mapping: OutputMappingParams {
                    thr_mdl_fac: act.THR_MDL_FAC,
                    pwm_min: act.PWM_MAIN_MIN as u16,
                    pwm_max: act.PWM_MAIN_MAX as u16,
                    pwm_disarmed: act.PWM_MAIN_DIS as u16,
                },
                command_timeout_ns: u64::from(act.command_timeout_ms) * 1_000_000,
            },
        })
    }
}

#[cfg(test)]
mod tests;
