//! rtflight's logged topics under PX4's topic and field names (PX4 `msg/*.msg`), so PX4
//! users' PlotJuggler layouts and Flight Review read them: one [`Topic`] per logged uORB
//! topic, its ULog format, and the encoder of its sample. `timestamp` and
//! `timestamp_sample` are the sample's sensor time [µs] (the step time in lockstep), so a
//! lockstep log and a `sim` log of the same flight are the same bytes.

use crate::writer::Payload;
use crate::{Field, Type, format_size};
use rtflight_laws::control::allocation::{ActuatorSaturation, AllocatorStatus};
use rtflight_laws::control::control_math::AttitudeSetpoint;
use rtflight_laws::estimation::estimator::{
    AngularVelocity, AttitudeEstimate, GlobalPosition, LocalPosition,
};
use rtflight_laws::estimation::sensor_health::Unhealthy;
use rtflight_laws::estimation::status::{EstimatorStatus, STATE_COUNT, VARIANCE_COUNT};
use rtflight_laws::mission::setpoint::{PositionSetpoint, PositionSetpointTriplet};
use rtflight_laws::model::sensors::{BaroSample, GpsSample, ImuSet, MagSample};
use rtflight_laws::sim::TopicStore;
use rtflight_laws::stages::{
    ActuatorOutputs, FlightMode, GroundTruth, MotorCommands, Sample, TorqueThrustSetpoint,
    VehicleStatus,
};

const fn s(ty: Type, name: &'static str) -> Field {
    Field::scalar(ty, name)
}
const fn a(ty: Type, len: usize, name: &'static str) -> Field {
    Field::array(ty, len, name)
}
use Type::{Bool, F32, F64, I8, U8, U16, U32, U64};

/// PX4's `position_setpoint`, nested three times in `position_setpoint_triplet`.
pub const POSITION_SETPOINT: &[Field] = &[
    s(U64, "timestamp"),
    s(F64, "lat"),
    s(F64, "lon"),
    s(F32, "alt"),
    s(F32, "x"),
    s(F32, "y"),
    s(F32, "z"),
    s(F32, "yaw"),
    s(F32, "acceptance_radius"),
    s(F32, "cruising_speed"),
    s(Bool, "valid"),
    s(U8, "type"),
];
const SETPOINT: Field = Field::nested("position_setpoint", format_size(POSITION_SETPOINT), "");

const LOCAL_POSITION: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(F32, "x"),
    s(F32, "y"),
    s(F32, "z"),
    s(F32, "vx"),
    s(F32, "vy"),
    s(F32, "vz"),
    s(F32, "ax"),
    s(F32, "ay"),
    s(F32, "az"),
    s(F32, "heading"),
    s(Bool, "xy_valid"),
    s(Bool, "z_valid"),
    s(Bool, "v_xy_valid"),
    s(Bool, "v_z_valid"),
];
/// The reset counters with their deltas (PX4 `vehicle_local_position`).
const RESET_FIELDS: &[Field] = &[
    a(F32, 2, "delta_xy"),
    s(U8, "xy_reset_counter"),
    s(F32, "delta_z"),
    s(U8, "z_reset_counter"),
    a(F32, 2, "delta_vxy"),
    s(U8, "vxy_reset_counter"),
    s(F32, "delta_vz"),
    s(U8, "vz_reset_counter"),
    s(F32, "delta_heading"),
    s(U8, "heading_reset_counter"),
];
/// `vehicle_local_position`: [`LOCAL_POSITION`] and the resets.
const VEHICLE_LOCAL_POSITION_FIELDS: &[Field] = &crate::concat_fields::<
    { LOCAL_POSITION.len() + RESET_FIELDS.len() },
>(LOCAL_POSITION, RESET_FIELDS);
const ATTITUDE: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 4, "q"),
];
const ANGULAR_VELOCITY: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 3, "xyz"),
    a(F32, 3, "xyz_derivative"),
];
const XYZ: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 3, "xyz"),
];

