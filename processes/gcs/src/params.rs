//! The parameter protocol over the configuration's PX4-named parameters (mavlink devguide
//! `services/parameter.md`): REAL32 and INT32 values, integers encoded bytewise (advertised
//! in AUTOPILOT_VERSION). A gain that may change in flight goes to the running stages as a
//! [`Tuning`]; anything else is refused and nothing changes.

use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};
use rtflight_config::{Config, ParamNumber};
use rtflight_laws::stages::Tuning;

/// Parameters a running stage applies between two steps (PX4 marks these as not needing a
/// reboot): the position loop's gains and the attitude and rate laws' tuning.
pub const LIVE_PARAMS: &[&str] = &[
    "MPC_XY_P",
    "MPC_Z_P",
    "MPC_XY_VEL_P_ACC",
    "MPC_XY_VEL_I_ACC",
    "MPC_XY_VEL_D_ACC",
    "MPC_Z_VEL_P_ACC",
    "MPC_Z_VEL_I_ACC",
    "MPC_Z_VEL_D_ACC",
    "MPC_XY_VEL_MAX",
    "MPC_XY_CRUISE",
    "MC_ROLL_P",
    "MC_PITCH_P",
    "MC_YAW_P",
    "MC_ROLLRATE_P",
    "MC_ROLLRATE_I",
    "MC_ROLLRATE_D",
    "MC_ROLLRATE_FF",
    "MC_ROLLRATE_K",
    "MC_PITCHRATE_P",
    "MC_PITCHRATE_I",
    "MC_PITCHRATE_D",
    "MC_PITCHRATE_FF",
    "MC_PITCHRATE_K",
    "MC_YAWRATE_P",
    "MC_YAWRATE_I",
    "MC_YAWRATE_D",
    "MC_YAWRATE_FF",
    "MC_YAWRATE_K",
];

/// Parameters the endpoint applies itself, at once: MIS_TAKEOFF_ALT is the altitude it puts
/// in a takeoff command that names none; SYS_FAILURE_EN gates MAV_CMD_INJECT_FAILURE.
pub const ENDPOINT_PARAMS: &[&str] = &["MIS_TAKEOFF_ALT", "SYS_FAILURE_EN"];

/// `true` if `name` applies in flight.
pub fn is_live(name: &str) -> bool {
    LIVE_PARAMS.contains(&name)
}

/// The 16-byte MAVLink parameter id of `name`.
pub fn param_id(name: &str) -> mavlink::types::CharArray<16> {
    mavlink::types::CharArray::from(name)
}

/// The name in a 16-byte parameter id (NUL-terminated unless 16 long).
pub fn name_of(id: &[u8]) -> String {
    let end = id.iter().position(|b| *b == 0).unwrap_or(id.len());
    String::from_utf8_lossy(&id[..end]).into_owned()
}

/// PARAM_VALUE field value and type of `value` (integers bytewise).
pub fn encode(value: ParamNumber) -> (f32, MavParamType) {
    match value {
        ParamNumber::Real(x) => (x, MavParamType::MAV_PARAM_TYPE_REAL32),
        ParamNumber::Int(i) => (f32::from_bits(i as u32), MavParamType::MAV_PARAM_TYPE_INT32),
    }
}

/// The number a PARAM_SET carries, decoded by its type; `None` for a type we do not have.
pub fn decode(value: f32, kind: MavParamType) -> Option<f64> {
    match kind {
        MavParamType::MAV_PARAM_TYPE_REAL32 => Some(f64::from(value)),
        MavParamType::MAV_PARAM_TYPE_INT32 => Some(f64::from(value.to_bits() as i32)),
        MavParamType::MAV_PARAM_TYPE_UINT32 => Some(f64::from(value.to_bits())),
        MavParamType::MAV_PARAM_TYPE_UINT8 => Some(f64::from(value.to_bits() as u8)),
        MavParamType::MAV_PARAM_TYPE_INT8 => Some(f64::from(value.to_bits() as i8)),
        MavParamType::MAV_PARAM_TYPE_UINT16 => Some(f64::from(value.to_bits() as u16)),
        MavParamType::MAV_PARAM_TYPE_INT16 => Some(f64::from(value.to_bits() as i16)),
        _ => None,
    }
}

/// The parameter table: the configuration as changed by the operator so far.
pub struct Params {
    config: Config,
    names: Vec<&'static str>,
}

/// What a PARAM_SET did.
#[derive(Debug, Clone, PartialEq)]
pub enum SetOutcome {
    /// A live gain changed: publish the tuning, echo once the stages applied it.
    Live(Tuning),
    /// Refused (why); the value is unchanged.
    Refused(String),
    /// The endpoint applied it itself (echo now).
    Applied,
    /// The value was already that.
    Unchanged,
}

impl Params {
    /// The table of `config`.
    pub fn new(config: Config) -> Self {
        let names = config.px4_params().iter().map(|p| p.name).collect();
        Self { config, names }
    }

    /// The geofence's bounds and breach action under this configuration (GF_*).
    pub fn geofence(&self) -> rtflight_laws::mission::geofence::GeofenceParams {
        self.config.geofence_params()
    }

