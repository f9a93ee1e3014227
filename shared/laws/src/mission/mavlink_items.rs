//! MAVLink mission items (`MISSION_ITEM_INT`, mavlink-reference.md §4.5) and the law's
//! [`Mission`]: what a ground station uploads becomes a validated mission, and a mission that
//! came from a TOML file becomes the items a ground station downloads.
//!
//! Supported commands: NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS,
//! NAV_LOITER_TIME, NAV_LAND, NAV_RETURN_TO_LAUNCH, NAV_DELAY, CONDITION_DELAY,
//! CONDITION_YAW, DO_CHANGE_SPEED, DO_JUMP, DO_SET_HOME, and the payload commands
//! ([`PAYLOAD_COMMANDS`]: stored, not acted on). Supported frames: GLOBAL_INT / GLOBAL (altitude above mean sea level,
//! converted with the home altitude), GLOBAL_RELATIVE_ALT_INT / GLOBAL_RELATIVE_ALT (altitude
//! above home, taken as is) and MISSION for items without a position. The non-INT frames
//! carry degE7 in `x`/`y` as well (MAVSDK uploads frame 3 with degE7, reference §4.5).
//!
//! Nothing here allocates: a mission is assembled in a fixed array.

use core::fmt;

use serde::{Deserialize, Serialize};

use super::mission::{
    Horizontal, ItemKind, MAX_MISSION_ITEMS, Mission, MissionError, MissionItem, MissionProblem,
};
use crate::geo::MapProjection;

/// MAV_CMD_NAV_WAYPOINT: param1 hold [s], param2 acceptance radius [m], param4 yaw [deg].
pub const MAV_CMD_NAV_WAYPOINT: u16 = 16;
/// MAV_CMD_NAV_LOITER_TIME: param1 time [s].
pub const MAV_CMD_NAV_LOITER_TIME: u16 = 19;
/// MAV_CMD_NAV_RETURN_TO_LAUNCH: no parameters.
pub const MAV_CMD_NAV_RETURN_TO_LAUNCH: u16 = 20;
/// MAV_CMD_NAV_LAND: param4 yaw [deg], position optional.
pub const MAV_CMD_NAV_LAND: u16 = 21;
/// MAV_CMD_NAV_TAKEOFF: param4 yaw [deg], z altitude.
pub const MAV_CMD_NAV_TAKEOFF: u16 = 22;
/// MAV_CMD_NAV_LOITER_UNLIM: param4 yaw [deg], position optional.
pub const MAV_CMD_NAV_LOITER_UNLIM: u16 = 17;
/// MAV_CMD_NAV_LOITER_TURNS: param1 turns, param3 radius [m].
pub const MAV_CMD_NAV_LOITER_TURNS: u16 = 18;
/// MAV_CMD_NAV_DELAY: param1 delay [s] (negative: none).
pub const MAV_CMD_NAV_DELAY: u16 = 93;
/// MAV_CMD_CONDITION_DELAY: param1 delay [s].
pub const MAV_CMD_CONDITION_DELAY: u16 = 112;
/// MAV_CMD_CONDITION_YAW: param1 angle [deg], param3 direction, param4 relative.
pub const MAV_CMD_CONDITION_YAW: u16 = 115;
/// MAV_CMD_DO_JUMP: param1 target sequence number, param2 repeat count.
pub const MAV_CMD_DO_JUMP: u16 = 177;
/// MAV_CMD_DO_CHANGE_SPEED: param1 speed type, param2 speed [m/s] (≤ 0: the default).
pub const MAV_CMD_DO_CHANGE_SPEED: u16 = 178;
/// MAV_CMD_DO_SET_HOME: param1 1 = the vehicle's position, 0 = the item's.
pub const MAV_CMD_DO_SET_HOME: u16 = 179;

/// MAV_FRAME_GLOBAL: altitude above mean sea level (x/y accepted as degE7).
pub const MAV_FRAME_GLOBAL: u8 = 0;
/// MAV_FRAME_MISSION: an item without a position.
pub const MAV_FRAME_MISSION: u8 = 2;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT: altitude above home (x/y accepted as degE7).
pub const MAV_FRAME_GLOBAL_RELATIVE_ALT: u8 = 3;
/// MAV_FRAME_GLOBAL_INT: degE7, altitude above mean sea level.
pub const MAV_FRAME_GLOBAL_INT: u8 = 5;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: degE7, altitude above home.
pub const MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: u8 = 6;

/// MAV_MISSION_RESULT values [`RawItemError::mav_mission_result`] returns (common.xml).
mod result {
    pub const ERROR: u8 = 1;
    pub const UNSUPPORTED_FRAME: u8 = 2;
    pub const UNSUPPORTED: u8 = 3;
    pub const NO_SPACE: u8 = 4;
    /// MAV_MISSION_INVALID_PARAM1; param n is `INVALID_PARAM1 + n - 1` up to PARAM7 = 12.
    pub const INVALID_PARAM1: u8 = 6;
}

/// One mission item exactly as MISSION_ITEM_INT carries it (what a GCS uploaded, echoed back
/// on download).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RawItem {
    /// MAV_CMD.
    pub command: u16,
    /// MAV_FRAME.
    pub frame: u8,
    /// Continue to the next item when this one is done (1) or wait (0).
    pub autocontinue: u8,
    /// param1 (meaning per command).
    pub param1: f32,
    /// param2.
    pub param2: f32,
    /// param3.
    pub param3: f32,
    /// param4.
    pub param4: f32,
    /// Latitude [degE7] (param5).
    pub x: i32,
    /// Longitude [degE7] (param6).
    pub y: i32,
    /// Altitude [m] in the frame (param7).
    pub z: f32,
}

/// Why a raw item cannot become part of a mission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RawItemProblem {
    /// A MAV_CMD this stack does not fly.
    UnsupportedCommand(u16),
    /// A MAV_FRAME this stack does not accept (or MISSION for an item with a position).
    UnsupportedFrame(u8),
    /// A parameter with an invalid value, as sent: params 1–4, 5 = x (latitude [deg]),
    /// 6 = y (longitude [deg]), 7 = z (altitude [m]).
    InvalidParam {
        /// 1..=7.
        param: u8,
        /// The value as the item carries it (x/y in degrees).
        value: f64,
    },
    /// The mission as a whole is invalid ([`Mission::new`]'s verdict), e.g. a land item
    /// that is not the last.
    Mission(MissionProblem),
    /// An item in an AMSL frame (GLOBAL, GLOBAL_INT) but no home altitude is known.
    NoHomeAltitude,
}

/// A raw item that was refused, and which one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawItemError {
    /// 0-based sequence number of the item (0 for defects of the whole mission, e.g. an
    /// empty one; [`MAX_MISSION_ITEMS`] for the first item that does not fit).
    pub index: usize,
    /// What is wrong.
    pub problem: RawItemProblem,
}

impl RawItemError {
    /// The MAV_MISSION_RESULT to answer the upload with: UNSUPPORTED_FRAME (2), UNSUPPORTED
    /// (3), INVALID_PARAM1..7 (6..=12), NO_SPACE (4) for too many items, ERROR (1) otherwise.
    pub fn mav_mission_result(&self) -> u8 {
        match self.problem {
            RawItemProblem::UnsupportedCommand(_) => result::UNSUPPORTED,
            RawItemProblem::UnsupportedFrame(_) => result::UNSUPPORTED_FRAME,
            RawItemProblem::InvalidParam { param, .. } if (1..=7).contains(&param) => {
                result::INVALID_PARAM1 + param - 1
            }
            RawItemProblem::Mission(MissionProblem::TooManyItems(_)) => result::NO_SPACE,
            RawItemProblem::InvalidParam { .. }
            | RawItemProblem::Mission(_)
            | RawItemProblem::NoHomeAltitude => result::ERROR,
        }
    }
}