const SENSOR_COMBINED_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    a(F32, 3, "gyro_rad"),
    a(F32, 3, "accelerometer_m_s2"),
];
const VEHICLE_AIR_DATA_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(F32, "baro_alt_meter"),
];
const VEHICLE_MAGNETOMETER_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 3, "magnetometer_ga"),
];
const SENSOR_GPS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(F64, "latitude_deg"),
    s(F64, "longitude_deg"),
    s(F64, "altitude_msl_m"),
    s(F32, "vel_n_m_s"),
    s(F32, "vel_e_m_s"),
    s(F32, "vel_d_m_s"),
    s(F32, "eph"),
    s(F32, "epv"),
    s(F32, "s_variance_m_s"),
    s(U8, "fix_type"),
];
const VEHICLE_GLOBAL_POSITION_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(F64, "lat"),
    s(F64, "lon"),
    s(F32, "alt"),
    s(Bool, "lat_lon_valid"),
    s(Bool, "alt_valid"),
];
const VEHICLE_STATUS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U8, "arming_state"),
    s(U8, "nav_state"),
    s(Bool, "failsafe"),
    s(Bool, "failsafe_and_user_took_over"),
    s(Bool, "pre_flight_checks_pass"),
    s(U16, "mission_current"),
    s(U16, "mission_count"),
    s(Bool, "mission_finished"),
];
const CPULOAD_FIELDS: &[Field] = &[s(U64, "timestamp"), s(F32, "load"), s(F32, "ram_usage")];
const VEHICLE_LAND_DETECTED_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(Bool, "ground_contact"),
    s(Bool, "maybe_landed"),
    s(Bool, "landed"),
];
const POSITION_SETPOINT_TRIPLET_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    Field {
        name: "previous",
        ..SETPOINT
    },
    Field {
        name: "current",
        ..SETPOINT
    },
    Field {
        name: "next",
        ..SETPOINT
    },
];
const VEHICLE_ATTITUDE_SETPOINT_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(F32, "yaw_sp_move_rate"),
    a(F32, 4, "q_d"),
    a(F32, 3, "thrust_body"),
];
const CONTROL_ALLOCATOR_STATUS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    a(F32, 3, "unallocated_torque"),
    a(F32, 3, "unallocated_thrust"),
    s(Bool, "torque_setpoint_achieved"),
    s(Bool, "thrust_setpoint_achieved"),
    a(I8, 16, "actuator_saturation"),
];
const ACTUATOR_MOTORS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(U16, "reversible_flags"),
    a(F32, 12, "control"),
];
/// `estimator_status`: PX4's test ratios and accuracies, and the `control_mode_flags` bits
/// rtflight knows (0 tilt_align, 1 yaw_align, 2 gps, 4 mag_hdg, 5 mag_3D, 9 baro_hgt,
/// 11 gps_hgt).
const ESTIMATOR_STATUS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    s(F32, "vel_test_ratio"),
    s(F32, "pos_test_ratio"),
    s(F32, "hgt_test_ratio"),
    s(F32, "mag_test_ratio"),
    s(F32, "pos_horiz_accuracy"),
    s(F32, "pos_vert_accuracy"),
    s(U64, "control_mode_flags"),
];
/// `estimator_innovations` and `estimator_innovation_test_ratios` (the same fields).
const ESTIMATOR_INNOVATION_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 2, "gps_hvel"),
    s(F32, "gps_vvel"),
    a(F32, 2, "gps_hpos"),
    s(F32, "gps_vpos"),
    s(F32, "baro_vpos"),
    s(F32, "heading"),
    a(F32, 3, "mag_field"),
];
/// `estimator_states`: PX4's 24 states (the last two, wind, NaN) and 23 variances.
const ESTIMATOR_STATES_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U64, "timestamp_sample"),
    a(F32, 24, "states"),
    s(U8, "n_states"),
    a(F32, 23, "covariances"),
];
/// `sensors_status_imu`: the IMU vote. Device ids are the instances from 1 (PX4's encode the
/// bus; 0: no such IMU), every instance at PX4's default priority 50.
const SENSORS_STATUS_IMU_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U32, "accel_device_id_primary"),
    a(U32, 4, "accel_device_ids"),
    a(F32, 4, "accel_inconsistency_m_s_s"),
    a(Bool, 4, "accel_healthy"),
    a(U8, 4, "accel_priority"),
    s(U32, "gyro_device_id_primary"),
    a(U32, 4, "gyro_device_ids"),
    a(F32, 4, "gyro_inconsistency_rad_s"),
    a(Bool, 4, "gyro_healthy"),
    a(U8, 4, "gyro_priority"),
];
const VEHICLE_LOCAL_POSITION_SETPOINT_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(F32, "x"),
    s(F32, "y"),
    s(F32, "z"),
    s(F32, "vx"),
    s(F32, "vy"),
    s(F32, "vz"),
    a(F32, 3, "acceleration"),
    a(F32, 3, "thrust"),
    s(F32, "yaw"),
    s(F32, "yawspeed"),
];
const ACTUATOR_OUTPUTS_FIELDS: &[Field] = &[
    s(U64, "timestamp"),
    s(U32, "noutputs"),
    a(F32, 16, "output"),
];

/// A logged topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// IMU (`sensor_combined`).
    SensorCombined,
    /// Barometer (`vehicle_air_data`).
    VehicleAirData,
    /// Magnetometer (`vehicle_magnetometer`).
    VehicleMagnetometer,
    /// GPS (`sensor_gps`).
    SensorGps,
    /// The GPS fix the estimator uses (`vehicle_gps_position`, PX4's blended receiver; with
    /// one receiver the same as `sensor_gps`): what Flight Review draws the track from.
    VehicleGpsPosition,
    /// Estimated body rates (`vehicle_angular_velocity`).
    VehicleAngularVelocity,
    /// Estimated attitude (`vehicle_attitude`).
    VehicleAttitude,
    /// Estimated local position (`vehicle_local_position`).
    VehicleLocalPosition,
    /// Estimated global position (`vehicle_global_position`).
    VehicleGlobalPosition,
    /// Arming and mode (`vehicle_status`).
    VehicleStatus,
    /// Land detector (`vehicle_land_detected`).
    VehicleLandDetected,
    /// Navigator's setpoints (`position_setpoint_triplet`).
    PositionSetpointTriplet,
    /// Position loop output (`vehicle_attitude_setpoint`).
    VehicleAttitudeSetpoint,
    /// Rate loop output, torque (`vehicle_torque_setpoint`).
    VehicleTorqueSetpoint,
    /// Rate loop output, thrust (`vehicle_thrust_setpoint`).
    VehicleThrustSetpoint,
    /// Allocator feedback (`control_allocator_status`).
    ControlAllocatorStatus,
    /// Normalised motor commands (`actuator_motors`).
    ActuatorMotors,
    /// PWM outputs [µs] (`actuator_outputs`).
    ActuatorOutputs,
    /// Simulator ground truth, position (`vehicle_local_position_groundtruth`).
    LocalPositionGroundtruth,
    /// Simulator ground truth, attitude (`vehicle_attitude_groundtruth`).
    AttitudeGroundtruth,
    /// Simulator ground truth, body rates (`vehicle_angular_velocity_groundtruth`).
    AngularVelocityGroundtruth,
    /// The position loop's executed setpoint (`vehicle_local_position_setpoint`).
    VehicleLocalPositionSetpoint,
    /// The estimator's test ratios and flags (`estimator_status`).
    EstimatorStatus,
    /// The estimator's innovations (`estimator_innovations`).
    EstimatorInnovations,
    /// Their test ratios (`estimator_innovation_test_ratios`).
    EstimatorInnovationTestRatios,
    /// The estimator's states and variances (`estimator_states`).
    EstimatorStates,
    /// The IMU vote (`sensors_status_imu`).
    SensorsStatusImu,
    /// The host's CPU and memory load (`cpuload`, PX4's `load_mon`), measured by the logger
    /// in real time.
    Cpuload,
}

