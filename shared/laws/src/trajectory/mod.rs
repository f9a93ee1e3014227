//! Mission-mode trajectory generation as pure laws: the mission flight task the position
//! stage runs ([`mission_task`], PX4 `FlightTaskAuto`), today's PX4 jerk-limited planner
//! (`PositionSmoothing`/`VelocitySmoothing`, px4-reference.md §2.5) it flies with `[position]
//! trajectory = "px4"`, and the legacy v1.6.5/v1.7 pieces ([`legacy`]), the carrot and slew
//! of which it flies with `"v1.6.5"`.

pub mod legacy;
pub mod mission_task;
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
