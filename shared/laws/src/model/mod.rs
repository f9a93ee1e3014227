//! The simulated vehicle: airframe presets, rigid-body plant, sensors and the seeded RNG.

pub mod plant;
pub mod rng;
pub mod sensor_faults;
pub mod sensors;
pub mod vehicle;

pub use plant::{MotorInput, Plant, PlantTruth, RigidBodyState};
pub use rng::Rng;
pub use sensors::{
    BaroSample, GPS_LAG_QUEUE, GpsSample, ImuSample, ImuSet, MAX_IMUS, MagSample, SensorParams,
    SensorReadings, Sensors, SensorsDue,
};
pub use vehicle::{MAX_ROTORS, MotorModel, RotorModel, VehicleModel};