impl Topic {
    /// Every topic, in the order their subscriptions are written (message id = index).
    pub const ALL: [Topic; 28] = [
        Topic::SensorCombined,
        Topic::VehicleAirData,
        Topic::VehicleMagnetometer,
        Topic::SensorGps,
        Topic::VehicleGpsPosition,
        Topic::VehicleAngularVelocity,
        Topic::VehicleAttitude,
        Topic::VehicleLocalPosition,
        Topic::VehicleGlobalPosition,
        Topic::VehicleStatus,
        Topic::VehicleLandDetected,
        Topic::PositionSetpointTriplet,
        Topic::VehicleAttitudeSetpoint,
        Topic::VehicleTorqueSetpoint,
        Topic::VehicleThrustSetpoint,
        Topic::ControlAllocatorStatus,
        Topic::ActuatorMotors,
        Topic::ActuatorOutputs,
        Topic::LocalPositionGroundtruth,
        Topic::AttitudeGroundtruth,
        Topic::AngularVelocityGroundtruth,
        Topic::VehicleLocalPositionSetpoint,
        Topic::EstimatorStatus,
        Topic::EstimatorInnovations,
        Topic::EstimatorInnovationTestRatios,
        Topic::EstimatorStates,
        Topic::SensorsStatusImu,
        Topic::Cpuload,
    ];

