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
pub mod faults;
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
pub mod tables;

pub use endpoint::Endpoint;
pub use error::ConfigError;
pub use links::{
    ARDUPILOT_DEFAULT_GCS_SYSID, BoardLink, GcsLinks, IioDevices, ONBOARD_COMPUTER_COMPONENT,
    OutputLink, OutputProtocol, SimulatorEnd, read_signing_key,
};
pub use mission_file::{
    MissionFile, PAPER_MISSION, default_mission, load_mission, paper_mission, parse_mission,
};
pub use options::{
    Airframe, BoardAutopilot, EscOnTimeout, GpsSource, LogProfile, OutputBackend,
    OutputProtocolKind, Profile, SensorSource,
};
pub use overrides::{Flight, Overrides};
pub use params::ParamNumber;
pub use plan::{PlanFile, parse_plan, parse_plan_mission};
pub use qgc_params::{import_params, read_params, write_params};
pub use runtime::{Placement, RestartPolicy, RoleSection, RuntimeSection, Standby, Supervision};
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

/// `[logger.interval_ms]`: the least interval between two logged samples, by topic name (a
/// negative or non-integral interval is an error here; the logged topics' names are the
/// logger's, which checks them: `rtflight_ulog::topics::log_intervals_us`).
fn read_log_intervals(
    root: &toml::Table,
    file: &str,
) -> Result<BTreeMap<String, u32>, ConfigError> {
    let mut intervals = BTreeMap::new();
    let Some(t) = tables::table_at(root, "logger.interval_ms", file)? else {
        return Ok(intervals);
    };
    for (name, value) in t {
        let ms = value
            .as_integer()
            .filter(|ms| (0..=3_600_000).contains(ms))
            .ok_or_else(|| {
                ConfigError::new(
                    file,
                    format!("[logger.interval_ms] {name}"),
                    format!("= {value} must be a whole number of milliseconds in [0, 3600000]"),
                )
            })?;
        intervals.insert(name.clone(), ms as u32);
    }
    Ok(intervals)
}

/// `[runtime.<role>]` of every role, over each role's defaults.
fn read_roles(root: &toml::Table, file: &str) -> Result<[RoleSection; Role::COUNT], ConfigError> {
    let mut roles = Role::ALL.map(RoleSection::default_for);
    for role in Role::ALL {
        let table = tables::table_at(root, &format!("runtime.{role}"), file)?;
        roles[role as usize] = RoleSection::read_role(role, table, file)?;
    }
    Ok(roles)
}

