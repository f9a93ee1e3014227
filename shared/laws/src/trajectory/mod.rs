//! Mission-mode trajectory generation: the pieces of PX4's jerk-limited planner
//! (`FlightTaskAuto` with `PositionSmoothing`/`VelocitySmoothing`, px4-reference.md §2.5) as
//! pure laws. Not yet wired into the position stage (issue 12).

pub mod position_smoothing;
pub mod traj_math;
pub mod velocity_smoothing;

pub use position_smoothing::{
    PositionSmoothing, PositionSmoothingParams, PositionSmoothingSetpoints, emergency_braking,
};
pub use traj_math::{
    VehicleDynamicLimits, max_speed_from_distance, max_speed_in_waypoint,
    start_xy_speed_from_waypoints, xy_speed_from_waypoints,
};
pub use velocity_smoothing::{AxisState, VelocitySmoothing, time_synchronization};