    /// The logged topics `topic` of the stack's schedule is written as, under PX4's names: a
    /// scheduled topic is logged, or this says it is not (`&[]`). Exhaustive, so a new
    /// scheduled topic does not compile until it is given its PX4 topics.
    pub const fn logged_as(topic: rtflight_laws::schedule::Topic) -> &'static [Topic] {
        use rtflight_laws::schedule::Topic as T;
        match topic {
            T::Imu => &[Topic::SensorCombined],
            T::Baro => &[Topic::VehicleAirData],
            T::Mag => &[Topic::VehicleMagnetometer],
            T::Gps => &[Topic::SensorGps, Topic::VehicleGpsPosition],
            T::GroundTruth => &[
                Topic::LocalPositionGroundtruth,
                Topic::AttitudeGroundtruth,
                Topic::AngularVelocityGroundtruth,
            ],
            T::AngularVelocity => &[Topic::VehicleAngularVelocity],
            T::Attitude => &[Topic::VehicleAttitude],
            T::LocalPosition => &[Topic::VehicleLocalPosition],
            T::GlobalPosition => &[Topic::VehicleGlobalPosition],
            T::VehicleStatus => &[Topic::VehicleStatus, Topic::VehicleLandDetected],
            T::PositionSetpoint => &[Topic::PositionSetpointTriplet],
            T::AttitudeSetpoint => &[Topic::VehicleAttitudeSetpoint],
            T::TorqueThrustSetpoint => {
                &[Topic::VehicleTorqueSetpoint, Topic::VehicleThrustSetpoint]
            }
            T::AllocatorStatus => &[Topic::ControlAllocatorStatus],
            T::MotorCommands => &[Topic::ActuatorMotors],
            T::ActuatorOutputs => &[Topic::ActuatorOutputs],
        }
    }

    /// The logged topics that no scheduled topic carries: the position loop's executed
    /// setpoint and the estimator's report, which only logs and tools read, and the host's
    /// load, which the logger measures itself.
    pub const UNSCHEDULED: [Topic; 7] = [
        Topic::VehicleLocalPositionSetpoint,
        Topic::EstimatorStatus,
        Topic::EstimatorInnovations,
        Topic::EstimatorInnovationTestRatios,
        Topic::EstimatorStates,
        Topic::SensorsStatusImu,
        Topic::Cpuload,
    ];

    /// The ULog message id of this topic (its index in [`ALL`](Self::ALL), which lists the
    /// variants in declaration order).
    pub const fn msg_id(self) -> u16 {
        self as u16
    }

    /// PX4's topic name.
    pub const fn name(self) -> &'static str {
        match self {
            Topic::SensorCombined => "sensor_combined",
            Topic::VehicleAirData => "vehicle_air_data",
            Topic::VehicleMagnetometer => "vehicle_magnetometer",
            Topic::SensorGps => "sensor_gps",
            Topic::VehicleGpsPosition => "vehicle_gps_position",
            Topic::VehicleAngularVelocity => "vehicle_angular_velocity",
            Topic::VehicleAttitude => "vehicle_attitude",
            Topic::VehicleLocalPosition => "vehicle_local_position",
            Topic::VehicleGlobalPosition => "vehicle_global_position",
            Topic::VehicleStatus => "vehicle_status",
            Topic::VehicleLandDetected => "vehicle_land_detected",
            Topic::PositionSetpointTriplet => "position_setpoint_triplet",
            Topic::VehicleAttitudeSetpoint => "vehicle_attitude_setpoint",
            Topic::VehicleTorqueSetpoint => "vehicle_torque_setpoint",
            Topic::VehicleThrustSetpoint => "vehicle_thrust_setpoint",
            Topic::ControlAllocatorStatus => "control_allocator_status",
            Topic::ActuatorMotors => "actuator_motors",
            Topic::ActuatorOutputs => "actuator_outputs",
            Topic::LocalPositionGroundtruth => "vehicle_local_position_groundtruth",
            Topic::AttitudeGroundtruth => "vehicle_attitude_groundtruth",
            Topic::AngularVelocityGroundtruth => "vehicle_angular_velocity_groundtruth",
            Topic::VehicleLocalPositionSetpoint => "vehicle_local_position_setpoint",
            Topic::EstimatorStatus => "estimator_status",
            Topic::EstimatorInnovations => "estimator_innovations",
            Topic::EstimatorInnovationTestRatios => "estimator_innovation_test_ratios",
            Topic::EstimatorStates => "estimator_states",
            Topic::SensorsStatusImu => "sensors_status_imu",
            Topic::Cpuload => "cpuload",
        }
    }

    /// The least interval between two logged samples in the default logging profile [ms],
    /// 0 for every sample: PX4's `LoggedTopics::add_default_topics`
    /// (`logger/logged_topics.cpp`) for the topics PX4 logs by default, its SITL ground-truth
    /// intervals for ours, its raw-sensor minimum (1 Hz) for the GPS fix, and its 2 Hz for
    /// the verbose `estimator_*` topics. `sensor_combined` is every sample in PX4 at its
    /// integration rate (`IMU_INTEG_RATE`, 200 Hz); here it is published at the 800 Hz IMU
    /// rate, so it is logged at 5 ms, PX4's rate.
    pub const fn default_profile_interval_ms(self) -> u32 {
        match self {
            Topic::SensorCombined => 5,
            Topic::VehicleAirData | Topic::VehicleMagnetometer => 200,
            Topic::SensorGps => 1000,
            Topic::VehicleGpsPosition => 100,
            Topic::VehicleAngularVelocity => 20,
            Topic::VehicleAttitude | Topic::VehicleAttitudeSetpoint => 50,
            Topic::VehicleLocalPosition | Topic::VehicleLocalPositionSetpoint => 100,
            Topic::VehicleGlobalPosition | Topic::PositionSetpointTriplet => 200,
            Topic::VehicleStatus | Topic::VehicleLandDetected | Topic::Cpuload => 0,
            Topic::VehicleTorqueSetpoint | Topic::VehicleThrustSetpoint => 20,
            Topic::ControlAllocatorStatus | Topic::EstimatorStatus | Topic::SensorsStatusImu => 200,
            Topic::ActuatorMotors | Topic::ActuatorOutputs => 100,
            Topic::LocalPositionGroundtruth => 20,
            Topic::AttitudeGroundtruth | Topic::AngularVelocityGroundtruth => 10,
            Topic::EstimatorInnovations
            | Topic::EstimatorInnovationTestRatios
            | Topic::EstimatorStates => 500,
        }
    }

    /// The fields, in layout order (PX4's names; a subset of PX4's fields where rtflight has
    /// no value for the rest).
    pub const fn fields(self) -> &'static [Field] {
        match self {
            Topic::SensorCombined => SENSOR_COMBINED_FIELDS,
            Topic::VehicleAirData => VEHICLE_AIR_DATA_FIELDS,
            Topic::VehicleMagnetometer => VEHICLE_MAGNETOMETER_FIELDS,
            Topic::SensorGps | Topic::VehicleGpsPosition => SENSOR_GPS_FIELDS,
            Topic::VehicleAngularVelocity | Topic::AngularVelocityGroundtruth => ANGULAR_VELOCITY,
            Topic::VehicleAttitude | Topic::AttitudeGroundtruth => ATTITUDE,
            Topic::VehicleLocalPosition => VEHICLE_LOCAL_POSITION_FIELDS,
            Topic::LocalPositionGroundtruth => LOCAL_POSITION,
            Topic::VehicleGlobalPosition => VEHICLE_GLOBAL_POSITION_FIELDS,
            Topic::VehicleStatus => VEHICLE_STATUS_FIELDS,
            Topic::VehicleLandDetected => VEHICLE_LAND_DETECTED_FIELDS,
            Topic::PositionSetpointTriplet => POSITION_SETPOINT_TRIPLET_FIELDS,
            Topic::VehicleAttitudeSetpoint => VEHICLE_ATTITUDE_SETPOINT_FIELDS,
            Topic::VehicleTorqueSetpoint | Topic::VehicleThrustSetpoint => XYZ,
            Topic::ControlAllocatorStatus => CONTROL_ALLOCATOR_STATUS_FIELDS,
            Topic::ActuatorMotors => ACTUATOR_MOTORS_FIELDS,
            Topic::ActuatorOutputs => ACTUATOR_OUTPUTS_FIELDS,
            Topic::VehicleLocalPositionSetpoint => VEHICLE_LOCAL_POSITION_SETPOINT_FIELDS,
            Topic::EstimatorStatus => ESTIMATOR_STATUS_FIELDS,
            Topic::EstimatorInnovations | Topic::EstimatorInnovationTestRatios => {
                ESTIMATOR_INNOVATION_FIELDS
            }
            Topic::EstimatorStates => ESTIMATOR_STATES_FIELDS,
            Topic::SensorsStatusImu => SENSORS_STATUS_IMU_FIELDS,
            Topic::Cpuload => CPULOAD_FIELDS,
        }
    }
}

