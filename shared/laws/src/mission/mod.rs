//! Mission mode: mission items and their validation, the navigator that flies them, the
//! setpoint triplet it publishes, and land detection.

pub mod land_detector;
#[allow(clippy::module_inception)] // `mission::mission` mirrors PX4's navigator/mission.cpp
pub mod mission;
pub mod navigator;
pub mod rtl;
pub mod setpoint;

pub use land_detector::{LandDetected, LandDetector, LandDetectorInput, LandDetectorParams};
pub use mission::{
    Horizontal, ItemKind, MAX_MISSION_ITEMS, Mission, MissionError, MissionItem, MissionProblem,
};
pub use navigator::{MissionProgress, Navigator, NavigatorInput, NavigatorParams};
pub use rtl::{ReturnInput, ReturnParams, ReturnPhase, ReturnToLaunch};
pub use setpoint::{PositionSetpoint, PositionSetpointTriplet, SetpointKind};
