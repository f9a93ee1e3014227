//! Mission items (the MAVLink mission commands a multicopter mission flies, with PX4's
//! navigator semantics: takeoff, waypoint, the loiters, land, return; the delays and the yaw
//! condition; and the "do" items that act at once: speed change, jump, set home, and the payload
//! items stored but not acted on) and their validation. Positions are either global (lat/lon in
//! degrees, like `MAV_FRAME_GLOBAL_RELATIVE_ALT`) or local NED offsets from home; altitudes are
//! metres above home.

use core::fmt;

use serde::{Deserialize, Deserializer, Serialize};

/// Largest number of items a mission may hold.
pub const MAX_MISSION_ITEMS: usize = 128;

crate::named_enum! {
    /// What a mission item asks the vehicle to do (its name is a mission file's `type`).
    #[derive(Debug, Serialize, Deserialize)]
    pub enum ItemKind: "mission item kind" as u8 {
        /// Climb vertically to the item altitude (MAV_CMD_NAV_TAKEOFF).
        Takeoff = 0 => "takeoff",
        /// Fly to a position, optionally holding there (MAV_CMD_NAV_WAYPOINT, param1 = hold).
        Waypoint = 1 => "waypoint",
        /// Fly to a position (or stay) and hold for a time (MAV_CMD_NAV_LOITER_TIME).
        Loiter = 2 => "loiter",
        /// Descend and land (MAV_CMD_NAV_LAND); the mission ends landed and disarmed.
        Land = 3 => "land",
        /// Return to launch (MAV_CMD_NAV_RETURN_TO_LAUNCH): the mission ends in the return mode,
        /// landed at home and disarmed.
        ReturnToLaunch = 4 => "return",
        /// Fly to a position (or stay) and hold until the operator moves the mission on
        /// (MAV_CMD_NAV_LOITER_UNLIM): never reached.
        LoiterUnlimited = 5 => "loiter_unlimited",
        /// Fly to a position (or stay) and hold there for the time `turns` circles of the
        /// radius would take (MAV_CMD_NAV_LOITER_TURNS; a multicopter holds, it does not circle).
        LoiterTurns = 6 => "loiter_turns",
        /// Hold where the vehicle is for `hold_time` (MAV_CMD_NAV_DELAY).
        Delay = 7 => "delay",
        /// Hold where the vehicle is for `hold_time` before the next item
        /// (MAV_CMD_CONDITION_DELAY).
        ConditionDelay = 8 => "condition_delay",
        /// Turn to a heading where the vehicle is, and go on once it points within MIS_YAW_ERR
        /// (MAV_CMD_CONDITION_YAW).
        Yaw = 9 => "yaw",
        /// Change the cruise speed of the legs that follow (MAV_CMD_DO_CHANGE_SPEED); done at
        /// once.
        ChangeSpeed = 10 => "speed",
        /// Jump to item `jump_target`, `repeat` times (MAV_CMD_DO_JUMP); done at once.
        Jump = 11 => "jump",
        /// Move home (MAV_CMD_DO_SET_HOME): to the vehicle's position, or to the item's;
        /// done at once.
        SetHome = 12 => "set_home",
        /// A camera, gimbal or other payload item (its MAV_CMD in `command`): stored and
        /// downloaded as uploaded, not acted on (there is no payload); done at once.
        Payload = 13 => "payload",
    }
}

impl ItemKind {
    /// `true` for the items the vehicle flies to or holds at (PX4's navigation items); the
    /// others are done the moment they become current.
    pub fn is_navigation(self) -> bool {
        !matches!(
            self,
            ItemKind::ChangeSpeed | ItemKind::Jump | ItemKind::SetHome | ItemKind::Payload
        )
    }

    /// `true` for the items that hold where the previous one ended, whatever position they
    /// carry.
    pub fn holds_here(self) -> bool {
        matches!(
            self,
            ItemKind::Delay | ItemKind::ConditionDelay | ItemKind::Yaw
        )
    }
}

/// Horizontal position of an item.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Horizontal {
    /// Latitude and longitude [deg].
    Global {
        /// Latitude [deg].
        lat: f64,
        /// Longitude [deg].
        lon: f64,
    },
    /// North and east of home [m].
    Local {
        /// North [m].
        north: f32,
        /// East [m].
        east: f32,
    },
    /// No position: takeoff where the vehicle is, loiter or land where the previous item ended.
    Here,
}

