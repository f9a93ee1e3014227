//! The simulated vehicle: airframe presets, rigid-body plant, sensors and the seeded RNG.

pub mod plant;
pub mod rng;
pub mod sensors;
pub mod vehicle;

pub use plant::{MotorInput, Plant, PlantTruth, RigidBodyState};
pub use rng::Rng;
pub use sensors::{
    BaroSample, GpsSample, ImuSample, MagSample, SensorParams, SensorReadings, Sensors, SensorsDue,
};
pub use vehicle::{MAX_ROTORS, MotorModel, RotorModel, VehicleModel};