fn us(ns: u64) -> u64 {
    ns / 1000
}

fn stamps<T>(p: &mut Payload, s: &Sample<T>) {
    p.u64(us(s.timestamp_ns)).u64(us(s.timestamp_ns));
}

/// PX4's `nav_state` for a flight mode (`vehicle_status.msg` NAVIGATION_STATE_*).
pub const fn nav_state(mode: FlightMode) -> u8 {
    match mode {
        FlightMode::Mission => 3,
        FlightMode::Standby | FlightMode::Ready | FlightMode::Hold => 4,
        FlightMode::Return => 5,
        FlightMode::Takeoff => 17,
        FlightMode::Offboard => 14,
        FlightMode::Land => 18,
    }
}

/// `sensor_combined`: the primary IMU's sample (PX4's is the voted one; which instance the
/// estimator flew on is in `sensors_status_imu`).
pub fn sensor_combined(p: &mut Payload, s: &Sample<ImuSet>) {
    let imu = s.value.primary();
    p.u64(us(s.timestamp_ns))
        .f32s(imu.gyro.as_slice())
        .f32s(imu.accel.as_slice());
}

/// `vehicle_air_data`.
pub fn vehicle_air_data(p: &mut Payload, s: &Sample<BaroSample>) {
    stamps(p, s);
    p.f32(s.value.altitude);
}

/// `vehicle_magnetometer`.
pub fn vehicle_magnetometer(p: &mut Payload, s: &Sample<MagSample>) {
    stamps(p, s);
    p.f32s(s.value.field.as_slice());
}

/// `sensor_gps`.
pub fn sensor_gps(p: &mut Payload, s: &Sample<GpsSample>) {
    let g = &s.value;
    stamps(p, s);
    p.f64(g.lat)
        .f64(g.lon)
        .f64(f64::from(g.alt))
        .f32s(g.vel_ned.as_slice())
        .f32(g.eph)
        .f32(g.epv)
        .f32(g.s_variance)
        .u8(if g.fix_3d { 3 } else { 0 });
}

/// `vehicle_angular_velocity`.
pub fn vehicle_angular_velocity(p: &mut Payload, s: &Sample<AngularVelocity>) {
    stamps(p, s);
    p.f32s(s.value.xyz.as_slice())
        .f32s(s.value.xyz_derivative.as_slice());
}

/// `vehicle_attitude` (q = w, x, y, z as PX4 stores it).
pub fn vehicle_attitude(p: &mut Payload, s: &Sample<AttitudeEstimate>) {
    let q = &s.value.q;
    stamps(p, s);
    p.f32s(&[q.w, q.i, q.j, q.k]);
}

/// `vehicle_local_position`.
pub fn vehicle_local_position(p: &mut Payload, s: &Sample<LocalPosition>) {
    let l = &s.value;
    stamps(p, s);
    p.f32s(l.position.as_slice())
        .f32s(l.velocity.as_slice())
        .f32s(l.acceleration.as_slice())
        .f32(l.heading)
        .bool(l.xy_valid)
        .bool(l.z_valid)
        .bool(l.v_xy_valid)
        .bool(l.v_z_valid);
    let r = &l.resets;
    p.f32s(&r.delta_xy)
        .u8(r.xy_counter)
        .f32(r.delta_z)
        .u8(r.z_counter)
        .f32s(&r.delta_vxy)
        .u8(r.vxy_counter)
        .f32(r.delta_vz)
        .u8(r.vz_counter)
        .f32(r.delta_heading)
        .u8(r.heading_counter);
}

/// `vehicle_local_position_setpoint`.
pub fn vehicle_local_position_setpoint(
    p: &mut Payload,
    s: &Sample<rtflight_laws::control::position_control::LocalPositionSetpoint>,
) {
    let l = &s.value;
    p.u64(us(s.timestamp_ns))
        .f32s(l.position.as_slice())
        .f32s(l.velocity.as_slice())
        .f32s(l.acceleration.as_slice())
        .f32s(l.thrust.as_slice())
        .f32(l.yaw)
        .f32(l.yawspeed);
}

/// `estimator_status`.
pub fn estimator_status(p: &mut Payload, s: &Sample<EstimatorStatus>) {
    let e = &s.value;
    let r = &e.test_ratios;
    let variance = |i: usize| e.variances[i];
    let horizontal = (variance(6) + variance(7)).sqrt();
    let vertical = variance(8).sqrt();
    let bit = |on: bool, n: u32| if on { 1u64 << n } else { 0 };
    let aligned = e.states[0].is_finite();
    let flags = bit(aligned, 0)
        | bit(aligned, 1)
        | bit(e.gps_fusing, 2)
        | bit(r.mag.is_finite() && e.innovations.heading.is_finite(), 4)
        | bit(
            r.mag.is_finite() && e.innovations.mag_field[0].is_finite(),
            5,
        )
        | bit(r.baro.is_finite(), 9)
        | bit(e.gps_fusing && r.gps_hgt.is_finite(), 11);
    stamps(p, s);
    p.f32(r.gps_vel)
        .f32(r.gps_pos)
        .f32(r.baro)
        .f32(r.mag)
        .f32(horizontal)
        .f32(vertical)
        .u64(flags);
}