/// One mission item. NaN in an optional field means "use the default".
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionItem {
    /// What to do.
    pub kind: ItemKind,
    /// Where, horizontally.
    pub horizontal: Horizontal,
    /// Altitude above home [m]; NaN keeps the previous item's altitude (land: descend to ground).
    pub altitude: f32,
    /// Acceptance radius [m] (MAVLink param2); NaN = NAV_ACC_RAD.
    pub acceptance_radius: f32,
    /// Time to hold once reached [s] (MAVLink param1); 0 = none.
    pub hold_time: f32,
    /// Heading to hold [rad], 0 = north; NaN = face the waypoint (bearing, paper Eq. 7).
    pub yaw: f32,
    /// Horizontal cruise speed towards this item [m/s]; NaN = the mission's speed (the last
    /// speed change's, else MPC_XY_CRUISE). On a speed change: the new speed; NaN = back to
    /// MPC_XY_CRUISE.
    pub cruise_speed: f32,
    /// A yaw item's `yaw` is relative to the heading when the item starts (CONDITION_YAW
    /// param4 = 1), not a heading.
    pub relative_yaw: bool,
    /// A jump's target: the 0-based index of the item to jump to.
    pub jump_target: u16,
    /// A jump's repeat count: how many times the jump is taken before the mission goes on.
    pub repeat: u16,
    /// A payload item's MAV_CMD (0 for every other item).
    pub command: u16,
}

impl MissionItem {
    /// An item of `kind` at `horizontal`/`altitude` with every option at its default.
    pub const fn new(kind: ItemKind, horizontal: Horizontal, altitude: f32) -> Self {
        Self {
            kind,
            horizontal,
            altitude,
            acceptance_radius: f32::NAN,
            hold_time: 0.0,
            yaw: f32::NAN,
            cruise_speed: f32::NAN,
            relative_yaw: false,
            jump_target: 0,
            repeat: 0,
            command: 0,
        }
    }

    /// `true` if the item names its own horizontal position.
    pub fn has_position(&self) -> bool {
        !matches!(self.horizontal, Horizontal::Here)
    }
}

/// Why a mission is rejected: which item, which field, what is wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionError {
    /// Zero-based item index (`None` for the mission as a whole).
    pub item: Option<usize>,
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: MissionProblem,
}

/// The kinds of mission defects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MissionProblem {
    /// The mission has no items.
    Empty,
    /// More than [`MAX_MISSION_ITEMS`] items.
    TooManyItems(usize),
    /// A value is NaN or infinite where a number is required.
    NotFinite,
    /// A value lies outside its allowed range.
    OutOfRange {
        /// The value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A land or return-to-launch item followed by another navigation item.
    LandNotLast,
    /// A jump to itself or past the last item.
    BadJumpTarget {
        /// The 0-based target.
        target: u16,
    },
    /// A takeoff item that is not the first item.
    TakeoffNotFirst,
    /// A waypoint without a position.
    MissingPosition,
    /// A takeoff without an altitude.
    MissingAltitude,
    /// A wire byte that names no value (a mission from the bus is decoded strictly).
    UnknownByte(crate::named::UnknownByte),
}

impl fmt::Display for MissionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.item {
            Some(i) => write!(f, "item {} field `{}`: ", i + 1, self.field)?,
            None => write!(f, "mission field `{}`: ", self.field)?,
        }
        write!(f, "{}", self.problem)
    }
}

impl fmt::Display for MissionProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MissionProblem::Empty => write!(f, "the mission has no items"),
            MissionProblem::TooManyItems(n) => {
                write!(f, "{n} items, at most {MAX_MISSION_ITEMS} are supported")
            }
            MissionProblem::NotFinite => write!(f, "must be a finite number"),
            MissionProblem::OutOfRange { value, min, max } => {
                write!(f, "{value} is outside [{min}, {max}]")
            }
            MissionProblem::LandNotLast => {
                write!(
                    f,
                    "a land or return item must be the last navigation item (only speed, jump, home and payload items may follow it)"
                )
            }
            MissionProblem::BadJumpTarget { target } => {
                write!(
                    f,
                    "jumps to item {} (0-based {target}), which is itself or not in the mission",
                    u32::from(target) + 1
                )
            }
            MissionProblem::TakeoffNotFirst => write!(f, "a takeoff item must be the first item"),
            MissionProblem::MissingPosition => {
                write!(f, "a waypoint needs a position (lat/lon or north/east)")
            }
            MissionProblem::MissingAltitude => write!(f, "a takeoff needs an altitude"),
            MissionProblem::UnknownByte(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MissionError {}

/// A validated, fixed-capacity list of mission items.
///
/// Serialised as all [`MAX_MISSION_ITEMS`] slots and the count; deserialisation validates
/// the count and the items as [`Mission::new`] does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mission {
    #[serde(with = "crate::serde_array")]
    items: [MissionItem; MAX_MISSION_ITEMS],
    count: usize,
}

