//! The seed paper's control cascade with PX4 semantics: position control (§1 of
//! px4-reference.md), attitude control (§3), rate control (§4), control allocation and output
//! mapping (§5), plus the small filters and state machines the PX4 wrappers use.

pub mod allocation;
pub mod attitude_control;
pub mod control_math;
pub mod filters;
pub mod hover_thrust_estimator;
pub mod output_mapping;
pub mod position_control;
pub mod rate_control;
pub mod takeoff;