/// `sensors_status_imu`, from the vote the estimator reports beside its status.
pub fn sensors_status_imu(p: &mut Payload, s: &Sample<EstimatorStatus>) {
    let v = &s.value.imu_vote;
    let count = usize::from(v.count).min(rtflight_laws::model::MAX_IMUS);
    let id = |i: usize| if i < count { i as u32 + 1 } else { 0 };
    p.u64(us(s.timestamp_ns));
    let mut half = |selected: u8, inconsistency: &[f32], health: &[Option<Unhealthy>]| {
        p.u32(id(usize::from(selected)));
        for i in 0..4 {
            p.u32(id(i));
        }
        for i in 0..4 {
            p.f32(
                inconsistency
                    .get(i)
                    .filter(|_| i < count)
                    .copied()
                    .unwrap_or(0.0),
            );
        }
        for i in 0..4 {
            p.bool(i < count && health.get(i).is_some_and(Option::is_none));
        }
        for i in 0..4 {
            p.u8(if i < count { 50 } else { 0 });
        }
    };
    half(v.accel_selected, &v.accel_inconsistency, &v.accel_health);
    half(v.gyro_selected, &v.gyro_inconsistency, &v.gyro_health);
}

/// The innovation fields of [`ESTIMATOR_INNOVATION_FIELDS`] from GPS velocity, GPS position,
/// baro, heading and magnetometer values.
fn innovation_fields(
    p: &mut Payload,
    gps_vel: ([f32; 2], f32),
    gps_pos: ([f32; 2], f32),
    baro: f32,
    heading: f32,
    mag: [f32; 3],
) {
    p.f32s(&gps_vel.0)
        .f32(gps_vel.1)
        .f32s(&gps_pos.0)
        .f32(gps_pos.1)
        .f32(baro)
        .f32(heading)
        .f32s(&mag);
}

/// `estimator_innovations`.
pub fn estimator_innovations(p: &mut Payload, s: &Sample<EstimatorStatus>) {
    let i = &s.value.innovations;
    stamps(p, s);
    innovation_fields(
        p,
        (i.gps_hvel, i.gps_vvel),
        (i.gps_hpos, i.gps_vpos),
        i.baro_vpos,
        i.heading,
        i.mag_field,
    );
}

/// `estimator_innovation_test_ratios`: each sensor's test ratio on each of its axes (the
/// filters gate a sensor's axes together).
pub fn estimator_innovation_test_ratios(p: &mut Payload, s: &Sample<EstimatorStatus>) {
    let e = &s.value;
    let r = &e.test_ratios;
    // The magnetometer's ratio is the heading's or the 3-axis field's, whichever the filter
    // fused last (the legacy pair always a heading; the EKF a heading on the ground).
    let (heading, mag) = if e.innovations.heading.is_finite() {
        (r.mag, [f32::NAN; 3])
    } else {
        (f32::NAN, [r.mag; 3])
    };
    stamps(p, s);
    innovation_fields(
        p,
        ([r.gps_vel; 2], r.gps_vel),
        ([r.gps_pos; 2], r.gps_hgt),
        r.baro,
        heading,
        mag,
    );
}

/// `estimator_states`.
pub fn estimator_states(p: &mut Payload, s: &Sample<EstimatorStatus>) {
    let e = &s.value;
    let mut states = [f32::NAN; 24];
    states[..STATE_COUNT].copy_from_slice(&e.states);
    let mut covariances = [f32::NAN; 23];
    covariances[..VARIANCE_COUNT].copy_from_slice(&e.variances);
    stamps(p, s);
    p.f32s(&states).u8(STATE_COUNT as u8).f32s(&covariances);
}

/// `vehicle_global_position`.
pub fn vehicle_global_position(p: &mut Payload, s: &Sample<GlobalPosition>) {
    let g = &s.value;
    stamps(p, s);
    p.f64(g.lat)
        .f64(g.lon)
        .f32(g.alt)
        .bool(g.valid)
        .bool(g.valid);
}

/// `vehicle_status`.
pub fn vehicle_status(p: &mut Payload, s: &Sample<VehicleStatus>) {
    let v = &s.value;
    p.u64(us(s.timestamp_ns))
        .u8(if v.armed { 2 } else { 1 })
        .u8(nav_state(v.mode))
        .bool(v.failsafe)
        // A pilot taking over from a failsafe needs an RC link or a manual mode, which
        // rtflight has neither of: never.
        .bool(false)
        .bool(v.armable)
        .u16(v.mission.current)
        .u16(v.mission.count)
        .bool(v.mission_completed);
}

/// `vehicle_land_detected`.
pub fn vehicle_land_detected(p: &mut Payload, s: &Sample<VehicleStatus>) {
    let l = &s.value.land;
    p.u64(us(s.timestamp_ns))
        .bool(l.ground_contact)
        .bool(l.maybe_landed)
        .bool(l.landed);
}

