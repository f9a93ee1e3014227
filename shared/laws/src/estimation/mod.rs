//! State estimation from the simulated (or real) sensors: attitude by a complementary filter
//! and position and velocity by a Kalman filter with innovation gating, or everything by an
//! error-state EKF; and the filtered angular velocity the rate loop needs.

pub mod accuracy;
pub mod attitude_estimator;
pub mod compass_check;
pub mod ekf;
pub mod estimator;
pub mod imu_voting;
pub mod position_kf;
pub mod sensor_health;
pub mod status;

pub use attitude_estimator::{AttitudeEstimator, AttitudeEstimatorParams};
pub use estimator::{
    AngularVelocity, AttitudeEstimate, Estimator, EstimatorCounters, EstimatorFilter,
    EstimatorInput, EstimatorOutput, EstimatorParams, GlobalPosition, LocalPosition,
};
pub use position_kf::{Fusion, PositionFilter, PositionFilterParams};