impl fmt::Display for RawItemProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RawItemProblem::UnsupportedCommand(command) => {
                match command_name(command) {
                    Some(name) => write!(f, "unsupported command {command} ({name})")?,
                    None => write!(f, "unsupported command {command}")?,
                }
                write!(
                    f,
                    ": supported are NAV_WAYPOINT (16), NAV_LOITER_UNLIM (17), NAV_LOITER_TURNS (18), NAV_LOITER_TIME (19), NAV_RETURN_TO_LAUNCH (20), NAV_LAND (21), NAV_TAKEOFF (22), NAV_DELAY (93), CONDITION_DELAY (112), CONDITION_YAW (115), DO_JUMP (177), DO_CHANGE_SPEED (178), DO_SET_HOME (179) and the camera and gimbal commands"
                )
            }
            RawItemProblem::UnsupportedFrame(frame) => {
                match frame_name(frame) {
                    Some(name) => write!(f, "unsupported frame {frame} ({name})")?,
                    None => write!(f, "unsupported frame {frame}")?,
                }
                write!(
                    f,
                    ": use GLOBAL_RELATIVE_ALT_INT (6) or GLOBAL_INT (5), or MISSION (2) for an item without a position"
                )
            }
            RawItemProblem::InvalidParam { param, value } => {
                let what = match param {
                    5 => "x (latitude, deg)",
                    6 => "y (longitude, deg)",
                    7 => "z (altitude, m)",
                    1 => "param1",
                    2 => "param2",
                    3 => "param3",
                    _ => "param4",
                };
                write!(f, "invalid {what} = {value}")
            }
            RawItemProblem::Mission(problem) => write!(f, "{problem}"),
            RawItemProblem::NoHomeAltitude => write!(
                f,
                "has an altitude above mean sea level (frame GLOBAL or GLOBAL_INT) but no home altitude is known"
            ),
        }
    }
}

impl fmt::Display for RawItemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "item {}: {}", self.index, self.problem)
    }
}

impl std::error::Error for RawItemError {}

/// The name of a MAV_CMD without its `MAV_CMD_` prefix (the mission-related ones of
/// common.xml), for error messages.
pub fn command_name(command: u16) -> Option<&'static str> {
    COMMAND_NAMES
        .iter()
        .find(|(c, _)| *c == command)
        .map(|(_, name)| *name)
}

const COMMAND_NAMES: &[(u16, &str)] = &[
    (16, "NAV_WAYPOINT"),
    (17, "NAV_LOITER_UNLIM"),
    (18, "NAV_LOITER_TURNS"),
    (19, "NAV_LOITER_TIME"),
    (20, "NAV_RETURN_TO_LAUNCH"),
    (21, "NAV_LAND"),
    (22, "NAV_TAKEOFF"),
    (23, "NAV_LAND_LOCAL"),
    (24, "NAV_TAKEOFF_LOCAL"),
    (25, "NAV_FOLLOW"),
    (30, "NAV_CONTINUE_AND_CHANGE_ALT"),
    (31, "NAV_LOITER_TO_ALT"),
    (34, "DO_ORBIT"),
    (80, "NAV_ROI"),
    (82, "NAV_SPLINE_WAYPOINT"),
    (84, "NAV_VTOL_TAKEOFF"),
    (85, "NAV_VTOL_LAND"),
    (92, "NAV_GUIDED_ENABLE"),
    (93, "NAV_DELAY"),
    (94, "NAV_PAYLOAD_PLACE"),
    (112, "CONDITION_DELAY"),
    (113, "CONDITION_CHANGE_ALT"),
    (114, "CONDITION_DISTANCE"),
    (115, "CONDITION_YAW"),
    (176, "DO_SET_MODE"),
    (177, "DO_JUMP"),
    (178, "DO_CHANGE_SPEED"),
    (179, "DO_SET_HOME"),
    (180, "DO_SET_PARAMETER"),
    (181, "DO_SET_RELAY"),
    (182, "DO_REPEAT_RELAY"),
    (183, "DO_SET_SERVO"),
    (184, "DO_REPEAT_SERVO"),
    (185, "DO_FLIGHTTERMINATION"),
    (186, "DO_CHANGE_ALTITUDE"),
    (187, "DO_SET_ACTUATOR"),
    (189, "DO_LAND_START"),
    (191, "DO_GO_AROUND"),
    (192, "DO_REPOSITION"),
    (193, "DO_PAUSE_CONTINUE"),
    (195, "DO_SET_ROI_LOCATION"),
    (196, "DO_SET_ROI_WPNEXT_OFFSET"),
    (197, "DO_SET_ROI_NONE"),
    (201, "DO_SET_ROI"),
    (202, "DO_DIGICAM_CONFIGURE"),
    (203, "DO_DIGICAM_CONTROL"),
    (204, "DO_MOUNT_CONFIGURE"),
    (205, "DO_MOUNT_CONTROL"),
    (206, "DO_SET_CAM_TRIGG_DIST"),
    (207, "DO_FENCE_ENABLE"),
    (208, "DO_PARACHUTE"),
    (211, "DO_GRIPPER"),
    (213, "NAV_SET_YAW_SPEED"),
    (214, "DO_SET_CAM_TRIGG_INTERVAL"),
    (220, "DO_MOUNT_CONTROL_QUAT"),
    (223, "DO_ENGINE_CONTROL"),
    (224, "DO_SET_MISSION_CURRENT"),
    (530, "SET_CAMERA_MODE"),
    (531, "SET_CAMERA_ZOOM"),
    (532, "SET_CAMERA_FOCUS"),
    (600, "JUMP_TAG"),
    (601, "DO_JUMP_TAG"),
    (1000, "DO_GIMBAL_MANAGER_PITCHYAW"),
    (1001, "DO_GIMBAL_MANAGER_CONFIGURE"),
    (2000, "IMAGE_START_CAPTURE"),
    (2001, "IMAGE_STOP_CAPTURE"),
    (2003, "DO_TRIGGER_CONTROL"),
    (2500, "VIDEO_START_CAPTURE"),
    (2501, "VIDEO_STOP_CAPTURE"),
    (3000, "DO_VTOL_TRANSITION"),
    (5000, "NAV_FENCE_RETURN_POINT"),
    (5001, "NAV_FENCE_POLYGON_VERTEX_INCLUSION"),
    (5002, "NAV_FENCE_POLYGON_VERTEX_EXCLUSION"),
    (5003, "NAV_FENCE_CIRCLE_INCLUSION"),
    (5004, "NAV_FENCE_CIRCLE_EXCLUSION"),
    (5100, "NAV_RALLY_POINT"),
];

/// The name of a MAV_FRAME without its `MAV_FRAME_` prefix, for error messages.
pub fn frame_name(frame: u8) -> Option<&'static str> {
    Some(match frame {
        0 => "GLOBAL",
        1 => "LOCAL_NED",
        2 => "MISSION",
        3 => "GLOBAL_RELATIVE_ALT",
        4 => "LOCAL_ENU",
        5 => "GLOBAL_INT",
        6 => "GLOBAL_RELATIVE_ALT_INT",
        7 => "LOCAL_OFFSET_NED",
        8 => "BODY_NED",
        9 => "BODY_OFFSET_NED",
        10 => "GLOBAL_TERRAIN_ALT",
        11 => "GLOBAL_TERRAIN_ALT_INT",
        12 => "BODY_FRD",
        20 => "LOCAL_FRD",
        21 => "LOCAL_FLU",
        _ => return None,
    })
}

/// How a frame references altitude.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Reference {
    /// Above mean sea level.
    Amsl,
    /// Above home.
    Home,
    /// MAV_FRAME_MISSION: no position; an altitude is taken as above home.
    NoPosition,
}

const EMPTY_SLOT: MissionItem = MissionItem::new(ItemKind::Waypoint, Horizontal::Here, f32::NAN);

/// Degrees of a degE7 coordinate.
pub(crate) fn degrees(e7: i32) -> f64 {
    f64::from(e7) / 1e7
}

/// degE7 of a coordinate in degrees (saturating; a validated mission is in range).
pub(crate) fn deg_e7(degrees: f64) -> i32 {
    (degrees * 1e7).round() as i32
}