fn position_setpoint(p: &mut Payload, timestamp_us: u64, sp: &PositionSetpoint) {
    p.u64(timestamp_us)
        .f64(sp.lat)
        .f64(sp.lon)
        .f32(sp.alt)
        .f32s(sp.position.as_slice())
        .f32(sp.yaw)
        .f32(sp.acceptance_radius)
        .f32(sp.cruise_speed)
        .bool(sp.valid)
        .u8(sp.kind as u8);
}

/// `position_setpoint_triplet`.
pub fn position_setpoint_triplet(p: &mut Payload, s: &Sample<PositionSetpointTriplet>) {
    let t = us(s.timestamp_ns);
    p.u64(t);
    position_setpoint(p, t, &s.value.previous);
    position_setpoint(p, t, &s.value.current);
    position_setpoint(p, t, &s.value.next);
}

/// `vehicle_attitude_setpoint`.
pub fn vehicle_attitude_setpoint(p: &mut Payload, s: &Sample<AttitudeSetpoint>) {
    let a = &s.value;
    p.u64(us(s.timestamp_ns))
        .f32(a.yaw_sp_move_rate)
        .f32s(&[a.q_d.w, a.q_d.i, a.q_d.j, a.q_d.k])
        .f32s(a.thrust_body.as_slice());
}

/// `vehicle_torque_setpoint`.
pub fn vehicle_torque_setpoint(p: &mut Payload, s: &Sample<TorqueThrustSetpoint>) {
    stamps(p, s);
    p.f32s(s.value.torque.as_slice());
}

/// `vehicle_thrust_setpoint`.
pub fn vehicle_thrust_setpoint(p: &mut Payload, s: &Sample<TorqueThrustSetpoint>) {
    stamps(p, s);
    p.f32s(s.value.thrust.as_slice());
}

/// `control_allocator_status` (saturation: +1 upper, −1 lower, as PX4's).
pub fn control_allocator_status(p: &mut Payload, s: &Sample<AllocatorStatus>) {
    let a = &s.value;
    p.u64(us(s.timestamp_ns))
        .f32s(a.unallocated_torque.as_slice())
        .f32s(a.unallocated_thrust.as_slice())
        .bool(a.torque_setpoint_achieved)
        .bool(a.thrust_setpoint_achieved);
    for i in 0..16 {
        let v: i8 = match a.actuator_saturation.get(i) {
            Some(ActuatorSaturation::Upper) => 1,
            Some(ActuatorSaturation::Lower) => -1,
            _ => 0,
        };
        p.u8(v as u8);
    }
}

/// `actuator_motors` (unused entries NaN, as PX4's).
pub fn actuator_motors(p: &mut Payload, s: &Sample<MotorCommands>) {
    stamps(p, s);
    p.u16(0);
    for i in 0..12 {
        let v = match s.value.control.get(i) {
            Some(v) if i < usize::from(s.value.count) => *v,
            _ => f32::NAN,
        };
        p.f32(v);
    }
}

/// `actuator_outputs` [µs].
pub fn actuator_outputs(p: &mut Payload, s: &Sample<ActuatorOutputs>) {
    p.u64(us(s.timestamp_ns)).u32(u32::from(s.value.count));
    for i in 0..16 {
        p.f32(s.value.pwm_us.get(i).map_or(0.0, |v| f32::from(*v)));
    }
}

/// `vehicle_local_position_groundtruth`.
pub fn local_position_groundtruth(p: &mut Payload, s: &Sample<GroundTruth>) {
    let t = &s.value;
    stamps(p, s);
    let f = |v: f64| v as f32;
    p.f32s(&[f(t.position.x), f(t.position.y), f(t.position.z)])
        .f32s(&[f(t.velocity.x), f(t.velocity.y), f(t.velocity.z)])
        .f32s(&[
            f(t.acceleration.x),
            f(t.acceleration.y),
            f(t.acceleration.z),
        ]);
    let q = &t.attitude;
    let heading = (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k));
    p.f32(heading as f32)
        .bool(true)
        .bool(true)
        .bool(true)
        .bool(true);
}

/// `vehicle_attitude_groundtruth`.
pub fn attitude_groundtruth(p: &mut Payload, s: &Sample<GroundTruth>) {
    let q = &s.value.attitude;
    stamps(p, s);
    p.f32s(&[q.w as f32, q.i as f32, q.j as f32, q.k as f32]);
}

/// `vehicle_angular_velocity_groundtruth`.
pub fn angular_velocity_groundtruth(p: &mut Payload, s: &Sample<GroundTruth>) {
    let w = &s.value.angular_velocity;
    stamps(p, s);
    p.f32s(&[w.x as f32, w.y as f32, w.z as f32])
        .f32s(&[0.0; 3]);
}

