//! Mission mode: mission items and their validation, the navigator that flies them, the
//! setpoint triplet it publishes, land detection, and the conversion from and to MAVLink
//! mission items.

pub mod fence_items;
pub mod geofence;
pub mod land_detector;
pub mod mavlink_items;
#[allow(
    clippy::module_inception,
    reason = "`mission::mission` mirrors PX4's navigator/mission.cpp"
)]
pub mod mission;
pub mod navigator;
pub mod offboard;
pub mod rtl;
pub mod setpoint;

pub use land_detector::{LandDetected, LandDetector, LandDetectorInput, LandDetectorParams};
pub use mavlink_items::{
    MAV_CMD_NAV_LAND, MAV_CMD_NAV_LOITER_TIME, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_FRAME_MISSION, PAYLOAD_COMMANDS, RawItem, RawItemError,
    RawItemProblem, is_payload, mission_from_raw, raw_from_mission,
};
pub use mission::{
    Horizontal, ItemKind, MAX_MISSION_ITEMS, Mission, MissionError, MissionItem, MissionProblem,
};
pub use navigator::{
    HomeRequest, MissionProgress, NONE_REACHED, Navigator, NavigatorInput, NavigatorParams,
};
pub use offboard::{
    OffboardControl, OffboardLimits, OffboardLossAction, OffboardParams, OffboardRefusal,
    OffboardSetpoint, OffboardSignal,
};
pub use rtl::{ReturnInput, ReturnParams, ReturnPhase, ReturnToLaunch};
pub use setpoint::{PositionSetpoint, PositionSetpointTriplet, SetpointKind};