/// Converts a GCS's items to a validated [`Mission`].
///
/// `home_amsl` converts the AMSL frames (GLOBAL 0, GLOBAL_INT 5) to above-home altitudes;
/// the relative frames (3, 6) are taken as is; MISSION (2) only for items without a position
/// (return-to-launch, or takeoff/land/loiter with lat = lon = 0). Frames 0 and 3 carry degE7
/// like their INT forms. lat = lon = 0 on a takeoff, land or loiter means
/// [`Horizontal::Here`]; a waypoint at lat = lon = 0 is refused (param5). Waypoint: param1
/// hold [s] (NaN = 0), param2 acceptance radius [m] (0 or NaN = NAV_ACC_RAD), param4 yaw [deg]
/// (NaN = face the waypoint). Takeoff and land: param4 yaw. Loiter-time: param1 time [s].
/// Return-to-launch: parameters and position ignored.
///
/// Errors name the item: an unsupported command or frame, an out-of-range coordinate
/// (param 5/6), and the verdict of [`Mission::new`] — a value out of its range is reported
/// as [`RawItemProblem::InvalidParam`] with the parameter that carried it (param1 hold,
/// param2 acceptance radius, param4 yaw, 5/6 lat/lon, 7 altitude), a structural defect
/// (land not last, takeoff not first, takeoff without altitude, empty, too many items) as
/// [`RawItemProblem::Mission`].
pub fn mission_from_raw(
    items: &[RawItem],
    home_amsl: Option<f32>,
) -> Result<Mission, RawItemError> {
    if items.len() > MAX_MISSION_ITEMS {
        return Err(RawItemError {
            index: MAX_MISSION_ITEMS,
            problem: RawItemProblem::Mission(MissionProblem::TooManyItems(items.len())),
        });
    }
    let mut converted = [EMPTY_SLOT; MAX_MISSION_ITEMS];
    for (index, (slot, raw)) in converted.iter_mut().zip(items).enumerate() {
        *slot = item_from_raw(raw, home_amsl).map_err(|problem| RawItemError { index, problem })?;
    }
    Mission::new(&converted[..items.len()]).map_err(|e| mission_error(&e, items))
}

/// The item kind of a MAV_CMD, if this stack flies it.
fn kind_of(command: u16) -> Result<ItemKind, RawItemProblem> {
    Ok(match command {
        MAV_CMD_NAV_WAYPOINT => ItemKind::Waypoint,
        MAV_CMD_NAV_LOITER_UNLIM => ItemKind::LoiterUnlimited,
        MAV_CMD_NAV_LOITER_TURNS => ItemKind::LoiterTurns,
        MAV_CMD_NAV_LOITER_TIME => ItemKind::Loiter,
        MAV_CMD_NAV_RETURN_TO_LAUNCH => ItemKind::ReturnToLaunch,
        MAV_CMD_NAV_LAND => ItemKind::Land,
        MAV_CMD_NAV_TAKEOFF => ItemKind::Takeoff,
        MAV_CMD_NAV_DELAY => ItemKind::Delay,
        MAV_CMD_CONDITION_DELAY => ItemKind::ConditionDelay,
        MAV_CMD_CONDITION_YAW => ItemKind::Yaw,
        MAV_CMD_DO_CHANGE_SPEED => ItemKind::ChangeSpeed,
        MAV_CMD_DO_JUMP => ItemKind::Jump,
        MAV_CMD_DO_SET_HOME => ItemKind::SetHome,
        payload if is_payload(payload) => ItemKind::Payload,
        other => return Err(RawItemProblem::UnsupportedCommand(other)),
    })
}

/// Parameter `param` (1-7) of an item carries a value its command cannot take.
fn invalid(param: u8, value: f32) -> RawItemProblem {
    RawItemProblem::InvalidParam {
        param,
        value: f64::from(value),
    }
}

/// An item without a position, from its parameters alone: its x/y/z carry nothing (or, on
/// payload items, fields of their own, such as a gimbal's flags), and any frame is
/// taken. `None` for the kinds that have a position.
fn item_without_position(
    kind: ItemKind,
    raw: &RawItem,
) -> Result<Option<MissionItem>, RawItemProblem> {
    let here = |kind| MissionItem::new(kind, Horizontal::Here, f32::NAN);
    match kind {
        ItemKind::ReturnToLaunch => Ok(Some(here(kind))),
        ItemKind::Payload => {
            let mut item = here(kind);
            item.command = raw.command;
            Ok(Some(item))
        }
        ItemKind::Delay | ItemKind::ConditionDelay => {
            // param1 the delay [s]; PX4 takes a negative one as none.
            if !raw.param1.is_finite() {
                return Err(invalid(1, raw.param1));
            }
            let mut item = here(kind);
            item.hold_time = raw.param1.max(0.0);
            Ok(Some(item))
        }
        ItemKind::Yaw => {
            // param1 angle [deg], param2 rate (the yaw rate limit applies), param3 direction
            // (-1 counter-clockwise, 1 clockwise; relative only), param4 1 = relative.
            if !(raw.param1.is_finite() && (0.0..=360.0).contains(&raw.param1)) {
                return Err(invalid(1, raw.param1));
            }
            let Some(relative) = flag(raw.param4) else {
                return Err(invalid(4, raw.param4));
            };
            let mut item = here(kind);
            item.relative_yaw = relative;
            item.yaw = if relative && raw.param3 < 0.0 {
                -raw.param1.to_radians()
            } else {
                raw.param1.to_radians()
            };
            Ok(Some(item))
        }
        ItemKind::ChangeSpeed => {
            // PX4's navigator: param2 > 0 is the new cruise speed whatever the speed type in
            // param1 (a multicopter has one horizontal speed); -1, -2 and 0 go back to
            // MPC_XY_CRUISE. param3 (throttle) is for fixed wings.
            let mut item = here(kind);
            item.cruise_speed = match raw.param2 {
                v if v.is_finite() && v > 0.0 => v,
                v if v.is_finite() && v >= -2.0 => f32::NAN,
                v => return Err(invalid(2, v)),
            };
            Ok(Some(item))
        }
        ItemKind::Jump => {
            // param1 the target's sequence number, param2 the repeat count (whole numbers).
            let whole = |v: f32| v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 65_535.0;
            if !whole(raw.param1) {
                return Err(invalid(1, raw.param1));
            }
            if !whole(raw.param2) {
                return Err(invalid(2, raw.param2));
            }
            let mut item = here(kind);
            item.jump_target = raw.param1 as u16;
            item.repeat = raw.param2 as u16;
            Ok(Some(item))
        }
        ItemKind::SetHome if flag(raw.param1) == Some(true) => Ok(Some(here(kind))),
        _ => Ok(None),
    }
}