/// Encodes `topic`'s sample from `store` if it was published at `step`; `false` (nothing
/// encoded) otherwise. What `rtflight sim` logs after each step of the reference.
pub fn encode_from_store(topic: Topic, store: &TopicStore, step: u64, p: &mut Payload) -> bool {
    fn at<T>(s: &Option<Sample<T>>, step: u64) -> Option<&Sample<T>> {
        s.as_ref().filter(|s| s.step == step)
    }
    p.clear();
    let written = match topic {
        Topic::SensorCombined => at(&store.imu, step).map(|s| sensor_combined(p, s)),
        Topic::VehicleAirData => at(&store.baro, step).map(|s| vehicle_air_data(p, s)),
        Topic::VehicleMagnetometer => at(&store.mag, step).map(|s| vehicle_magnetometer(p, s)),
        Topic::SensorGps | Topic::VehicleGpsPosition => {
            at(&store.gps, step).map(|s| sensor_gps(p, s))
        }
        Topic::VehicleAngularVelocity => {
            at(&store.angular_velocity, step).map(|s| vehicle_angular_velocity(p, s))
        }
        Topic::VehicleAttitude => at(&store.attitude, step).map(|s| vehicle_attitude(p, s)),
        Topic::VehicleLocalPosition => {
            at(&store.local_position, step).map(|s| vehicle_local_position(p, s))
        }
        Topic::VehicleGlobalPosition => {
            at(&store.global_position, step).map(|s| vehicle_global_position(p, s))
        }
        Topic::VehicleStatus => at(&store.status, step).map(|s| vehicle_status(p, s)),
        Topic::VehicleLandDetected => at(&store.status, step).map(|s| vehicle_land_detected(p, s)),
        Topic::PositionSetpointTriplet => {
            at(&store.setpoint, step).map(|s| position_setpoint_triplet(p, s))
        }
        Topic::VehicleAttitudeSetpoint => {
            at(&store.attitude_setpoint, step).map(|s| vehicle_attitude_setpoint(p, s))
        }
        Topic::VehicleTorqueSetpoint => {
            at(&store.torque_thrust, step).map(|s| vehicle_torque_setpoint(p, s))
        }
        Topic::VehicleThrustSetpoint => {
            at(&store.torque_thrust, step).map(|s| vehicle_thrust_setpoint(p, s))
        }
        Topic::ControlAllocatorStatus => {
            at(&store.allocator_status, step).map(|s| control_allocator_status(p, s))
        }
        Topic::ActuatorMotors => at(&store.motors, step).map(|s| actuator_motors(p, s)),
        Topic::ActuatorOutputs => at(&store.outputs, step).map(|s| actuator_outputs(p, s)),
        Topic::LocalPositionGroundtruth => {
            at(&store.truth, step).map(|s| local_position_groundtruth(p, s))
        }
        Topic::AttitudeGroundtruth => at(&store.truth, step).map(|s| attitude_groundtruth(p, s)),
        Topic::AngularVelocityGroundtruth => {
            at(&store.truth, step).map(|s| angular_velocity_groundtruth(p, s))
        }
        Topic::VehicleLocalPositionSetpoint => {
            at(&store.local_setpoint, step).map(|s| vehicle_local_position_setpoint(p, s))
        }
        Topic::EstimatorStatus => at(&store.estimator_status, step).map(|s| estimator_status(p, s)),
        Topic::EstimatorInnovations => {
            at(&store.estimator_status, step).map(|s| estimator_innovations(p, s))
        }
        Topic::EstimatorInnovationTestRatios => {
            at(&store.estimator_status, step).map(|s| estimator_innovation_test_ratios(p, s))
        }
        Topic::EstimatorStates => at(&store.estimator_status, step).map(|s| estimator_states(p, s)),
        Topic::SensorsStatusImu => {
            at(&store.estimator_status, step).map(|s| sensors_status_imu(p, s))
        }
        // Not a topic of the stack: the logger writes it from its own measurement.
        Topic::Cpuload => None,
    };
    written.is_some()
}

/// `cpuload` at `timestamp_us`: `load` the busy fraction of every CPU since the last one,
/// `ram_usage` the fraction of memory in use (PX4's `cpuload.msg`).
pub fn cpuload(p: &mut Payload, timestamp_us: u64, load: f32, ram_usage: f32) {
    p.clear();
    p.u64(timestamp_us).f32s(&[load, ram_usage]);
}

/// Writes the definitions of every topic: the nested format, then one format per topic.
pub fn write_formats(w: &mut crate::Writer) -> Result<(), crate::writer::TooLong> {
    w.format("position_setpoint", POSITION_SETPOINT)?;
    for t in Topic::ALL {
        w.format(t.name(), t.fields())?;
    }
    Ok(())
}

/// Subscribes every topic (message id = its index).
pub fn write_subscriptions(w: &mut crate::Writer) -> Result<(), crate::writer::TooLong> {
    for t in Topic::ALL {
        w.add_logged(0, t.msg_id(), t.name())?;
    }
    Ok(())
}

/// The least interval between two logged samples of each topic [µs], indexed by `Topic as
/// usize` (0: every sample), from `[logger.interval_ms]`, whose keys must name logged
/// topics: an unknown name is an error naming the key, with every name it could have been.
pub fn log_intervals_us(
    config: &rtflight_config::Config,
) -> Result<[u64; Topic::ALL.len()], rtflight_config::ConfigError> {
    let mut intervals = [0u64; Topic::ALL.len()];
    if config.logger.profile == rtflight_config::LogProfile::Default {
        for topic in Topic::ALL {
            intervals[topic as usize] = u64::from(topic.default_profile_interval_ms()) * 1000;
        }
    }
    for (name, ms) in &config.log_intervals_ms {
        let topic = Topic::ALL
            .into_iter()
            .find(|topic| topic.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
                rtflight_config::ConfigError::new(
                    &config.file,
                    format!("[logger.interval_ms] {name}"),
                    format!(
                        "is not a logged topic (expected one of {})",
                        names.join(", ")
                    ),
                )
            })?;
        intervals[topic as usize] = u64::from(*ms) * 1000;
    }
    Ok(intervals)
}