    /// What an offboard setpoint may ask under this configuration.
    pub fn offboard_limits(&self) -> rtflight_laws::mission::OffboardLimits {
        self.config.offboard_limits()
    }

    /// Number of parameters.
    pub fn count(&self) -> usize {
        self.names.len()
    }

    /// Index of `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| *n == name)
    }

    /// PARAM_VALUE of parameter `index`.
    pub fn value_message(&self, index: usize) -> Option<MavMessage> {
        let all = self.config.px4_params();
        let p = all.get(index)?;
        let (param_value, param_type) = encode(p.value);
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value,
            param_count: all.len() as u16,
            param_index: index as u16,
            param_id: param_id(p.name),
            param_type,
        }))
    }

    /// The configuration as it stands.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Sets `name` to `value`: a live gain changes (and the tuning for the stages is
    /// returned); anything else is refused with the reason, and nothing changes.
    pub fn set(&mut self, name: &str, value: f64, revision: u32) -> SetOutcome {
        let Some(index) = self.index_of(name) else {
            return SetOutcome::Refused(format!("{name}: no such parameter"));
        };
        let current = self.config.px4_params()[index].value;
        #[allow(
            clippy::float_cmp,
            reason = "unchanged means the very number the parameter holds: any other is a change"
        )]
        let same = match current {
            ParamNumber::Real(x) => f64::from(x) == value || (value as f32) == x,
            ParamNumber::Int(i) => f64::from(i) == value,
        };
        if same {
            return SetOutcome::Unchanged;
        }
        if ENDPOINT_PARAMS.contains(&name) {
            let mut changed = self.config.clone();
            return match changed.set_px4_param(name, value) {
                Ok(()) => {
                    self.config = changed;
                    SetOutcome::Applied
                }
                Err(e) => SetOutcome::Refused(e.to_string()),
            };
        }
        if !is_live(name) {
            return SetOutcome::Refused(format!(
                "{name} cannot change in flight: set it in the configuration and restart"
            ));
        }
        let mut changed = self.config.clone();
        if let Err(e) = changed.set_px4_param(name, value) {
            return SetOutcome::Refused(e.to_string());
        }
        match tuning_of(&changed, revision) {
            Ok(t) => {
                self.config = changed;
                SetOutcome::Live(t)
            }
            Err(e) => SetOutcome::Refused(e),
        }
    }

    /// Takes over the gains a running stack already flies with (a restarted endpoint).
    pub fn adopt(&mut self, tuning: &Tuning) {
        let t = tuning;
        let pairs: [(&str, f32); 28] = [
            ("MPC_XY_VEL_MAX", t.vel_xy_max),
            ("MPC_XY_CRUISE", t.cruise_speed),
            ("MPC_XY_P", t.position_p.x),
            ("MPC_Z_P", t.position_p.z),
            ("MPC_XY_VEL_P_ACC", t.velocity_p.x),
            ("MPC_XY_VEL_I_ACC", t.velocity_i.x),
            ("MPC_XY_VEL_D_ACC", t.velocity_d.x),
            ("MPC_Z_VEL_P_ACC", t.velocity_p.z),
            ("MPC_Z_VEL_I_ACC", t.velocity_i.z),
            ("MPC_Z_VEL_D_ACC", t.velocity_d.z),
            ("MC_ROLL_P", t.attitude.proportional_gain.x),
            ("MC_PITCH_P", t.attitude.proportional_gain.y),
            ("MC_YAW_P", t.attitude.proportional_gain.z),
            ("MC_ROLLRATE_P", t.rate.gain_p.x),
            ("MC_ROLLRATE_I", t.rate.gain_i.x),
            ("MC_ROLLRATE_D", t.rate.gain_d.x),
            ("MC_ROLLRATE_FF", t.rate.gain_ff.x),
            ("MC_ROLLRATE_K", t.rate.gain_k.x),
            ("MC_PITCHRATE_P", t.rate.gain_p.y),
            ("MC_PITCHRATE_I", t.rate.gain_i.y),
            ("MC_PITCHRATE_D", t.rate.gain_d.y),
            ("MC_PITCHRATE_FF", t.rate.gain_ff.y),
            ("MC_PITCHRATE_K", t.rate.gain_k.y),
            ("MC_YAWRATE_P", t.rate.gain_p.z),
            ("MC_YAWRATE_I", t.rate.gain_i.z),
            ("MC_YAWRATE_D", t.rate.gain_d.z),
            ("MC_YAWRATE_FF", t.rate.gain_ff.z),
            ("MC_YAWRATE_K", t.rate.gain_k.z),
        ];
        let mut changed = self.config.clone();
        for (name, value) in pairs {
            if changed.set_px4_param(name, f64::from(value)).is_err() {
                return;
            }
        }
        self.config = changed;
    }
}