fn item_from_raw(raw: &RawItem, home_amsl: Option<f32>) -> Result<MissionItem, RawItemProblem> {
    let kind = kind_of(raw.command)?;
    if let Some(item) = item_without_position(kind, raw)? {
        return Ok(item);
    }
    let reference = match raw.frame {
        MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT => Reference::Amsl,
        MAV_FRAME_GLOBAL_RELATIVE_ALT | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => Reference::Home,
        MAV_FRAME_MISSION => Reference::NoPosition,
        other => return Err(RawItemProblem::UnsupportedFrame(other)),
    };
    let no_position = raw.x == 0 && raw.y == 0;
    let needs_position = matches!(kind, ItemKind::Waypoint | ItemKind::SetHome);
    let horizontal = if no_position && !needs_position {
        Horizontal::Here
    } else if reference == Reference::NoPosition {
        return Err(RawItemProblem::UnsupportedFrame(raw.frame));
    } else if no_position {
        // A waypoint needs a position; 0°/0° is an unset one, not the Gulf of Guinea.
        return Err(RawItemProblem::InvalidParam {
            param: 5,
            value: 0.0,
        });
    } else {
        let (lat, lon) = (degrees(raw.x), degrees(raw.y));
        if !(-90.0..=90.0).contains(&lat) {
            return Err(RawItemProblem::InvalidParam {
                param: 5,
                value: lat,
            });
        }
        if !(-180.0..=180.0).contains(&lon) {
            return Err(RawItemProblem::InvalidParam {
                param: 6,
                value: lon,
            });
        }
        Horizontal::Global { lat, lon }
    };
    let altitude = if raw.z.is_nan() {
        f32::NAN
    } else if reference == Reference::Amsl {
        let home = home_amsl.ok_or(RawItemProblem::NoHomeAltitude)?;
        (f64::from(raw.z) - f64::from(home)) as f32
    } else {
        raw.z
    };
    let yaw = if raw.param4.is_nan() {
        f32::NAN
    } else {
        raw.param4.to_radians()
    };
    let mut item = MissionItem::new(kind, horizontal, altitude);
    match kind {
        ItemKind::Waypoint => {
            item.hold_time = if raw.param1.is_nan() { 0.0 } else { raw.param1 };
            item.acceptance_radius = if raw.param2 == 0.0 {
                f32::NAN
            } else {
                raw.param2
            };
            item.yaw = yaw;
        }
        ItemKind::Loiter => {
            if raw.param1.is_nan() {
                return Err(invalid(1, f32::NAN));
            }
            item.hold_time = raw.param1;
        }
        ItemKind::LoiterTurns => {
            // param1 turns, param3 radius [m] (its sign the direction): a multicopter holds
            // at the centre for as long as flying the turns at the cruise speed would take.
            if !(raw.param1.is_finite() && raw.param1 >= 0.0) {
                return Err(invalid(1, raw.param1));
            }
            if !raw.param3.is_finite() {
                return Err(invalid(3, raw.param3));
            }
            item.hold_time = loiter_turns_time(raw.param1, raw.param3.abs());
        }
        ItemKind::Takeoff | ItemKind::Land | ItemKind::LoiterUnlimited => item.yaw = yaw,
        // Done above: items without a position, and set-home at the vehicle.
        _ => {}
    }
    Ok(item)
}

/// A 0/1 flag carried in a float parameter: exactly 0 or 1, else `None`.
#[allow(
    clippy::float_cmp,
    reason = "MAVLink carries integer flags in float parameters: only the exact values are flags"
)]
fn flag(v: f32) -> Option<bool> {
    if v == 0.0 {
        Some(false)
    } else if v == 1.0 {
        Some(true)
    } else {
        None
    }
}

/// The speed a loiter-turns item's time is computed at [m/s] (MPC_XY_CRUISE's default).
const LOITER_TURNS_SPEED: f32 = 5.0;
/// The radius taken when a loiter-turns item names none [m] (NAV_LOITER_RAD's default).
const LOITER_TURNS_DEFAULT_RADIUS: f32 = 80.0;

/// The hold time of `turns` circles of `radius` [m] (0: the default radius) at
/// [`LOITER_TURNS_SPEED`] [s].
pub fn loiter_turns_time(turns: f32, radius: f32) -> f32 {
    let radius = if radius > 0.0 {
        radius
    } else {
        LOITER_TURNS_DEFAULT_RADIUS
    };
    turns * core::f32::consts::TAU * radius / LOITER_TURNS_SPEED
}

/// The camera, gimbal and other payload commands a mission may carry: stored and downloaded
/// as uploaded, not acted on (there is no payload).
pub const PAYLOAD_COMMANDS: &[u16] = &[
    202,  // DO_DIGICAM_CONFIGURE
    203,  // DO_DIGICAM_CONTROL
    204,  // DO_MOUNT_CONFIGURE
    205,  // DO_MOUNT_CONTROL
    206,  // DO_SET_CAM_TRIGG_DIST
    214,  // DO_SET_CAM_TRIGG_INTERVAL
    220,  // DO_MOUNT_CONTROL_QUAT
    530,  // SET_CAMERA_MODE
    531,  // SET_CAMERA_ZOOM
    532,  // SET_CAMERA_FOCUS
    1000, // DO_GIMBAL_MANAGER_PITCHYAW
    1001, // DO_GIMBAL_MANAGER_CONFIGURE
    2000, // IMAGE_START_CAPTURE
    2001, // IMAGE_STOP_CAPTURE
    2003, // DO_TRIGGER_CONTROL
    2500, // VIDEO_START_CAPTURE
    2501, // VIDEO_STOP_CAPTURE
];

/// `true` for a payload command ([`PAYLOAD_COMMANDS`]).
pub fn is_payload(command: u16) -> bool {
    PAYLOAD_COMMANDS.contains(&command)
}

/// [`Mission::new`]'s verdict as the item's error: a field's value problem becomes the
/// parameter that carried it.
fn mission_error(e: &MissionError, items: &[RawItem]) -> RawItemError {
    let index = e.item.unwrap_or(0);
    let param = match e.field {
        "hold_time" => Some(1),
        "acceptance_radius" => Some(2),
        "yaw" => Some(4),
        "lat" => Some(5),
        "lon" => Some(6),
        "altitude" => Some(7),
        "jump_target" => Some(1),
        "cruise_speed" => Some(2),
        _ => None,
    };
    let value_problem = matches!(
        e.problem,
        MissionProblem::NotFinite
            | MissionProblem::OutOfRange { .. }
            | MissionProblem::BadJumpTarget { .. }
    );
    let problem = match (param, e.item.and_then(|i| items.get(i))) {
        (Some(param), Some(raw)) if value_problem => RawItemProblem::InvalidParam {
            param,
            value: match param {
                1 => f64::from(raw.param1),
                2 => f64::from(raw.param2),
                4 => f64::from(raw.param4),
                5 => degrees(raw.x),
                6 => degrees(raw.y),
                _ => f64::from(raw.z),
            },
        },
        _ => RawItemProblem::Mission(e.problem),
    };
    RawItemError { index, problem }
}

/// The items a GCS downloads for a mission that came from a TOML file (no raw items kept):
/// GLOBAL_RELATIVE_ALT_INT (6) with degE7 lat/lon; local items projected from home
/// (`home_lat`, `home_lon`) with [`MapProjection`]; items without a position at lat = lon = 0
/// (return-to-launch in the MISSION frame, all parameters 0). Writes into `out`, returns
/// the count.
///
/// MISSION_ITEM_INT cannot carry everything a mission item can: a cruise speed (a separate
/// DO_CHANGE_SPEED item), a loiter's yaw, acceptance radius or the hold time of a takeoff or
/// land are not written. A NaN altitude (keep the previous one) stays NaN in `z`. Every other
/// field comes back unchanged from [`mission_from_raw`] for a mission whose items are global
/// or without a position (yaw included: the degrees written convert back to the same radians).
pub fn raw_from_mission(
    mission: &Mission,
    home_lat: f64,
    home_lon: f64,
    out: &mut [RawItem; MAX_MISSION_ITEMS],
) -> usize {
    let projection = MapProjection::new(home_lat, home_lon);
    for (slot, item) in out.iter_mut().zip(mission.items()) {
        *slot = raw_from_item(item, &projection);
    }
    mission.len()
}