impl<'de> Deserialize<'de> for Mission {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        /// [`Mission`] as serialised, not yet validated.
        #[derive(Deserialize)]
        #[serde(rename = "Mission")]
        struct Unvalidated {
            #[serde(with = "crate::serde_array")]
            items: [MissionItem; MAX_MISSION_ITEMS],
            count: usize,
        }
        let Unvalidated { items, count } = Unvalidated::deserialize(deserializer)?;
        let problem = match count {
            0 => Some(MissionProblem::Empty),
            n if n > MAX_MISSION_ITEMS => Some(MissionProblem::TooManyItems(n)),
            _ => None,
        };
        if let Some(problem) = problem {
            return Err(serde::de::Error::custom(MissionError {
                item: None,
                field: "item",
                problem,
            }));
        }
        for (i, item) in items[..count].iter().enumerate() {
            validate_item(i, item, &items[..count]).map_err(serde::de::Error::custom)?;
        }
        Ok(Self { items, count })
    }
}

const PLACEHOLDER: MissionItem = MissionItem::new(ItemKind::Waypoint, Horizontal::Here, f32::NAN);

impl Mission {
    /// Validates `items` (see [`MissionError`]) and builds the mission.
    pub fn new(items: &[MissionItem]) -> Result<Self, MissionError> {
        if items.is_empty() {
            return Err(MissionError {
                item: None,
                field: "item",
                problem: MissionProblem::Empty,
            });
        }
        if items.len() > MAX_MISSION_ITEMS {
            return Err(MissionError {
                item: None,
                field: "item",
                problem: MissionProblem::TooManyItems(items.len()),
            });
        }
        for (i, item) in items.iter().enumerate() {
            validate_item(i, item, items)?;
        }
        let mut all = [PLACEHOLDER; MAX_MISSION_ITEMS];
        all[..items.len()].copy_from_slice(items);
        Ok(Self {
            items: all,
            count: items.len(),
        })
    }

    /// The items.
    pub fn items(&self) -> &[MissionItem] {
        &self.items[..self.count]
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Always `false`: a valid mission has at least one item.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

fn range(
    item: usize,
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), MissionError> {
    if !value.is_finite() {
        return Err(MissionError {
            item: Some(item),
            field,
            problem: MissionProblem::NotFinite,
        });
    }
    if value < min || value > max {
        return Err(MissionError {
            item: Some(item),
            field,
            problem: MissionProblem::OutOfRange { value, min, max },
        });
    }
    Ok(())
}

fn optional(
    item: usize,
    field: &'static str,
    value: f32,
    min: f64,
    max: f64,
) -> Result<(), MissionError> {
    if value.is_nan() {
        Ok(())
    } else {
        range(item, field, f64::from(value), min, max)
    }
}

fn validate_item(i: usize, item: &MissionItem, items: &[MissionItem]) -> Result<(), MissionError> {
    let err = |field, problem| {
        Err(MissionError {
            item: Some(i),
            field,
            problem,
        })
    };
    match item.horizontal {
        Horizontal::Global { lat, lon } => {
            range(i, "lat", lat, -90.0, 90.0)?;
            range(i, "lon", lon, -180.0, 180.0)?;
        }
        Horizontal::Local { north, east } => {
            range(i, "north", f64::from(north), -1.0e5, 1.0e5)?;
            range(i, "east", f64::from(east), -1.0e5, 1.0e5)?;
        }
        Horizontal::Here => {
            if item.kind == ItemKind::Waypoint {
                return err("position", MissionProblem::MissingPosition);
            }
        }
    }
    if item.kind == ItemKind::Jump
        && (usize::from(item.jump_target) >= items.len() || usize::from(item.jump_target) == i)
    {
        return err(
            "jump_target",
            MissionProblem::BadJumpTarget {
                target: item.jump_target,
            },
        );
    }
    if item.kind == ItemKind::Takeoff && item.altitude.is_nan() {
        return err("altitude", MissionProblem::MissingAltitude);
    }
    optional(i, "altitude", item.altitude, -1000.0, 10_000.0)?;
    optional(i, "acceptance_radius", item.acceptance_radius, 0.01, 1000.0)?;
    range(i, "hold_time", f64::from(item.hold_time), 0.0, 86_400.0)?;
    optional(
        i,
        "yaw",
        item.yaw,
        -4.0 * core::f64::consts::PI,
        4.0 * core::f64::consts::PI,
    )?;
    if item.kind == ItemKind::ChangeSpeed {
        // The trajectory caps it at MPC_XY_VEL_MAX, as PX4's does.
        optional(i, "cruise_speed", item.cruise_speed, 0.1, 1000.0)?;
    } else {
        optional(i, "cruise_speed", item.cruise_speed, 0.1, 30.0)?;
    }
    if matches!(item.kind, ItemKind::Land | ItemKind::ReturnToLaunch)
        && items[i + 1..]
            .iter()
            .any(|later| later.kind.is_navigation())
    {
        return err("type", MissionProblem::LandNotLast);
    }
    if item.kind == ItemKind::Takeoff && i != 0 {
        return err("type", MissionProblem::TakeoffNotFirst);
    }
    Ok(())
}
