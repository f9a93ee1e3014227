//! Mission files: a TOML list of `[[item]]` tables a person can write by hand (or a
//! QGroundControl `.plan`, [`crate::plan`]).
//!
//! ```toml
//! name = "survey"
//! [[item]]
//! type = "takeoff"          # takeoff | waypoint | loiter | land
//! altitude = 10.0           # metres above home
//! [[item]]
//! type = "waypoint"
//! lat = 47.3979             # or north/east in metres from home
//! lon = 8.5461
//! altitude = 10.0
//! acceptance_radius = 1.0   # optional, default NAV_ACC_RAD
//! hold_time = 2.0           # optional, seconds
//! yaw_deg = 90.0            # optional, default: face the waypoint
//! cruise_speed = 5.0        # optional, default MPC_XY_CRUISE
//! [[item]]
//! type = "loiter"
//! time = 5.0                # hold here (or at lat/lon/north/east) for 5 s
//! [[item]]
//! type = "land"
//! ```
//! Every error names the item (1-based) and the field.

use crate::error::ConfigError;
use rtflight_laws::mission::{Horizontal, ItemKind, Mission, MissionItem, RawItem};
use rtflight_laws::named::Named;
use rtflight_laws::stages::position::MissionTrajectory;

/// The mission flown when none is given: take-off, four lat/lon waypoints, landing.
pub const DEFAULT_MISSION: &str = include_str!("../../../config/missions/survey.toml");
/// Name used in errors for the embedded default mission.
pub const DEFAULT_MISSION_NAME: &str = "<embedded config/missions/survey.toml>";

/// A mission read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionFile {
    /// The `name` field (or the file name).
    pub name: String,
    /// The validated mission.
    pub mission: Mission,
    /// The MAVLink items the mission was read from, exactly (a QGroundControl `.plan`), so a
    /// ground station downloads what was planned; `None` for a TOML mission.
    pub raw: Option<Vec<RawItem>>,
    /// The mission's own setpoint generation (`trajectory = "step" | "v1.6.5" | "px4"`), over
    /// `[position] trajectory`; `None`: the configuration's.
    pub trajectory: Option<MissionTrajectory>,
}

/// Reads and validates a mission file: a QGroundControl plan if the name ends in `.plan`
/// ([`crate::plan`]; the name is the file stem), else a TOML mission.
pub fn load_mission(path: &std::path::Path) -> Result<MissionFile, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(&file, "", format!("cannot read: {e}")))?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("plan"))
    {
        let name = path
            .file_stem()
            .map_or_else(|| file.clone(), |s| s.to_string_lossy().into_owned());
        return crate::plan::parse_plan_mission(&text, &file, &name);
    }
    parse_mission(&text, &file)
}

/// The embedded default mission.
pub fn default_mission() -> Result<MissionFile, ConfigError> {
    parse_mission(DEFAULT_MISSION, DEFAULT_MISSION_NAME)
}

/// The seed paper's scenario (`config/missions/paper.toml`), embedded.
pub const PAPER_MISSION: &str = include_str!("../../../config/missions/paper.toml");
/// How errors name the embedded paper mission.
pub const PAPER_MISSION_NAME: &str = "<embedded config/missions/paper.toml>";

/// The embedded seed-paper mission.
pub fn paper_mission() -> Result<MissionFile, ConfigError> {
    parse_mission(PAPER_MISSION, PAPER_MISSION_NAME)
}

/// Parses and validates mission `text`; `file` names it in errors.
pub fn parse_mission(text: &str, file: &str) -> Result<MissionFile, ConfigError> {
    let root: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        ConfigError::new(file, "", format!("is not valid TOML: {e}"))
    })?;
    let mut name = file.to_owned();
    let mut items_value = None;
    let mut trajectory = None;
    for (key, value) in &root {
        match key.as_str() {
            "name" => match value {
                toml::Value::String(s) => name = s.clone(),
                other => {
                    return Err(ConfigError::new(
                        file,
                        "field `name`",
                        format!("must be a string, not {}", other.type_str()),
                    ));
                }
            },
            "description" => {}
            "trajectory" => match value.as_str().and_then(MissionTrajectory::from_name) {
                Some(t) => trajectory = Some(t),
                None => {
                    return Err(ConfigError::new(
                        file,
                        "field `trajectory`",
                        format!("= {value} is not {}", MissionTrajectory::expected()),
                    ));
                }
            },
            "item" => items_value = Some(value),
            other => {
                return Err(ConfigError::new(
                    file,
                    format!("field `{other}`"),
                    "is not a known field (expected name, description, trajectory, [[item]])",
                ));
            }
        }
    }
    let Some(toml::Value::Array(items)) = items_value else {
        return Err(ConfigError::new(file, "", "has no [[item]] entries"));
    };
    let mut parsed = Vec::with_capacity(items.len());
    for (i, value) in items.iter().enumerate() {
        let toml::Value::Table(t) = value else {
            return Err(ConfigError::new(
                file,
                format!("item {}", i + 1),
                "must be a table",
            ));
        };
        parsed.push(parse_item(t, i, file)?);
    }
    let mission = Mission::new(&parsed).map_err(|e| ConfigError::new(file, "", e.to_string()))?;
    Ok(MissionFile {
        name,
        mission,
        raw: None,
        trajectory,
    })
}