fn raw_from_item(item: &MissionItem, projection: &MapProjection) -> RawItem {
    // Items without a position: MISSION frame, lat = lon = 0.
    let bare = |command: u16, param1: f32, param2: f32, param3: f32, param4: f32| RawItem {
        command,
        frame: MAV_FRAME_MISSION,
        autocontinue: 1,
        param1,
        param2,
        param3,
        param4,
        x: 0,
        y: 0,
        z: f32::NAN,
    };
    let command = match item.kind {
        ItemKind::Takeoff => MAV_CMD_NAV_TAKEOFF,
        ItemKind::Waypoint => MAV_CMD_NAV_WAYPOINT,
        ItemKind::Loiter => MAV_CMD_NAV_LOITER_TIME,
        ItemKind::LoiterUnlimited => MAV_CMD_NAV_LOITER_UNLIM,
        // A turn count the hold time stands for, at the default radius.
        ItemKind::LoiterTurns => MAV_CMD_NAV_LOITER_TURNS,
        ItemKind::Land => MAV_CMD_NAV_LAND,
        ItemKind::SetHome => MAV_CMD_DO_SET_HOME,
        ItemKind::ReturnToLaunch => {
            return RawItem {
                z: 0.0,
                ..bare(MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, 0.0)
            };
        }
        ItemKind::Delay => return bare(MAV_CMD_NAV_DELAY, item.hold_time, -1.0, -1.0, -1.0),
        ItemKind::ConditionDelay => {
            return bare(MAV_CMD_CONDITION_DELAY, item.hold_time, 0.0, 0.0, 0.0);
        }
        ItemKind::Yaw => {
            let degrees = yaw_degrees(item.yaw);
            let (angle, direction) = if item.relative_yaw && degrees < 0.0 {
                (-degrees, -1.0)
            } else {
                (degrees, 1.0)
            };
            return bare(
                MAV_CMD_CONDITION_YAW,
                angle,
                0.0,
                direction,
                f32::from(u8::from(item.relative_yaw)),
            );
        }
        ItemKind::ChangeSpeed => {
            let speed = if item.cruise_speed.is_nan() {
                -2.0
            } else {
                item.cruise_speed
            };
            return bare(MAV_CMD_DO_CHANGE_SPEED, 1.0, speed, -1.0, 0.0);
        }
        ItemKind::Jump => {
            return bare(
                MAV_CMD_DO_JUMP,
                f32::from(item.jump_target),
                f32::from(item.repeat),
                0.0,
                0.0,
            );
        }
        ItemKind::Payload => return bare(item.command, 0.0, 0.0, 0.0, 0.0),
    };
    let (x, y) = match item.horizontal {
        Horizontal::Global { lat, lon } => (deg_e7(lat), deg_e7(lon)),
        Horizontal::Local { north, east } => {
            let (lat, lon) = projection.reproject(f64::from(north), f64::from(east));
            (deg_e7(lat), deg_e7(lon))
        }
        Horizontal::Here => (0, 0),
    };
    if item.kind == ItemKind::SetHome && !item.has_position() {
        return bare(MAV_CMD_DO_SET_HOME, 1.0, 0.0, 0.0, 0.0);
    }
    let yaw = yaw_degrees(item.yaw);
    let (param1, param2, param3, param4) = match item.kind {
        ItemKind::Waypoint => (
            item.hold_time,
            if item.acceptance_radius.is_nan() {
                0.0
            } else {
                item.acceptance_radius
            },
            0.0,
            yaw,
        ),
        // LOITER_TIME: param2 heading required (0: no), param4 xtrack (0: centre).
        ItemKind::Loiter => (item.hold_time, 0.0, 0.0, 0.0),
        ItemKind::LoiterTurns => (
            item.hold_time / loiter_turns_time(1.0, 0.0),
            0.0,
            LOITER_TURNS_DEFAULT_RADIUS,
            0.0,
        ),
        ItemKind::SetHome => (0.0, 0.0, 0.0, 0.0),
        // TAKEOFF param1 pitch, LAND param1 abort altitude and param2 precision mode: 0.
        _ => (0.0, 0.0, 0.0, yaw),
    };
    RawItem {
        command,
        frame: MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        autocontinue: 1,
        param1,
        param2,
        param3,
        param4,
        x,
        y,
        z: item.altitude,
    }
}