/// The live gains of `config`, as the stages take them.
pub fn tuning_of(config: &Config, revision: u32) -> Result<Tuning, String> {
    let mission = rtflight_config::default_mission().map_err(|e| e.to_string())?;
    let p = config.stack_params(&mission).map_err(|e| e.to_string())?;
    let c = &p.position.control;
    Ok(Tuning {
        revision,
        position_p: c.gain_pos_p,
        velocity_p: c.gain_vel_p,
        velocity_i: c.gain_vel_i,
        velocity_d: c.gain_vel_d,
        attitude: p.attitude.attitude,
        rate: p.attitude.rate,
        vel_xy_max: p.position.mission.vel_xy_max,
        cruise_speed: p.position.mission.cruise_speed,
    })
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a zero, a copy, a parsed or decoded literal); a tolerance would hide a changed result"
    )]
    use super::*;

    fn params() -> Params {
        Params::new(Config::embedded_default().unwrap())
    }

    #[test]
    fn every_live_parameter_exists_and_a_live_change_makes_a_tuning() {
        let p = params();
        for name in LIVE_PARAMS {
            assert!(p.index_of(name).is_some(), "{name} is not a parameter");
        }
        let mut p = params();
        let SetOutcome::Live(t) = p.set("MPC_XY_P", 1.25, 4) else {
            panic!("not live")
        };
        assert_eq!(t.revision, 4);
        assert_eq!(t.position_p.x, 1.25);
        assert_eq!(t.position_p.y, 1.25);
        let i = p.index_of("MPC_XY_P").unwrap();
        let Some(MavMessage::PARAM_VALUE(v)) = p.value_message(i) else {
            panic!()
        };
        assert_eq!(v.param_value, 1.25);
    }

    #[test]
    fn a_parameter_that_cannot_change_in_flight_is_refused_and_nothing_changes() {
        let mut p = params();
        let i = p.index_of("MPC_TILTMAX_AIR").unwrap();
        let before = p.value_message(i);
        let SetOutcome::Refused(why) = p.set("MPC_TILTMAX_AIR", 30.0, 1) else {
            panic!("accepted")
        };
        assert!(why.contains("restart"), "{why}");
        assert_eq!(p.value_message(i), before);
        let SetOutcome::Refused(why) = p.set("MPC_XY_P", -5.0, 1) else {
            panic!("out of range accepted")
        };
        assert!(why.contains("MPC_XY_P"), "{why}");
        let SetOutcome::Refused(_) = p.set("NO_SUCH_PARAM", 1.0, 1) else {
            panic!("unknown accepted")
        };
    }

    #[test]
    fn mis_takeoff_alt_is_applied_by_the_endpoint_and_the_speeds_go_to_the_stages() {
        let mut p = params();
        assert_eq!(p.set("MIS_TAKEOFF_ALT", 6.0, 1), SetOutcome::Applied);
        assert_eq!(p.config().commander.MIS_TAKEOFF_ALT, 6.0);
        let SetOutcome::Refused(why) = p.set("MIS_TAKEOFF_ALT", 0.1, 1) else {
            panic!("out of range accepted")
        };
        assert!(why.contains("MIS_TAKEOFF_ALT"), "{why}");
        assert_eq!(p.config().commander.MIS_TAKEOFF_ALT, 6.0, "unchanged");
        let outcome = p.set("MPC_XY_VEL_MAX", 3.0, 2);
        let SetOutcome::Live(t) = outcome else {
            panic!("not live: {outcome:?}")
        };
        assert_eq!(t.vel_xy_max, 3.0);
        assert_eq!(
            t.cruise_speed, 3.0,
            "the cruise speed is flown at most at the maximum"
        );
        assert_eq!(
            p.config().position.MPC_XY_CRUISE,
            5.0,
            "the parameter stays (PX4)"
        );
        let outcome = p.set("MPC_XY_CRUISE", 2.5, 3);
        assert!(
            matches!(outcome, SetOutcome::Refused(_)),
            "below MPC_XY_CRUISE's range 3-20"
        );
        let outcome = p.set("MPC_XY_CRUISE", 4.0, 3);
        let SetOutcome::Live(t) = outcome else {
            panic!("not live: {outcome:?}")
        };
        assert_eq!((t.vel_xy_max, t.cruise_speed), (3.0, 3.0));
        assert_eq!(p.offboard_limits().vel_xy_max, 3.0);
    }

    #[test]
    fn integers_travel_bytewise_and_decode_by_type() {
        let (v, t) = encode(ParamNumber::Int(800));
        assert_eq!(t, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(v.to_bits(), 800);
        assert_eq!(decode(v, t), Some(800.0));
        assert_eq!(decode(1.5, MavParamType::MAV_PARAM_TYPE_REAL32), Some(1.5));
        assert_eq!(name_of(b"MPC_XY_P\0\0\0\0\0\0\0\0"), "MPC_XY_P");
    }

    #[test]
    fn adopting_a_running_tuning_shows_its_gains() {
        let mut p = params();
        let mut t = tuning_of(p.config(), 2).unwrap();
        t.rate.gain_p.x = 0.2;
        p.adopt(&t);
        let i = p.index_of("MC_ROLLRATE_P").unwrap();
        let Some(MavMessage::PARAM_VALUE(v)) = p.value_message(i) else {
            panic!()
        };
        assert_eq!(v.param_value, 0.2);
    }
}