fn parse_item(t: &toml::Table, i: usize, file: &str) -> Result<MissionItem, ConfigError> {
    let at = |field: &str| format!("item {} field `{field}`", i + 1);
    let num = |field: &str| -> Result<Option<f64>, ConfigError> {
        match t.get(field) {
            None => Ok(None),
            Some(toml::Value::Float(f)) => Ok(Some(*f)),
            Some(toml::Value::Integer(n)) => Ok(Some(*n as f64)),
            Some(other) => Err(ConfigError::new(
                file,
                at(field),
                format!("must be a number, not {}", other.type_str()),
            )),
        }
    };
    let kind = match t.get("type") {
        Some(toml::Value::String(s)) => match s.as_str() {
            "takeoff" => ItemKind::Takeoff,
            "waypoint" => ItemKind::Waypoint,
            "loiter" => ItemKind::Loiter,
            "land" => ItemKind::Land,
            other => {
                return Err(ConfigError::new(
                    file,
                    at("type"),
                    format!("= {other:?} is not one of takeoff, waypoint, loiter, land"),
                ));
            }
        },
        Some(other) => {
            return Err(ConfigError::new(
                file,
                at("type"),
                format!("must be a string, not {}", other.type_str()),
            ));
        }
        None => return Err(ConfigError::new(file, at("type"), "is missing")),
    };
    const FIELDS: [&str; 11] = [
        "type",
        "lat",
        "lon",
        "north",
        "east",
        "altitude",
        "acceptance_radius",
        "hold_time",
        "time",
        "yaw_deg",
        "cruise_speed",
    ];
    for key in t.keys() {
        if !FIELDS.contains(&key.as_str()) {
            return Err(ConfigError::new(
                file,
                at(key),
                format!(
                    "is not a known field (expected one of {})",
                    FIELDS.join(", ")
                ),
            ));
        }
    }
    let horizontal = match (num("lat")?, num("lon")?, num("north")?, num("east")?) {
        (Some(lat), Some(lon), None, None) => Horizontal::Global { lat, lon },
        (None, None, Some(north), Some(east)) => Horizontal::Local {
            north: north as f32,
            east: east as f32,
        },
        (None, None, None, None) => Horizontal::Here,
        (Some(_), None, ..) => {
            return Err(ConfigError::new(
                file,
                at("lon"),
                "is missing (lat needs lon)",
            ));
        }
        (None, Some(_), ..) => {
            return Err(ConfigError::new(
                file,
                at("lat"),
                "is missing (lon needs lat)",
            ));
        }
        (None, None, Some(_), None) => {
            return Err(ConfigError::new(
                file,
                at("east"),
                "is missing (north needs east)",
            ));
        }
        (None, None, None, Some(_)) => {
            return Err(ConfigError::new(
                file,
                at("north"),
                "is missing (east needs north)",
            ));
        }
        _ => {
            return Err(ConfigError::new(
                file,
                at("lat"),
                "give either lat/lon or north/east, not both",
            ));
        }
    };
    let f32_or_nan = |v: Option<f64>| v.map_or(f32::NAN, |x| x as f32);
    let hold = match (kind, num("hold_time")?, num("time")?) {
        (ItemKind::Loiter, None, Some(t)) | (ItemKind::Loiter, Some(t), None) => t,
        (ItemKind::Loiter, None, None) => {
            return Err(ConfigError::new(
                file,
                at("time"),
                "is missing (a loiter item needs a time)",
            ));
        }
        (_, _, Some(_)) if kind != ItemKind::Loiter => {
            return Err(ConfigError::new(
                file,
                at("time"),
                "is only for loiter items (use hold_time on a waypoint)",
            ));
        }
        (_, Some(_), Some(_)) => {
            return Err(ConfigError::new(
                file,
                at("time"),
                "give time or hold_time, not both",
            ));
        }
        (_, h, _) => h.unwrap_or(0.0),
    };
    let mut item = MissionItem::new(kind, horizontal, f32_or_nan(num("altitude")?));
    item.acceptance_radius = f32_or_nan(num("acceptance_radius")?);
    item.hold_time = hold as f32;
    item.yaw = num("yaw_deg")?.map_or(f32::NAN, |d| (d as f32).to_radians());
    item.cruise_speed = f32_or_nan(num("cruise_speed")?);
    Ok(item)
}