/// Degrees of a yaw [rad] that convert back to exactly the same radians when there are such
/// degrees (always for a yaw that came from degrees), so download → upload is the identity.
#[allow(
    clippy::float_cmp,
    reason = "the search is for bit-exact round trips: near is not good enough"
)]
fn yaw_degrees(yaw: f32) -> f32 {
    if !yaw.is_finite() {
        return yaw;
    }
    let first = yaw.to_degrees();
    let mut up = first;
    let mut down = first;
    for _ in 0..16 {
        if up.to_radians() == yaw {
            return up;
        }
        if down.to_radians() == yaw {
            return down;
        }
        up = up.next_up();
        down = down.next_down();
    }
    first
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a clamp's bound, a zero, a copy, a bit-identical replay); a tolerance would hide a changed result"
    )]
    use super::*;

    const HOME_LAT: f64 = 47.397742;
    const HOME_LON: f64 = 8.545594;
    const HOME_AMSL: f32 = 488.0;

    fn raw(command: u16, frame: u8, lat: f64, lon: f64, z: f32) -> RawItem {
        RawItem {
            command,
            frame,
            autocontinue: 1,
            param4: f32::NAN,
            x: deg_e7(lat),
            y: deg_e7(lon),
            z,
            ..RawItem::default()
        }
    }

    fn takeoff() -> RawItem {
        raw(MAV_CMD_NAV_TAKEOFF, 6, 0.0, 0.0, 10.0)
    }

    fn waypoint(frame: u8, z: f32) -> RawItem {
        raw(MAV_CMD_NAV_WAYPOINT, frame, 47.398, 8.5459, z)
    }

    fn rtl() -> RawItem {
        RawItem {
            command: MAV_CMD_NAV_RETURN_TO_LAUNCH,
            frame: MAV_FRAME_MISSION,
            autocontinue: 1,
            ..RawItem::default()
        }
    }

    /// Item equality with NaN == NaN (derived `==` is false for the NaN defaults).
    fn same_item(a: &MissionItem, b: &MissionItem) -> bool {
        let f = |x: f32, y: f32| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
        let h = match (a.horizontal, b.horizontal) {
            (Horizontal::Global { lat, lon }, Horizontal::Global { lat: l2, lon: o2 }) => {
                lat.to_bits() == l2.to_bits() && lon.to_bits() == o2.to_bits()
            }
            (x, y) => x == y,
        };
        a.kind == b.kind
            && h
            && f(a.altitude, b.altitude)
            && f(a.acceptance_radius, b.acceptance_radius)
            && f(a.hold_time, b.hold_time)
            && f(a.yaw, b.yaw)
            && f(a.cruise_speed, b.cruise_speed)
            && a.relative_yaw == b.relative_yaw
            && a.jump_target == b.jump_target
            && a.repeat == b.repeat
            && a.command == b.command
    }

    fn same(a: &Mission, b: &Mission) -> bool {
        a.len() == b.len()
            && a.items()
                .iter()
                .zip(b.items())
                .all(|(x, y)| same_item(x, y))
    }

    fn err(items: &[RawItem]) -> RawItemError {
        mission_from_raw(items, Some(HOME_AMSL)).unwrap_err()
    }

    #[test]
    fn each_command_becomes_its_item() {
        let mut wp = waypoint(6, 12.0);
        wp.param1 = 3.0;
        wp.param2 = 1.5;
        wp.param4 = 90.0;
        let mut loiter = raw(MAV_CMD_NAV_LOITER_TIME, 6, 0.0, 0.0, f32::NAN);
        loiter.param1 = 5.0;
        let mut land = raw(MAV_CMD_NAV_LAND, 6, 47.3979, 8.5457, 0.0);
        land.param4 = -90.0;
        let mut t = takeoff();
        t.param4 = 180.0;
        let m = mission_from_raw(&[t, wp, loiter, land], None).unwrap();
        let items = m.items();
        assert_eq!(items[0].kind, ItemKind::Takeoff);
        assert_eq!(items[0].horizontal, Horizontal::Here);
        assert_eq!(items[0].altitude, 10.0);
        assert_eq!(items[0].yaw, core::f32::consts::PI);
        assert_eq!(items[1].kind, ItemKind::Waypoint);
        assert_eq!(
            items[1].horizontal,
            Horizontal::Global {
                lat: 47.398,
                lon: 8.5459
            }
        );
        assert_eq!(items[1].altitude, 12.0);
        assert_eq!(items[1].hold_time, 3.0);
        assert_eq!(items[1].acceptance_radius, 1.5);
        assert_eq!(items[1].yaw, core::f32::consts::FRAC_PI_2);
        assert!(items[1].cruise_speed.is_nan());
        assert_eq!(items[2].kind, ItemKind::Loiter);
        assert_eq!(items[2].horizontal, Horizontal::Here);
        assert_eq!(items[2].hold_time, 5.0);
        assert!(items[2].altitude.is_nan() && items[2].yaw.is_nan());
        assert_eq!(items[3].kind, ItemKind::Land);
        assert_eq!(
            items[3].horizontal,
            Horizontal::Global {
                lat: 47.3979,
                lon: 8.5457
            }
        );
        assert_eq!(items[3].yaw, -core::f32::consts::FRAC_PI_2);

        let m = mission_from_raw(&[takeoff(), waypoint(6, 10.0), rtl()], None).unwrap();
        let r = m.items()[2];
        assert_eq!(r.kind, ItemKind::ReturnToLaunch);
        assert_eq!(r.horizontal, Horizontal::Here);
    }

    #[test]
    fn waypoint_defaults_nan_yaw_and_zero_radius() {
        let m = mission_from_raw(&[waypoint(6, 10.0)], None).unwrap();
        let w = m.items()[0];
        assert!(w.yaw.is_nan(), "NaN param4 = face the waypoint");
        assert!(w.acceptance_radius.is_nan(), "param2 0 = NAV_ACC_RAD");
        assert_eq!(w.hold_time, 0.0);
        let mut nan_hold = waypoint(6, 10.0);
        nan_hold.param1 = f32::NAN;
        nan_hold.param2 = f32::NAN;
        let w = mission_from_raw(&[nan_hold], None).unwrap().items()[0];
        assert_eq!(w.hold_time, 0.0);
        assert!(w.acceptance_radius.is_nan());
    }

    #[test]
    fn every_accepted_frame_and_the_amsl_conversion() {
        for frame in [3, 6] {
            let m = mission_from_raw(&[waypoint(frame, 15.0)], None).unwrap();
            assert_eq!(m.items()[0].altitude, 15.0, "frame {frame}");
        }
        for frame in [0, 5] {
            let m = mission_from_raw(&[waypoint(frame, 503.5)], Some(HOME_AMSL)).unwrap();
            assert_eq!(m.items()[0].altitude, 15.5, "frame {frame}");
            let e = mission_from_raw(&[waypoint(frame, 503.5)], None).unwrap_err();
            assert_eq!(
                e,
                RawItemError {
                    index: 0,
                    problem: RawItemProblem::NoHomeAltitude
                }
            );
            assert_eq!(e.mav_mission_result(), 1);
        }
        // Non-INT frames carry degE7 too (MAVSDK's .plan upload).
        let m = mission_from_raw(&[waypoint(3, 10.0)], None).unwrap();
        assert_eq!(
            m.items()[0].horizontal,
            Horizontal::Global {
                lat: 47.398,
                lon: 8.5459
            }
        );
        // MISSION: only without a position.
        let mut here_takeoff = takeoff();
        here_takeoff.frame = MAV_FRAME_MISSION;
        let m = mission_from_raw(&[here_takeoff, waypoint(6, 10.0)], None).unwrap();
        assert_eq!(m.items()[0].altitude, 10.0);
        let e = err(&[waypoint(2, 10.0)]);
        assert_eq!(e.problem, RawItemProblem::UnsupportedFrame(2));
        assert_eq!(e.mav_mission_result(), 2);
        // A NaN altitude needs no home.
        let mut land = raw(MAV_CMD_NAV_LAND, 5, 0.0, 0.0, f32::NAN);
        land.param4 = f32::NAN;
        let m = mission_from_raw(&[takeoff(), land], None).unwrap();
        assert!(m.items()[1].altitude.is_nan());
    }

    #[test]
    fn terrain_frame_is_refused_naming_item_and_frame() {
        let e = err(&[takeoff(), waypoint(6, 10.0), waypoint(11, 10.0)]);
        assert_eq!(
            e,
            RawItemError {
                index: 2,
                problem: RawItemProblem::UnsupportedFrame(11)
            }
        );
        assert_eq!(e.mav_mission_result(), 2);
        assert!(
            e.to_string()
                .starts_with("item 2: unsupported frame 11 (GLOBAL_TERRAIN_ALT_INT)"),
            "{e}"
        );
    }

    #[test]
    fn an_unsupported_command_is_refused_with_its_index() {
        let mut servo = rtl();
        servo.command = 183;
        let e = err(&[
            takeoff(),
            waypoint(6, 10.0),
            waypoint(6, 10.0),
            servo,
            rtl(),
        ]);
        assert_eq!(e.index, 3);
        assert_eq!(e.problem, RawItemProblem::UnsupportedCommand(183));
        assert_eq!(e.mav_mission_result(), 3);
        assert!(
            e.to_string()
                .starts_with("item 3: unsupported command 183 (DO_SET_SERVO)"),
            "{e}"
        );
        let mut unknown = rtl();
        unknown.command = 31_000;
        assert!(
            err(&[unknown])
                .to_string()
                .starts_with("item 0: unsupported command 31000:")
        );
    }

    fn bare(command: u16, params: [f32; 4]) -> RawItem {
        RawItem {
            command,
            frame: MAV_FRAME_MISSION,
            autocontinue: 1,
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            x: 0,
            y: 0,
            z: f32::NAN,
        }
    }

    /// MAVSDK's mission of four waypoints at 4 m/s, the last one landing
    /// (`convert_to_int_items`): every waypoint followed by its DO_CHANGE_SPEED, then NAV_LAND.
    #[test]
    fn a_mavsdk_mission_with_speeds_becomes_speed_items_between_its_waypoints() {
        let speed = bare(MAV_CMD_DO_CHANGE_SPEED, [1.0, 4.0, -1.0, 0.0]);
        let mut items = vec![takeoff()];
        for _ in 0..4 {
            items.push(waypoint(6, 10.0));
            items.push(speed);
        }
        items.push(raw(MAV_CMD_NAV_LAND, 6, 47.398, 8.5459, 0.0));
        // A gimbal release after the landing (MAVSDK's `release_gimbal_control_v2`).
        items.push(bare(1001, [-2.0, -2.0, -1.0, -1.0]));
        let m = mission_from_raw(&items, None).unwrap();
        let kinds: Vec<ItemKind> = m.items().iter().map(|i| i.kind).collect();
        assert_eq!(kinds[2], ItemKind::ChangeSpeed);
        assert_eq!(m.items()[2].cruise_speed, 4.0);
        assert_eq!(kinds[9], ItemKind::Land);
        assert_eq!(kinds[10], ItemKind::Payload);
        assert_eq!(m.items()[10].command, 1001);
        // -1, -2 and 0 are PX4's default speed; a NaN or one below -2 names the parameter.
        for reset in [-1.0, -2.0, 0.0] {
            let m = mission_from_raw(
                &[bare(MAV_CMD_DO_CHANGE_SPEED, [1.0, reset, -1.0, 0.0])],
                None,
            )
            .unwrap();
            assert!(m.items()[0].cruise_speed.is_nan(), "{reset}");
        }
        let e = err(&[bare(MAV_CMD_DO_CHANGE_SPEED, [1.0, f32::NAN, -1.0, 0.0])]);
        assert_eq!(e.mav_mission_result(), 7, "INVALID_PARAM2");
        assert_eq!(e.to_string(), "item 0: invalid param2 = NaN");
    }

    #[test]
    fn jumps_delays_yaw_home_and_loiters_become_their_items() {
        let items = [
            takeoff(),
            waypoint(6, 10.0),
            bare(MAV_CMD_DO_JUMP, [1.0, 2.0, 0.0, 0.0]),
            bare(MAV_CMD_NAV_DELAY, [4.0, -1.0, -1.0, -1.0]),
            bare(MAV_CMD_NAV_DELAY, [-1.0, -1.0, -1.0, -1.0]),
            bare(MAV_CMD_CONDITION_DELAY, [2.5, 0.0, 0.0, 0.0]),
            bare(MAV_CMD_CONDITION_YAW, [90.0, 10.0, -1.0, 1.0]),
            bare(MAV_CMD_CONDITION_YAW, [270.0, 10.0, 1.0, 0.0]),
            bare(MAV_CMD_DO_SET_HOME, [1.0, 0.0, 0.0, 0.0]),
            raw(MAV_CMD_DO_SET_HOME, 6, 47.3979, 8.5457, 3.0),
            raw(MAV_CMD_NAV_LOITER_UNLIM, 6, 47.3979, 8.5457, 12.0),
            RawItem {
                param1: 2.0,
                param3: -10.0,
                ..raw(MAV_CMD_NAV_LOITER_TURNS, 6, 0.0, 0.0, f32::NAN)
            },
            bare(2000, [0.0, 0.0, 1.0, 0.0]),
            rtl(),
        ];
        let m = mission_from_raw(&items, None).unwrap();
        let i = m.items();
        assert_eq!(i[2].kind, ItemKind::Jump);
        assert_eq!((i[2].jump_target, i[2].repeat), (1, 2));
        assert_eq!((i[3].kind, i[3].hold_time), (ItemKind::Delay, 4.0));
        assert_eq!(i[4].hold_time, 0.0, "PX4: a negative delay is none");
        assert_eq!((i[5].kind, i[5].hold_time), (ItemKind::ConditionDelay, 2.5));
        assert_eq!(i[6].kind, ItemKind::Yaw);
        assert!(i[6].relative_yaw);
        assert_eq!(
            i[6].yaw,
            -(90f32.to_radians()),
            "relative, counter-clockwise"
        );
        assert!(!i[7].relative_yaw);
        assert_eq!(i[7].yaw, 270f32.to_radians());
        assert_eq!(i[8].kind, ItemKind::SetHome);
        assert!(!i[8].has_position(), "param1 = 1: the vehicle's position");
        assert!(i[9].has_position());
        assert_eq!(i[9].altitude, 3.0);
        assert_eq!(i[10].kind, ItemKind::LoiterUnlimited);
        assert_eq!(i[11].kind, ItemKind::LoiterTurns);
        assert!((i[11].hold_time - 2.0 * core::f32::consts::TAU * 10.0 / 5.0).abs() < 1e-3);
        assert_eq!((i[12].kind, i[12].command), (ItemKind::Payload, 2000));
        // Refusals name the parameter.
        let cases: [(RawItem, u8); 6] = [
            (bare(MAV_CMD_DO_JUMP, [1.5, 1.0, 0.0, 0.0]), 6),
            (bare(MAV_CMD_DO_JUMP, [0.0, -1.0, 0.0, 0.0]), 7),
            (bare(MAV_CMD_NAV_DELAY, [f32::NAN, 0.0, 0.0, 0.0]), 6),
            (bare(MAV_CMD_CONDITION_YAW, [400.0, 0.0, 0.0, 0.0]), 6),
            (bare(MAV_CMD_CONDITION_YAW, [10.0, 0.0, 0.0, 2.0]), 9),
            (
                RawItem {
                    param1: -1.0,
                    ..raw(MAV_CMD_NAV_LOITER_TURNS, 6, 0.0, 0.0, f32::NAN)
                },
                6,
            ),
        ];
        for (item, result) in cases {
            assert_eq!(err(&[item]).mav_mission_result(), result, "{item:?}");
        }
        // A jump to itself, or past the end.
        let e = err(&[takeoff(), bare(MAV_CMD_DO_JUMP, [1.0, 1.0, 0.0, 0.0])]);
        assert_eq!(
            e.problem,
            RawItemProblem::InvalidParam {
                param: 1,
                value: 1.0
            }
        );
        assert_eq!(e.index, 1);
        let e = err(&[takeoff(), bare(MAV_CMD_DO_JUMP, [5.0, 1.0, 0.0, 0.0])]);
        assert_eq!(e.index, 1);
        // A set-home at a position needs one.
        let e = err(&[bare(MAV_CMD_DO_SET_HOME, [0.0, 0.0, 0.0, 0.0])]);
        assert_eq!(e.mav_mission_result(), 2, "MISSION frame, no position");
    }

    #[test]
    fn land_not_last_keeps_its_index() {
        let land = raw(MAV_CMD_NAV_LAND, 6, 0.0, 0.0, 0.0);
        let e = err(&[takeoff(), land, waypoint(6, 10.0)]);
        assert_eq!(
            e,
            RawItemError {
                index: 1,
                problem: RawItemProblem::Mission(MissionProblem::LandNotLast)
            }
        );
        assert_eq!(e.mav_mission_result(), 1);
        assert_eq!(
            e.to_string(),
            "item 1: a land or return item must be the last navigation item (only speed, jump, home and payload items may follow it)"
        );
        let e = err(&[waypoint(6, 10.0), takeoff()]);
        assert_eq!(e.index, 1);
        assert_eq!(
            e.problem,
            RawItemProblem::Mission(MissionProblem::TakeoffNotFirst)
        );
    }

    #[test]
    fn bad_values_name_their_parameter() {
        let mut far = waypoint(6, 10.0);
        far.x = 950_000_000;
        let e = err(&[far]);
        assert_eq!(
            e.problem,
            RawItemProblem::InvalidParam {
                param: 5,
                value: 95.0
            }
        );
        assert_eq!(e.mav_mission_result(), 10);
        let mut far = waypoint(6, 10.0);
        far.y = -1_850_000_000;
        assert_eq!(err(&[far]).mav_mission_result(), 11);
        let mut null_island = waypoint(6, 10.0);
        (null_island.x, null_island.y) = (0, 0);
        assert_eq!(err(&[null_island]).mav_mission_result(), 10);
        let mut high = waypoint(6, 20_000.0);
        high.z = 20_000.0;
        let e = err(&[takeoff(), high]);
        assert_eq!(
            e,
            RawItemError {
                index: 1,
                problem: RawItemProblem::InvalidParam {
                    param: 7,
                    value: 20_000.0
                }
            }
        );
        assert_eq!(e.mav_mission_result(), 12);
        let mut amsl_low = waypoint(5, -600.0);
        amsl_low.z = -600.0;
        assert_eq!(err(&[amsl_low]).mav_mission_result(), 12);
        let mut hold = waypoint(6, 10.0);
        hold.param1 = -1.0;
        assert_eq!(err(&[hold]).mav_mission_result(), 6);
        let mut radius = waypoint(6, 10.0);
        radius.param2 = -2.0;
        assert_eq!(err(&[radius]).mav_mission_result(), 7);
        let mut yaw = waypoint(6, 10.0);
        yaw.param4 = f32::INFINITY;
        assert_eq!(err(&[yaw]).mav_mission_result(), 9);
        let loiter = raw(MAV_CMD_NAV_LOITER_TIME, 6, 0.0, 0.0, 10.0);
        let mut loiter = loiter;
        loiter.param1 = f32::NAN;
        assert_eq!(err(&[loiter]).mav_mission_result(), 6);
        let mut no_alt = takeoff();
        no_alt.z = f32::NAN;
        assert_eq!(
            err(&[no_alt]).problem,
            RawItemProblem::Mission(MissionProblem::MissingAltitude)
        );
    }

    #[test]
    fn too_many_and_no_items() {
        let items = [waypoint(6, 10.0); MAX_MISSION_ITEMS + 1];
        let e = err(&items);
        assert_eq!(e.index, MAX_MISSION_ITEMS);
        assert_eq!(e.mav_mission_result(), 4);
        assert!(mission_from_raw(&items[..MAX_MISSION_ITEMS], None).is_ok());
        let e = err(&[]);
        assert_eq!(e.problem, RawItemProblem::Mission(MissionProblem::Empty));
        assert_eq!(e.mav_mission_result(), 1);
    }

    #[test]
    fn download_of_a_toml_mission() {
        let mut wp = MissionItem::new(
            ItemKind::Waypoint,
            Horizontal::Local {
                north: 30.0,
                east: -20.0,
            },
            12.0,
        );
        wp.hold_time = 2.0;
        wp.acceptance_radius = 1.0;
        wp.yaw = 0.5;
        let m = Mission::new(&[
            MissionItem::new(ItemKind::Takeoff, Horizontal::Here, 10.0),
            wp,
            MissionItem::new(ItemKind::ReturnToLaunch, Horizontal::Here, f32::NAN),
        ])
        .unwrap();
        let mut out = [RawItem::default(); MAX_MISSION_ITEMS];
        assert_eq!(raw_from_mission(&m, HOME_LAT, HOME_LON, &mut out), 3);
        assert_eq!(out[0].command, MAV_CMD_NAV_TAKEOFF);
        assert_eq!(out[0].frame, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!((out[0].x, out[0].y, out[0].z), (0, 0, 10.0));
        let (lat, lon) = MapProjection::new(HOME_LAT, HOME_LON).reproject(30.0, -20.0);
        assert_eq!(out[1].command, MAV_CMD_NAV_WAYPOINT);
        assert_eq!((out[1].x, out[1].y), (deg_e7(lat), deg_e7(lon)));
        assert!((degrees(out[1].x) - 47.398012).abs() < 1e-5, "{lat}");
        assert_eq!((out[1].param1, out[1].param2, out[1].z), (2.0, 1.0, 12.0));
        assert_eq!(out[1].param4.to_radians(), 0.5);
        assert_eq!(out[1].autocontinue, 1);
        assert_eq!(out[2], rtl());
        // Local items come back global, within a centimetre.
        let back = mission_from_raw(&out[..3], None).unwrap();
        let Horizontal::Global { lat: l2, lon: o2 } = back.items()[1].horizontal else {
            panic!("global");
        };
        let (n, e) = MapProjection::new(HOME_LAT, HOME_LON).project(l2, o2);
        assert!(
            (n - 30.0).abs() < 0.02 && (e + 20.0).abs() < 0.02,
            "{n} {e}"
        );
    }

    /// xorshift64*: a deterministic generator for the property tests.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
        fn chance(&mut self, percent: u64) -> bool {
            self.below(100) < percent
        }
        /// A value in [lo, lo + steps·step].
        fn grid(&mut self, lo: f32, step: f32, steps: u64) -> f32 {
            lo + step * self.below(steps + 1) as f32
        }
    }

    /// A random valid mission of global and position-less items, with only the fields a
    /// MISSION_ITEM_INT carries, on the degE7 and degree grids uploads produce.
    fn random_mission(rng: &mut Rng) -> Mission {
        let count = 1 + rng.below(MAX_MISSION_ITEMS as u64) as usize;
        let mut items = Vec::with_capacity(count);
        for i in 0..count {
            let first = i == 0;
            let last = i + 1 == count;
            let kind = if first && rng.chance(60) {
                ItemKind::Takeoff
            } else if last && rng.chance(50) {
                if rng.chance(50) {
                    ItemKind::Land
                } else {
                    ItemKind::ReturnToLaunch
                }
            } else if rng.chance(60) {
                ItemKind::Waypoint
            } else if rng.chance(30) {
                ItemKind::Loiter
            } else {
                // Every other kind but loiter-turns (its hold time goes through a turn count,
                // which need not give the same float back).
                [
                    ItemKind::LoiterUnlimited,
                    ItemKind::Delay,
                    ItemKind::ConditionDelay,
                    ItemKind::Yaw,
                    ItemKind::ChangeSpeed,
                    ItemKind::Jump,
                    ItemKind::SetHome,
                    ItemKind::Payload,
                ][rng.below(8) as usize]
            };
            // A jump needs another item to go to.
            let kind = if kind == ItemKind::Jump && count < 2 {
                ItemKind::Waypoint
            } else {
                kind
            };
            let global = Horizontal::Global {
                lat: degrees((rng.below(1_700_000_000) as i64 - 850_000_000 + 1) as i32),
                lon: degrees((rng.below(3_500_000_000) as i64 - 1_750_000_000 + 1) as i32),
            };
            let bare = !kind.is_navigation() && kind != ItemKind::SetHome || kind.holds_here();
            let horizontal = match kind {
                ItemKind::Waypoint => global,
                ItemKind::ReturnToLaunch => Horizontal::Here,
                _ if bare || rng.chance(50) => Horizontal::Here,
                _ => global,
            };
            let altitude = match kind {
                ItemKind::ReturnToLaunch => f32::NAN,
                _ if bare => f32::NAN,
                ItemKind::SetHome if horizontal == Horizontal::Here => f32::NAN,
                ItemKind::Takeoff => rng.grid(0.5, 0.25, 400),
                _ if rng.chance(20) => f32::NAN,
                _ => rng.grid(-50.0, 0.1, 2000),
            };
            let mut item = MissionItem::new(kind, horizontal, altitude);
            let yaw = if rng.chance(40) {
                f32::NAN
            } else {
                rng.grid(-180.0, 0.1, 3600).to_radians()
            };
            match kind {
                ItemKind::Waypoint => {
                    item.yaw = yaw;
                    item.hold_time = if rng.chance(50) {
                        0.0
                    } else {
                        rng.grid(0.0, 0.5, 100)
                    };
                    if rng.chance(50) {
                        item.acceptance_radius = rng.grid(0.1, 0.1, 500);
                    }
                }
                ItemKind::Loiter | ItemKind::Delay | ItemKind::ConditionDelay => {
                    item.hold_time = rng.grid(0.0, 0.25, 400);
                }
                ItemKind::Takeoff | ItemKind::Land | ItemKind::LoiterUnlimited => item.yaw = yaw,
                ItemKind::Yaw => {
                    item.relative_yaw = rng.chance(50);
                    item.yaw = if item.relative_yaw {
                        rng.grid(-360.0, 0.5, 1440).to_radians()
                    } else {
                        rng.grid(0.0, 0.5, 720).to_radians()
                    };
                }
                ItemKind::ChangeSpeed => {
                    if rng.chance(80) {
                        item.cruise_speed = rng.grid(0.5, 0.5, 40);
                    }
                }
                ItemKind::Jump => {
                    let others = (0..count).filter(|j| *j != i).count();
                    let k = rng.below(others as u64) as usize;
                    item.jump_target = (0..count).filter(|j| *j != i).nth(k).unwrap() as u16;
                    item.repeat = rng.below(5) as u16;
                }
                ItemKind::Payload => {
                    item.command =
                        PAYLOAD_COMMANDS[rng.below(PAYLOAD_COMMANDS.len() as u64) as usize];
                }
                ItemKind::ReturnToLaunch | ItemKind::SetHome | ItemKind::LoiterTurns => {}
            }
            items.push(item);
        }
        Mission::new(&items).unwrap()
    }

    #[test]
    fn upload_of_a_download_is_the_same_mission() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut out = [RawItem::default(); MAX_MISSION_ITEMS];
        for case in 0..400 {
            let m = random_mission(&mut rng);
            let n = raw_from_mission(&m, HOME_LAT, HOME_LON, &mut out);
            assert_eq!(n, m.len());
            let back = mission_from_raw(&out[..n], Some(HOME_AMSL)).unwrap();
            assert!(same(&back, &m), "case {case}: {m:?}\n→ {back:?}");
            // And the download of the upload is the same items.
            let mut again = [RawItem::default(); MAX_MISSION_ITEMS];
            raw_from_mission(&back, HOME_LAT, HOME_LON, &mut again);
            for (a, b) in out[..n].iter().zip(&again[..n]) {
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "case {case}");
            }
        }
    }

    #[test]
    fn yaw_degrees_invert_the_conversion() {
        for tenth in -3600..=3600 {
            let deg = tenth as f32 * 0.1;
            let rad = deg.to_radians();
            assert_eq!(yaw_degrees(rad).to_radians(), rad, "{deg}");
        }
        assert!(yaw_degrees(f32::NAN).is_nan());
    }

    #[test]
    fn raw_items_serialise() {
        let item = waypoint(6, 10.0);
        let mut buffer = [0u8; 64];
        let bytes = postcard::to_slice(&item, &mut buffer).unwrap();
        let back: RawItem = postcard::from_bytes(bytes).unwrap();
        assert_eq!(format!("{back:?}"), format!("{item:?}"));
    }
}
