//! Mission files: a TOML list of `[[item]]` tables a person can write by hand (or a
//! QGroundControl `.plan`, [`crate::plan`]).
//!
//! ```toml
//! name = "survey"
//! [[item]]
//! type = "takeoff"          # takeoff | waypoint | loiter | land | return, and below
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
//! type = "speed"
//! speed = 3.0               # the legs after it at 3 m/s (no speed: back to MPC_XY_CRUISE)
//! [[item]]
//! type = "jump"
//! to = 2                    # back to item 2 ...
//! repeat = 1                # ... once more (PX4's DO_JUMP: the section flies 1 + repeat times)
//! [[item]]
//! type = "yaw"
//! yaw_deg = 90.0            # turn here to east (relative = true: by 90° clockwise)
//! [[item]]
//! type = "delay"
//! time = 3.0                # hold here for 3 s (also: condition_delay)
//! [[item]]
//! type = "land"
//! ```
//! Also `loiter_unlimited` (hold at a position until the operator moves on), `loiter_turns`
//! (`turns`, `radius`: held for the time the turns would take) and `set_home` (home to the
//! item's position, or to the vehicle's without one).
//! Every error names the item (1-based) and the field.

use crate::error::ConfigError;
use rtflight_laws::mission::geofence::{Geofence, RallyPoints};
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
    /// The geofence (a `.plan`'s `geoFence`; none for a TOML mission).
    pub fence: Geofence,
    /// The rally points (a `.plan`'s `rallyPoints`; none for a TOML mission).
    pub rally: RallyPoints,
}

/// A mission without a file: no name, items, fence or rally points of its own.
impl From<Mission> for MissionFile {
    fn from(mission: Mission) -> Self {
        Self {
            name: String::new(),
            mission,
            raw: None,
            trajectory: None,
            fence: Geofence::EMPTY,
            rally: RallyPoints::EMPTY,
        }
    }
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
        fence: Geofence::EMPTY,
        rally: RallyPoints::EMPTY,
    })
}

/// The item types a mission file may name (payload items come from ground stations only).
const TOML_KINDS: &[&str] = &[
    "takeoff",
    "waypoint",
    "loiter",
    "loiter_unlimited",
    "loiter_turns",
    "delay",
    "condition_delay",
    "yaw",
    "speed",
    "jump",
    "set_home",
    "land",
    "return",
];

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
        Some(toml::Value::String(s)) => match ItemKind::from_name(s) {
            // Payload items come from ground stations only: a hand-written mission has no
            // camera to name.
            Some(kind) if kind != ItemKind::Payload => kind,
            _ => {
                let closest = TOML_KINDS
                    .iter()
                    .map(|k| (crate::params::edit_distance(s, k), k))
                    .min_by_key(|(d, _)| *d)
                    .filter(|(d, _)| *d <= 3)
                    .map_or(String::new(), |(_, k)| format!(" (did you mean {k}?)"));
                return Err(ConfigError::new(
                    file,
                    at("type"),
                    format!("= {s:?} is not one of {}{closest}", TOML_KINDS.join(", ")),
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
    const FIELDS: [&str; 17] = [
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
        "relative",
        "speed",
        "to",
        "repeat",
        "turns",
        "radius",
    ];
    // The fields only some kinds take.
    let only = |field: &str, kinds: &[ItemKind], what: &str| -> Result<(), ConfigError> {
        if t.contains_key(field) && !kinds.contains(&kind) {
            return Err(ConfigError::new(
                file,
                at(field),
                format!("is only for {what} items"),
            ));
        }
        Ok(())
    };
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
    only("relative", &[ItemKind::Yaw], "yaw")?;
    only("speed", &[ItemKind::ChangeSpeed], "speed")?;
    only("to", &[ItemKind::Jump], "jump")?;
    only("repeat", &[ItemKind::Jump], "jump")?;
    only("turns", &[ItemKind::LoiterTurns], "loiter_turns")?;
    only("radius", &[ItemKind::LoiterTurns], "loiter_turns")?;
    let f32_or_nan = |v: Option<f64>| v.map_or(f32::NAN, |x| x as f32);
    let timed = matches!(
        kind,
        ItemKind::Loiter | ItemKind::Delay | ItemKind::ConditionDelay
    );
    let hold = match (kind, num("hold_time")?, num("time")?) {
        (_, None, Some(t)) | (_, Some(t), None) if timed => t,
        (_, None, None) if timed => {
            return Err(ConfigError::new(
                file,
                at("time"),
                format!("is missing (a {} item needs a time)", kind.name()),
            ));
        }
        (ItemKind::LoiterTurns, None, None) => {
            let turns = num("turns")?.ok_or_else(|| {
                ConfigError::new(
                    file,
                    at("turns"),
                    "is missing (a loiter_turns item needs its turns)",
                )
            })?;
            f64::from(rtflight_laws::mission::mavlink_items::loiter_turns_time(
                turns as f32,
                num("radius")?.unwrap_or(0.0) as f32,
            ))
        }
        (_, _, Some(_)) if !timed => {
            return Err(ConfigError::new(
                file,
                at("time"),
                "is only for loiter, delay and condition_delay items (use hold_time on a waypoint)",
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
    match kind {
        // No speed: back to MPC_XY_CRUISE.
        ItemKind::ChangeSpeed => item.cruise_speed = f32_or_nan(num("speed")?),
        ItemKind::Yaw => {
            if item.yaw.is_nan() {
                return Err(ConfigError::new(
                    file,
                    at("yaw_deg"),
                    "is missing (a yaw item needs the heading, or the turn with relative = true)",
                ));
            }
            item.relative_yaw = match t.get("relative") {
                None => false,
                Some(toml::Value::Boolean(b)) => *b,
                Some(other) => {
                    return Err(ConfigError::new(
                        file,
                        at("relative"),
                        format!("must be true or false, not {}", other.type_str()),
                    ));
                }
            };
        }
        ItemKind::Jump => {
            let whole = |field: &str, min: f64| -> Result<u16, ConfigError> {
                match num(field)? {
                    Some(v) if v.fract() == 0.0 && (min..=65_535.0).contains(&v) => Ok(v as u16),
                    Some(v) => Err(ConfigError::new(
                        file,
                        at(field),
                        format!("= {v} must be a whole number from {min}"),
                    )),
                    None => Err(ConfigError::new(
                        file,
                        at(field),
                        "is missing (a jump item needs `to`, the item number, and `repeat`)",
                    )),
                }
            };
            // `to` counts items from 1, as the errors do.
            item.jump_target = whole("to", 1.0)? - 1;
            item.repeat = whole("repeat", 0.0)?;
        }
        _ => {}
    }
    Ok(item)
}
