//! State estimation from the simulated (or real) sensors: attitude by a complementary filter,
//! position and velocity by a Kalman filter with innovation gating, and the filtered angular
//! velocity the rate loop needs.

pub mod attitude_estimator;
pub mod estimator;
pub mod position_kf;

pub use attitude_estimator::{AttitudeEstimator, AttitudeEstimatorParams};
pub use estimator::{
    AngularVelocity, AttitudeEstimate, Estimator, EstimatorCounters, EstimatorInput,
    EstimatorOutput, EstimatorParams, GlobalPosition, LocalPosition,
};
pub use position_kf::{Fusion, PositionFilter, PositionFilterParams};