/// [`Config::errors_in`] lists at most this many.
pub const MAX_ERRORS_LISTED: usize = 100;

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
        Self::from_table(&Self::toml_table(text, file)?, file)
    }

    fn toml_table(text: &str, file: &str) -> Result<toml::Table, ConfigError> {
        text.parse().map_err(|e: toml::de::Error| {
            ConfigError::new(file, "", format!("is not valid TOML: {e}"))
        })
    }

    /// Every error of `text`, not only the first one [`parse`](Self::parse) stops at: after
    /// an error at a key, the key is set aside — read as if the file did not set it — and the
    /// file is read again, until it reads or an error names no key the file holds (a syntax
    /// error, a whole-file error). Empty when the file is a valid configuration.
    pub fn errors_in(text: &str, file: &str) -> Vec<ConfigError> {
        Self::read_past_errors(text, file).1
    }

    /// [`errors_in`](Self::errors_in), with the configuration read once every erroneous key
    /// was set aside (`None` when the errors could not be read past), for the checks that
    /// need a whole configuration.
    pub fn read_past_errors(text: &str, file: &str) -> (Option<Self>, Vec<ConfigError>) {
        let mut root = match Self::toml_table(text, file) {
            Ok(root) => root,
            Err(e) => return (None, vec![e]),
        };
        let mut errors = Vec::new();
        loop {
            match Self::from_table(&root, file) {
                Ok(config) => return (Some(config), errors),
                Err(e) => {
                    let set_aside = tables::remove_location(&mut root, &e.location);
                    errors.push(e);
                    if !set_aside || errors.len() >= MAX_ERRORS_LISTED {
                        return (None, errors);
                    }
                }
            }
        }
    }

    /// The configuration in `root`, checked.
    fn from_table(root: &toml::Table, file: &str) -> Result<Self, ConfigError> {
        tables::check_top_level(root, file)?;
        let mixer = MixerSection::read(tables::table_at(root, "mixer", file)?, file)?;
        let config = Self::read_sections(
            root,
            file,
            mixer,
            read_log_intervals(root, file)?,
            read_roles(root, file)?,
            faults::read_sensor_faults(root, file)?,
        )?;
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
        if self.sensor_source()? == SensorSource::Board {
            self.board_link()?;
        }
        if self.gps_source()? == GpsSource::Gpsd {
            self.gpsd_address()?;
            self.gps_serve_address()?;
        }
        if self.sensor_source()? == SensorSource::Iio {
            self.iio_devices()?;
        }
        self.board_rotation_enum()?;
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
        // A cruise speed above MPC_XY_VEL_MAX is flown at MPC_XY_VEL_MAX, as PX4 flies it
        // (FlightTaskAuto), so that lowering the maximum in flight (MAVSDK's
        // `set_maximum_speed`) is a valid configuration.
        Ok(())
    }

    /// Valid but suspect combinations, for `rtflight check-config` to warn about: the EKF
    /// told of a receiver lag or wander that the built-in plant's GPS does not have.
    pub fn advisories(&self) -> Vec<String> {
        let mut advice = Vec::new();
        let plant_gps = self.sensor_source().ok() == Some(SensorSource::Plant)
            && self.gps_source().ok() == Some(GpsSource::Auto);
        let e = &self.estimator;
        if !plant_gps || e.filter != rtflight_laws::estimation::EstimatorFilter::Ekf {
            return advice;
        }
        let plant_lag_ms = if self.plant.noise {
            self.plant.SIM_GPS1_LAG_MS
        } else {
            0.0
        };
        if (f64::from(e.EKF2_GPS_DELAY) - plant_lag_ms).abs() > 20.0 {
            advice.push(format!(
                "[estimator] EKF2_GPS_DELAY = {} ms, but the built-in plant's GPS lags {plant_lag_ms} ms{}: \
                 the EKF fuses each fix at the wrong time (set EKF2_GPS_DELAY = {plant_lag_ms})",
                e.EKF2_GPS_DELAY,
                if self.plant.noise { " (SIM_GPS1_LAG_MS)" } else { " ([plant] noise = false)" },
            ));
        }
        if !self.plant.noise
            && (e.gps_correlated_error_horizontal > 0.0 || e.gps_correlated_error_vertical > 0.0)
        {
            advice.push(
                "[estimator] gps_correlated_error_horizontal/_vertical model a wandering fix, \
                 but [plant] noise = false gives an ideal one: set both to 0"
                    .to_owned(),
            );
        }
        advice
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
            // PX4's IMU_GYRO_RATEMAX is a cap: the rate loop runs at the gyro's rate, up to it
            // (an IMU streaming at 400 Hz sets physics_hz = 400 and the rest follows).
            angular_velocity_hz: s.IMU_GYRO_RATEMAX.min(s.physics_hz),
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

    /// `true` if any role runs with an active standby (`[runtime.<role>] standby =
    /// "active"`): consumers then compare the replicas' copies in lockstep.
    pub fn any_active_standby(&self) -> bool {
        Role::ALL
            .into_iter()
            .any(|r| self.supervision(r).standby == Standby::Active)
    }

    /// Every PX4-named parameter (a name without lower-case letters) of every section,
    /// as numbers, sorted by name: what a ground station's parameter list shows.
    pub fn px4_params(&self) -> Vec<Px4Param> {
        let mut out = Vec::new();
        for s in self.sections() {
            let section = s.name();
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
        }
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
        for s in self.sections_mut() {
            if s.set_param_number(name, value)? {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// The value of `[section] key` as TOML text (for writing a configuration file); `None`
    /// for an unknown section or key. The mixer section has only `MC_AIRMODE` here.
    pub fn param_text(&self, section: &str, key: &str) -> Option<String> {
        if section == "mixer" {
            return (key == "MC_AIRMODE").then(|| mc_airmode(self.mixer.airmode).to_string());
        }
        self.sections()
            .into_iter()
            .find(|s| s.name() == section)
            .and_then(|s| s.param_text(key))
    }
}

#[cfg(test)]
mod tests;
