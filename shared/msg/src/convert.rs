//! The payloads, one per topic, and their lossless conversions (field-by-field copies of the
//! same `f32`/`f64` values, so the bits survive the trip).

use super::{Header, Wire};
use iceoryx2::prelude::ZeroCopySend;
use rtflight_laws::control::allocation::{
    ActuatorSaturation, AllocatorStatus as LawAllocatorStatus, MAX_ROTORS,
};
use rtflight_laws::control::control_math::AttitudeSetpoint as LawAttitudeSetpoint;
use rtflight_laws::estimation::imu_voting::ImuVoteReport;
use rtflight_laws::estimation::sensor_health::Unhealthy;
use rtflight_laws::estimation::{
    AngularVelocity as LawAngularVelocity, AttitudeEstimate, EstimatorFilter,
    GlobalPosition as LawGlobal, LocalPosition as LawLocal, estimator::Resets as LawResets,
};
use rtflight_laws::math::{Quat, Quatd, Vec3, Vec3d};
use rtflight_laws::mission::{
    LandDetected, MissionProgress, OffboardControl, OffboardSetpoint as LawOffboardSetpoint,
    PositionSetpoint as LawPositionSetpoint, PositionSetpointTriplet, SetpointKind,
};
use rtflight_laws::model::{BaroSample, GpsSample, ImuSample, ImuSet, MAX_IMUS, MagSample};
use rtflight_laws::schedule::Topic;
use rtflight_laws::stages::types::{
    ActuatorOutputs as LawActuatorOutputs, CommandOutcome, CommandResult, FlightMode,
    GroundTruth as LawGroundTruth, HomePosition, MotorCommands as LawMotorCommands,
    OperatorCommand as LawOperatorCommand, TorqueThrustSetpoint as LawTorqueThrust,
    VehicleStatus as LawVehicleStatus,
};

fn v3(v: &Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}
fn to_v3(a: &[f32; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}
fn v3d(v: &Vec3d) -> [f64; 3] {
    [v.x, v.y, v.z]
}
fn to_v3d(a: &[f64; 3]) -> Vec3d {
    Vec3d::new(a[0], a[1], a[2])
}
fn q4(q: &Quat) -> [f32; 4] {
    [q.w, q.i, q.j, q.k]
}
fn to_q4(a: &[f32; 4]) -> Quat {
    Quat::new(a[0], a[1], a[2], a[3])
}

/// Declares a payload struct (header first) and its `Wire` impl.
macro_rules! wire {
    (
        $(#[$meta:meta])*
        $name:ident ($type_name:literal, $topic:expr, $service:literal) carries $value:ty {
            $($(#[$fmeta:meta])* $field:ident : $ty:ty),* $(,)?
        }
        encode($v:ident) { $($efield:ident : $eexpr:expr),* $(,)? }
        decode($s:ident) $decode:block
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[repr(C)]
        #[type_name($type_name)]
        pub struct $name {
            /// Common header.
            pub header: Header,
            $($(#[$fmeta])* pub $field: $ty,)*
        }

        impl Wire for $name {
            type Value = $value;
            const TOPIC: Option<Topic> = $topic;
            const NAME: &'static str = $service;
            const SHAPE: crate::Shape = match <Self as Wire>::TOPIC {
                // Every supervised process reads the vehicle status (its supervision view).
                Some(Topic::VehicleStatus) => crate::Shape::TOPIC_READ_BY_ALL,
                Some(_) => crate::Shape::TOPIC,
                None => crate::Shape::LATEST_VALUE,
            };
            fn header(&self) -> &Header {
                &self.header
            }
            fn encode(header: Header, $v: &$value) -> Self {
                Self { header, $($efield: $eexpr,)* }
            }
            fn decode(&self) -> Result<$value, crate::UnknownByte> {
                let $s = self;
                Ok($decode)
            }
        }
    };
}

wire! {
    /// Every IMU's gyro and accelerometer sample, body FRD, the primary first (v2: up to
    /// three IMUs).
    Imu("rtflight.v2.Imu", Some(Topic::Imu), "imu") carries ImuSet {
        /// Angular rate per IMU [rad/s].
        gyro: [[f32; 3]; MAX_IMUS],
        /// Specific force per IMU [m/s²].
        accel: [[f32; 3]; MAX_IMUS],
        /// IMUs in use (1 ..= 3); the slots past them are zero.
        count: u8,
        /// Reserved, zero.
        reserved: [u8; 3],
    }
    encode(v) {
        gyro: v.slots().map(|s| v3(&s.gyro)),
        accel: v.slots().map(|s| v3(&s.accel)),
        count: v.count() as u8,
        reserved: [0; 3],
    }
    decode(s) {
        ImuSet::new(
            core::array::from_fn(|i| ImuSample { gyro: to_v3(&s.gyro[i]), accel: to_v3(&s.accel[i]) }),
            s.count,
        )
        .ok_or(crate::UnknownByte { what: "IMU count", byte: s.count })?
    }
}

wire! {
    /// Barometer sample.
    Baro("rtflight.v1.Baro", Some(Topic::Baro), "baro") carries BaroSample {
        /// Pressure altitude AMSL [m].
        altitude: f32,
    }
    encode(v) { altitude: v.altitude }
    decode(s) { BaroSample { altitude: s.altitude } }
}

wire! {
    /// Magnetometer sample, body FRD.
    Mag("rtflight.v1.Mag", Some(Topic::Mag), "mag") carries MagSample {
        /// Field [gauss].
        field: [f32; 3],
    }
    encode(v) { field: v3(&v.field) }
    decode(s) { MagSample { field: to_v3(&s.field) } }
}

wire! {
    /// GPS fix.
    Gps("rtflight.v1.Gps", Some(Topic::Gps), "gps") carries GpsSample {
        /// Latitude [deg].
        lat: f64,
        /// Longitude [deg].
        lon: f64,
        /// Altitude AMSL [m].
        alt: f32,
        /// Velocity NED [m/s].
        vel_ned: [f32; 3],
        /// Horizontal accuracy [m].
        eph: f32,
        /// Vertical accuracy [m].
        epv: f32,
        /// Speed accuracy [m/s].
        s_variance: f32,
        /// 3-D fix.
        fix_3d: bool,
    }
    encode(v) { lat: v.lat, lon: v.lon, alt: v.alt, vel_ned: v3(&v.vel_ned), eph: v.eph, epv: v.epv, s_variance: v.s_variance, fix_3d: v.fix_3d }
    decode(s) {
        GpsSample { lat: s.lat, lon: s.lon, alt: s.alt, vel_ned: to_v3(&s.vel_ned), eph: s.eph, epv: s.epv, s_variance: s.s_variance, fix_3d: s.fix_3d }
    }
}

wire! {
    /// Simulator ground truth.
    GroundTruth("rtflight.v1.GroundTruth", Some(Topic::GroundTruth), "ground_truth") carries LawGroundTruth {
        /// Position NED [m].
        position: [f64; 3],
        /// Velocity NED [m/s].
        velocity: [f64; 3],
        /// Attitude (w, x, y, z).
        attitude: [f64; 4],
        /// Body rates [rad/s].
        angular_velocity: [f64; 3],
        /// Acceleration NED [m/s²].
        acceleration: [f64; 3],
        /// Motor commands applied.
        motor_command: [f32; MAX_ROTORS],
        /// Resting on the ground.
        on_ground: bool,
        /// Number of motors.
        motor_count: u8,
    }
    encode(v) {
        position: v3d(&v.position),
        velocity: v3d(&v.velocity),
        attitude: [v.attitude.w, v.attitude.i, v.attitude.j, v.attitude.k],
        angular_velocity: v3d(&v.angular_velocity),
        acceleration: v3d(&v.acceleration),
        motor_command: v.motor_command,
        on_ground: v.on_ground,
        motor_count: v.motor_count,
    }
    decode(s) {
        LawGroundTruth {
            position: to_v3d(&s.position),
            velocity: to_v3d(&s.velocity),
            attitude: Quatd::new(s.attitude[0], s.attitude[1], s.attitude[2], s.attitude[3]),
            angular_velocity: to_v3d(&s.angular_velocity),
            acceleration: to_v3d(&s.acceleration),
            on_ground: s.on_ground,
            motor_command: s.motor_command,
            motor_count: s.motor_count,
        }
    }
}

wire! {
    /// Filtered body rates (PX4 `vehicle_angular_velocity`).
    AngularVelocity("rtflight.v1.AngularVelocity", Some(Topic::AngularVelocity), "angular_velocity") carries LawAngularVelocity {
        /// Body rates FRD [rad/s].
        xyz: [f32; 3],
        /// Angular acceleration FRD [rad/s²].
        xyz_derivative: [f32; 3],
    }
    encode(v) { xyz: v3(&v.xyz), xyz_derivative: v3(&v.xyz_derivative) }
    decode(s) { LawAngularVelocity { xyz: to_v3(&s.xyz), xyz_derivative: to_v3(&s.xyz_derivative) } }
}

wire! {
    /// Attitude estimate (PX4 `vehicle_attitude`).
    Attitude("rtflight.v1.Attitude", Some(Topic::Attitude), "attitude") carries AttitudeEstimate {
        /// Body → NED quaternion (w, x, y, z).
        q: [f32; 4],
    }
    encode(v) { q: q4(&v.q) }
    decode(s) { AttitudeEstimate { q: to_q4(&s.q) } }
}

wire! {
    /// Local position estimate (PX4 `vehicle_local_position`).
    LocalPosition("rtflight.v2.LocalPosition", Some(Topic::LocalPosition), "local_position") carries LawLocal {
        /// Origin latitude [deg].
        ref_lat: f64,
        /// Origin longitude [deg].
        ref_lon: f64,
        /// Position NED [m].
        position: [f32; 3],
        /// Velocity NED [m/s].
        velocity: [f32; 3],
        /// Acceleration NED [m/s²].
        acceleration: [f32; 3],
        /// Heading [rad].
        heading: f32,
        /// Origin altitude AMSL [m].
        ref_alt: f32,
        /// Validity flags: xy, z, v_xy, v_z.
        valid: [bool; 4],
        /// Reset counters: xy, v_xy, z, v_z, heading (PX4 `*_reset_counter`).
        reset_counters: [u8; 5],
        /// The last resets' changes: xy [m], v_xy [m/s], z [m], v_z [m/s], heading [rad].
        reset_deltas: [f32; 7],
    }
    encode(v) {
        ref_lat: v.ref_lat,
        ref_lon: v.ref_lon,
        position: v3(&v.position),
        velocity: v3(&v.velocity),
        acceleration: v3(&v.acceleration),
        heading: v.heading,
        ref_alt: v.ref_alt,
        valid: [v.xy_valid, v.z_valid, v.v_xy_valid, v.v_z_valid],
        reset_counters: {
            let r = &v.resets;
            [r.xy_counter, r.vxy_counter, r.z_counter, r.vz_counter, r.heading_counter]
        },
        reset_deltas: {
            let r = &v.resets;
            [
                r.delta_xy[0],
                r.delta_xy[1],
                r.delta_vxy[0],
                r.delta_vxy[1],
                r.delta_z,
                r.delta_vz,
                r.delta_heading,
            ]
        },
    }
    decode(s) {
        LawLocal {
            position: to_v3(&s.position),
            velocity: to_v3(&s.velocity),
            acceleration: to_v3(&s.acceleration),
            heading: s.heading,
            xy_valid: s.valid[0],
            z_valid: s.valid[1],
            v_xy_valid: s.valid[2],
            v_z_valid: s.valid[3],
            ref_lat: s.ref_lat,
            ref_lon: s.ref_lon,
            ref_alt: s.ref_alt,
            resets: LawResets {
                xy_counter: s.reset_counters[0],
                delta_xy: [s.reset_deltas[0], s.reset_deltas[1]],
                vxy_counter: s.reset_counters[1],
                delta_vxy: [s.reset_deltas[2], s.reset_deltas[3]],
                z_counter: s.reset_counters[2],
                delta_z: s.reset_deltas[4],
                vz_counter: s.reset_counters[3],
                delta_vz: s.reset_deltas[5],
                heading_counter: s.reset_counters[4],
                delta_heading: s.reset_deltas[6],
            },
        }
    }
}

wire! {
    /// Global position estimate (PX4 `vehicle_global_position`).
    GlobalPosition("rtflight.v1.GlobalPosition", Some(Topic::GlobalPosition), "global_position") carries LawGlobal {
        /// Latitude [deg].
        lat: f64,
        /// Longitude [deg].
        lon: f64,
        /// Altitude AMSL [m].
        alt: f32,
        /// Usable.
        valid: bool,
    }
    encode(v) { lat: v.lat, lon: v.lon, alt: v.alt, valid: v.valid }
    decode(s) { LawGlobal { lat: s.lat, lon: s.lon, alt: s.alt, valid: s.valid } }
}

wire! {
    /// Arming, mode, land detection, mission progress.
    VehicleStatus("rtflight.v3.VehicleStatus", Some(Topic::VehicleStatus), "vehicle_status") carries LawVehicleStatus {
        /// Mission item being flown.
        mission_current: u16,
        /// Mission items.
        mission_count: u16,
        /// Mission item completions (a jump's loop counts its items again).
        mission_reached: u16,
        /// Index of the item completed last (`u16::MAX`: none yet).
        mission_last_reached: u16,
        /// `FlightMode as u8`.
        mode: u8,
        /// Armed. SAFETY-CRITICAL.
        armed: bool,
        /// A failsafe forced the mode.
        failsafe: bool,
        /// Land detector: ground contact, maybe landed, landed.
        land: [bool; 3],
        /// Every item done.
        mission_finished: bool,
        /// Mission completed.
        mission_completed: bool,
        /// Home set.
        home_valid: bool,
        /// Pre-arm checks pass.
        armable: bool,
        /// `CommandResult as u8` of the last command.
        command_result: u8,
        /// Sequence number of the last command.
        command_sequence: u32,
        /// Identity of the mission flown.
        mission_id: u32,
        /// Home altitude AMSL [m].
        home_alt: f32,
        /// Home, local NED [m].
        home_position: [f32; 3],
        /// Home latitude [deg].
        home_lat: f64,
        /// Home longitude [deg].
        home_lon: f64,
        /// Identity of the geofence and rally points loaded.
        fence_id: u32,
        /// Geofence bounds broken: distance to home, altitude, the fence's regions.
        geofence: [bool; 3],
    }
    encode(v) {
        mission_current: v.mission.current,
        mission_count: v.mission.count,
        mission_reached: v.mission.reached,
        mission_last_reached: v.mission.last_reached,
        mode: v.mode as u8,
        armed: v.armed,
        failsafe: v.failsafe,
        land: [v.land.ground_contact, v.land.maybe_landed, v.land.landed],
        mission_finished: v.mission.finished,
        mission_completed: v.mission_completed,
        home_valid: v.home.valid,
        armable: v.armable,
        command_result: v.command.result as u8,
        command_sequence: v.command.sequence,
        mission_id: v.mission_id,
        home_alt: v.home.alt,
        home_position: v3(&v.home.position),
        home_lat: v.home.lat,
        home_lon: v.home.lon,
        fence_id: v.fence_id,
        geofence: [v.geofence.distance_to_home, v.geofence.altitude, v.geofence.fence],
    }
    decode(s) {
        LawVehicleStatus {
            armed: s.armed,
            mode: FlightMode::try_from(s.mode)?,
            failsafe: s.failsafe,
            land: LandDetected { ground_contact: s.land[0], maybe_landed: s.land[1], landed: s.land[2] },
            mission: MissionProgress {
                current: s.mission_current,
                count: s.mission_count,
                reached: s.mission_reached,
                last_reached: s.mission_last_reached,
                finished: s.mission_finished,
            },
            mission_completed: s.mission_completed,
            mission_id: s.mission_id,
            home: HomePosition {
                valid: s.home_valid,
                position: to_v3(&s.home_position),
                lat: s.home_lat,
                lon: s.home_lon,
                alt: s.home_alt,
            },
            command: CommandOutcome {
                sequence: s.command_sequence,
                result: CommandResult::try_from(s.command_result)?,
            },
            armable: s.armable,
            geofence: rtflight_laws::mission::geofence::Breach {
                distance_to_home: s.geofence[0],
                altitude: s.geofence[1],
                fence: s.geofence[2],
            },
            fence_id: s.fence_id,
        }
    }
}

/// One position setpoint of the triplet, on the wire.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.PositionSetpointEntry")]
pub struct PositionSetpointEntry {
    /// Latitude [deg].
    pub lat: f64,
    /// Longitude [deg].
    pub lon: f64,
    /// Local NED [m].
    pub position: [f32; 3],
    /// Altitude AMSL [m].
    pub alt: f32,
    /// Heading [rad].
    pub yaw: f32,
    /// Acceptance radius [m].
    pub acceptance_radius: f32,
    /// Cruise speed [m/s].
    pub cruise_speed: f32,
    /// In use.
    pub valid: bool,
    /// `SetpointKind as u8`.
    pub kind: u8,
}

fn entry(p: &LawPositionSetpoint) -> PositionSetpointEntry {
    PositionSetpointEntry {
        lat: p.lat,
        lon: p.lon,
        position: v3(&p.position),
        alt: p.alt,
        yaw: p.yaw,
        acceptance_radius: p.acceptance_radius,
        cruise_speed: p.cruise_speed,
        valid: p.valid,
        kind: p.kind as u8,
    }
}

fn from_entry(e: &PositionSetpointEntry) -> Result<LawPositionSetpoint, crate::UnknownByte> {
    Ok(LawPositionSetpoint {
        valid: e.valid,
        kind: SetpointKind::try_from(e.kind)?,
        position: to_v3(&e.position),
        lat: e.lat,
        lon: e.lon,
        alt: e.alt,
        yaw: e.yaw,
        acceptance_radius: e.acceptance_radius,
        cruise_speed: e.cruise_speed,
    })
}

wire! {
    /// Mission setpoint triplet.
    PositionSetpoint("rtflight.v1.PositionSetpointTriplet", Some(Topic::PositionSetpoint), "position_setpoint") carries PositionSetpointTriplet {
        /// Previous, current, next.
        entries: [PositionSetpointEntry; 3],
    }
    encode(v) { entries: [entry(&v.previous), entry(&v.current), entry(&v.next)] }
    decode(s) {
        PositionSetpointTriplet {
            previous: from_entry(&s.entries[0])?,
            current: from_entry(&s.entries[1])?,
            next: from_entry(&s.entries[2])?,
        }
    }
}

wire! {
    /// Attitude setpoint (PX4 `vehicle_attitude_setpoint`).
    AttitudeSetpoint("rtflight.v1.AttitudeSetpoint", Some(Topic::AttitudeSetpoint), "attitude_setpoint") carries LawAttitudeSetpoint {
        /// Desired attitude (w, x, y, z).
        q_d: [f32; 4],
        /// Thrust, body FRD.
        thrust_body: [f32; 3],
        /// Yaw rate feed-forward [rad/s].
        yaw_sp_move_rate: f32,
    }
    encode(v) { q_d: q4(&v.q_d), thrust_body: v3(&v.thrust_body), yaw_sp_move_rate: v.yaw_sp_move_rate }
    decode(s) {
        LawAttitudeSetpoint { q_d: to_q4(&s.q_d), thrust_body: to_v3(&s.thrust_body), yaw_sp_move_rate: s.yaw_sp_move_rate }
    }
}

/// The position loop's executed setpoint (PX4 `vehicle_local_position_setpoint`): for logs
/// and tools, no stage reads it, so it is outside the schedule; its service allows the
/// logger's queue as the data topics' do.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.LocalPositionSetpoint")]
pub struct LocalPositionSetpoint {
    /// Common header.
    pub header: Header,
    /// Position setpoint, NED [m] (NaN where uncommitted).
    pub position: [f32; 3],
    /// Velocity setpoint, NED [m/s].
    pub velocity: [f32; 3],
    /// Acceleration setpoint, NED [m/s²].
    pub acceleration: [f32; 3],
    /// Thrust vector, NED.
    pub thrust: [f32; 3],
    /// Yaw setpoint [rad].
    pub yaw: f32,
    /// Yaw-rate setpoint [rad/s].
    pub yawspeed: f32,
}

impl Wire for LocalPositionSetpoint {
    type Value = rtflight_laws::control::position_control::LocalPositionSetpoint;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "local_position_setpoint";
    const SHAPE: crate::Shape = crate::Shape::TOPIC;
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, v: &Self::Value) -> Self {
        Self {
            header,
            position: v3(&v.position),
            velocity: v3(&v.velocity),
            acceleration: v3(&v.acceleration),
            thrust: v3(&v.thrust),
            yaw: v.yaw,
            yawspeed: v.yawspeed,
        }
    }
    fn decode(&self) -> Result<Self::Value, crate::UnknownByte> {
        Ok(Self::Value {
            position: to_v3(&self.position),
            velocity: to_v3(&self.velocity),
            acceleration: to_v3(&self.acceleration),
            thrust: to_v3(&self.thrust),
            yaw: self.yaw,
            yawspeed: self.yawspeed,
        })
    }
}

/// The estimator's report of itself (PX4 `estimator_status`, `estimator_innovations`,
/// `estimator_states`): for logs and tools, no stage reads it, so it is outside the schedule
/// like [`LocalPositionSetpoint`].
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v2.EstimatorStatus")]
pub struct EstimatorStatus {
    /// Common header.
    pub header: Header,
    /// States (quaternion, velocity, position, gyro bias, accelerometer bias, earth and body
    /// field); NaN where the filter has none.
    pub states: [f32; rtflight_laws::estimation::status::STATE_COUNT],
    /// Error-state variances; NaN where the filter has none.
    pub variances: [f32; rtflight_laws::estimation::status::VARIANCE_COUNT],
    /// Covariance of [position; velocity], upper triangle row by row.
    pub pos_vel_covariance: [f32; 21],
    /// Test ratios: GPS position, GPS velocity, GPS height, baro, mag.
    pub test_ratios: [f32; 5],
    /// Innovations: GPS north, east, down position; GPS north, east, down velocity; baro;
    /// mag x, y, z; heading.
    pub innovations: [f32; 11],
    /// The IMU vote's filtered inconsistencies: gyros [rad/s], then accelerometers [m/s²].
    pub imu_inconsistency: [f32; 6],
    /// The IMU vote's failovers so far: gyro, accelerometer.
    pub imu_switches: [u32; 2],
    /// 0 complementary, 1 EKF.
    pub filter: u8,
    /// GPS is being fused.
    pub gps_fusing: bool,
    /// IMUs on the vehicle.
    pub imu_count: u8,
    /// The gyro and the accelerometer in use (from 0).
    pub imu_selected: [u8; 2],
    /// Each gyro's, then each accelerometer's state: 0 healthy, else `Unhealthy as u8`.
    pub imu_health: [u8; 6],
    /// Reserved, zero (the struct ends on its alignment: no padding).
    pub reserved: [u8; 5],
}

impl Wire for EstimatorStatus {
    type Value = rtflight_laws::estimation::status::EstimatorStatus;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "estimator_status";
    const SHAPE: crate::Shape = crate::Shape::TOPIC;
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, v: &Self::Value) -> Self {
        let r = &v.test_ratios;
        let i = &v.innovations;
        Self {
            header,
            states: v.states,
            variances: v.variances,
            pos_vel_covariance: v.pos_vel_covariance,
            test_ratios: [r.gps_pos, r.gps_vel, r.gps_hgt, r.baro, r.mag],
            innovations: [
                i.gps_hpos[0],
                i.gps_hpos[1],
                i.gps_vpos,
                i.gps_hvel[0],
                i.gps_hvel[1],
                i.gps_vvel,
                i.baro_vpos,
                i.mag_field[0],
                i.mag_field[1],
                i.mag_field[2],
                i.heading,
            ],
            filter: match v.filter {
                EstimatorFilter::Complementary => 0,
                EstimatorFilter::Ekf => 1,
            },
            gps_fusing: v.gps_fusing,
            imu_inconsistency: {
                let u = &v.imu_vote;
                let [g0, g1, g2] = u.gyro_inconsistency;
                let [a0, a1, a2] = u.accel_inconsistency;
                [g0, g1, g2, a0, a1, a2]
            },
            imu_switches: v.imu_vote.switches,
            imu_count: v.imu_vote.count,
            imu_selected: [v.imu_vote.gyro_selected, v.imu_vote.accel_selected],
            imu_health: {
                let byte = |h: Option<Unhealthy>| h.map_or(0, |h| h as u8);
                let (g, a) = (v.imu_vote.gyro_health, v.imu_vote.accel_health);
                [g[0], g[1], g[2], a[0], a[1], a[2]].map(byte)
            },
            reserved: [0; 5],
        }
    }
    fn decode(&self) -> Result<Self::Value, crate::UnknownByte> {
        use rtflight_laws::estimation::status::{Innovations, TestRatios};
        let filter = match self.filter {
            0 => EstimatorFilter::Complementary,
            1 => EstimatorFilter::Ekf,
            byte => {
                return Err(crate::UnknownByte {
                    what: "estimator filter",
                    byte,
                });
            }
        };
        let [gps_pos, gps_vel, gps_hgt, baro, mag] = self.test_ratios;
        let i = &self.innovations;
        if usize::from(self.imu_count) > MAX_IMUS {
            return Err(crate::UnknownByte {
                what: "IMU count",
                byte: self.imu_count,
            });
        }
        let mut health = [None; 6];
        for (h, byte) in health.iter_mut().zip(self.imu_health) {
            *h = match byte {
                0 => None,
                b => Some(Unhealthy::try_from(b)?),
            };
        }
        let c = &self.imu_inconsistency;
        let imu_vote = ImuVoteReport {
            count: self.imu_count,
            gyro_selected: self.imu_selected[0],
            accel_selected: self.imu_selected[1],
            gyro_health: [health[0], health[1], health[2]],
            accel_health: [health[3], health[4], health[5]],
            gyro_inconsistency: [c[0], c[1], c[2]],
            accel_inconsistency: [c[3], c[4], c[5]],
            switches: self.imu_switches,
        };
        Ok(Self::Value {
            filter,
            test_ratios: TestRatios {
                gps_pos,
                gps_vel,
                gps_hgt,
                baro,
                mag,
            },
            innovations: Innovations {
                gps_hpos: [i[0], i[1]],
                gps_vpos: i[2],
                gps_hvel: [i[3], i[4]],
                gps_vvel: i[5],
                baro_vpos: i[6],
                mag_field: [i[7], i[8], i[9]],
                heading: i[10],
            },
            states: self.states,
            variances: self.variances,
            pos_vel_covariance: self.pos_vel_covariance,
            gps_fusing: self.gps_fusing,
            imu_vote,
        })
    }
}

wire! {
    /// Torque and thrust setpoints.
    TorqueThrustSetpoint("rtflight.v1.TorqueThrustSetpoint", Some(Topic::TorqueThrustSetpoint), "torque_thrust_setpoint") carries LawTorqueThrust {
        /// Normalised torque FRD.
        torque: [f32; 3],
        /// Normalised thrust FRD.
        thrust: [f32; 3],
    }
    encode(v) { torque: v3(&v.torque), thrust: v3(&v.thrust) }
    decode(s) { LawTorqueThrust { torque: to_v3(&s.torque), thrust: to_v3(&s.thrust) } }
}

fn saturation_code(s: ActuatorSaturation) -> u8 {
    match s {
        ActuatorSaturation::Ok => 0,
        ActuatorSaturation::Upper => 1,
        ActuatorSaturation::Lower => 2,
    }
}

fn saturation_from(code: u8) -> ActuatorSaturation {
    match code {
        1 => ActuatorSaturation::Upper,
        2 => ActuatorSaturation::Lower,
        _ => ActuatorSaturation::Ok,
    }
}

wire! {
    /// Allocator status (PX4 `control_allocator_status`).
    AllocatorStatus("rtflight.v1.AllocatorStatus", Some(Topic::AllocatorStatus), "allocator_status") carries LawAllocatorStatus {
        /// Allocated torque.
        allocated_torque: [f32; 3],
        /// Allocated thrust.
        allocated_thrust: [f32; 3],
        /// Unallocated torque.
        unallocated_torque: [f32; 3],
        /// Unallocated thrust.
        unallocated_thrust: [f32; 3],
        /// Per actuator: 0 ok, 1 upper, 2 lower.
        actuator_saturation: [u8; MAX_ROTORS],
        /// Torque achieved.
        torque_setpoint_achieved: bool,
        /// Thrust achieved.
        thrust_setpoint_achieved: bool,
        /// A non-finite input was replaced by 0.
        control_sanitized: bool,
    }
    encode(v) {
        allocated_torque: v3(&v.allocated_torque),
        allocated_thrust: v3(&v.allocated_thrust),
        unallocated_torque: v3(&v.unallocated_torque),
        unallocated_thrust: v3(&v.unallocated_thrust),
        actuator_saturation: v.actuator_saturation.map(saturation_code),
        torque_setpoint_achieved: v.torque_setpoint_achieved,
        thrust_setpoint_achieved: v.thrust_setpoint_achieved,
        control_sanitized: v.control_sanitized,
    }
    decode(s) {
        LawAllocatorStatus {
            allocated_torque: to_v3(&s.allocated_torque),
            allocated_thrust: to_v3(&s.allocated_thrust),
            unallocated_torque: to_v3(&s.unallocated_torque),
            unallocated_thrust: to_v3(&s.unallocated_thrust),
            torque_setpoint_achieved: s.torque_setpoint_achieved,
            thrust_setpoint_achieved: s.thrust_setpoint_achieved,
            actuator_saturation: s.actuator_saturation.map(saturation_from),
            control_sanitized: s.control_sanitized,
        }
    }
}

wire! {
    /// Normalised motor commands (PX4 `actuator_motors`).
    MotorCommands("rtflight.v1.MotorCommands", Some(Topic::MotorCommands), "motor_commands") carries LawMotorCommands {
        /// Per motor ∈ [0, 1].
        control: [f32; MAX_ROTORS],
        /// Number of motors.
        count: u8,
    }
    encode(v) { control: v.control, count: v.count }
    decode(s) { LawMotorCommands { control: s.control, count: s.count } }
}

wire! {
    /// ESC outputs (PX4 `actuator_outputs`).
    ActuatorOutputs("rtflight.v1.ActuatorOutputs", Some(Topic::ActuatorOutputs), "actuator_outputs") carries LawActuatorOutputs {
        /// Pulse widths [µs].
        pwm_us: [u16; MAX_ROTORS],
        /// Armed.
        armed: bool,
        /// Disarmed values because an input went stale.
        failsafe: bool,
        /// Channels.
        count: u8,
    }
    encode(v) { pwm_us: v.pwm_us, armed: v.armed, failsafe: v.failsafe, count: v.count }
    decode(s) { LawActuatorOutputs { armed: s.armed, failsafe: s.failsafe, pwm_us: s.pwm_us, count: s.count } }
}

wire! {
    /// A command from the operator.
    OperatorCommand("rtflight.v3.OperatorCommand", None, "operator_command") carries LawOperatorCommand {
        /// Sequence number.
        sequence: u32,
        /// Arm.
        arm: bool,
        /// Start the mission.
        start_mission: bool,
        /// Land.
        land: bool,
        /// Disarm.
        disarm: bool,
        /// Served now or refused (a ground station's).
        immediate: bool,
        /// Forced arm or disarm.
        force: bool,
        /// Take off.
        takeoff: bool,
        /// Return to launch.
        return_to_launch: bool,
        /// Hold.
        hold: bool,
        /// Takeoff altitude above home [m]; NaN = MIS_TAKEOFF_ALT.
        takeoff_altitude: f32,
        /// Mission item to make current; −1: none.
        set_current: i32,
        /// Go to a point and hold.
        reposition: bool,
        /// New cruise speed [m/s] (0: the default; NaN: no change).
        cruise_speed: f32,
        /// Reposition altitude AMSL [m] (NaN: current).
        reposition_alt: f32,
        /// Reposition heading [rad] (NaN: current).
        reposition_yaw: f32,
        /// Reposition latitude [deg] (NaN: current).
        reposition_lat: f64,
        /// Reposition longitude [deg] (NaN: current).
        reposition_lon: f64,
        /// Fly the offboard setpoint stream.
        offboard: bool,
    }
    encode(v) {
        sequence: v.sequence, arm: v.arm, start_mission: v.start_mission, land: v.land, disarm: v.disarm,
        immediate: v.immediate, force: v.force, takeoff: v.takeoff, return_to_launch: v.return_to_launch,
        hold: v.hold, takeoff_altitude: v.takeoff_altitude, set_current: v.set_current,
        reposition: v.reposition, cruise_speed: v.cruise_speed, reposition_alt: v.reposition_alt,
        reposition_yaw: v.reposition_yaw, reposition_lat: v.reposition_lat, reposition_lon: v.reposition_lon,
        offboard: v.offboard,
    }
    decode(s) {
        LawOperatorCommand {
            sequence: s.sequence, arm: s.arm, start_mission: s.start_mission, land: s.land, disarm: s.disarm,
            immediate: s.immediate, force: s.force, takeoff: s.takeoff, return_to_launch: s.return_to_launch,
            hold: s.hold, takeoff_altitude: s.takeoff_altitude, set_current: s.set_current,
            reposition: s.reposition, cruise_speed: s.cruise_speed, reposition_alt: s.reposition_alt,
            reposition_yaw: s.reposition_yaw, reposition_lat: s.reposition_lat, reposition_lon: s.reposition_lon,
            offboard: s.offboard,
        }
    }
}

wire! {
    /// A companion program's offboard setpoint, local NED (from the ground-station endpoint;
    /// the commander judges the stream's life, the position and attitude stages fly it).
    OffboardSetpoint("rtflight.v1.OffboardSetpoint", None, "offboard_setpoint") carries LawOffboardSetpoint {
        /// Position [m] (NaN: unset).
        position: [f32; 3],
        /// Velocity [m/s].
        velocity: [f32; 3],
        /// Acceleration [m/s²].
        acceleration: [f32; 3],
        /// Attitude quaternion (w, x, y, z).
        attitude: [f32; 4],
        /// Body rates [rad/s].
        body_rates: [f32; 3],
        /// Normalised body thrust.
        thrust_body: [f32; 3],
        /// Heading [rad].
        yaw: f32,
        /// Yaw rate [rad/s].
        yawspeed: f32,
        /// Sequence of the endpoint's accepted setpoints.
        sequence: u32,
        /// `OffboardControl` byte.
        control: u8,
        /// Reserved, zero.
        reserved: [u8; 3],
    }
    encode(v) {
        position: v3(&v.position), velocity: v3(&v.velocity), acceleration: v3(&v.acceleration),
        attitude: q4(&v.attitude), body_rates: v3(&v.body_rates), thrust_body: v3(&v.thrust_body),
        yaw: v.yaw, yawspeed: v.yawspeed, sequence: v.sequence, control: v.control as u8, reserved: [0; 3],
    }
    decode(s) {
        LawOffboardSetpoint {
            sequence: s.sequence,
            control: OffboardControl::try_from(s.control)?,
            position: to_v3(&s.position), velocity: to_v3(&s.velocity), acceleration: to_v3(&s.acceleration),
            yaw: s.yaw, yawspeed: s.yawspeed, attitude: to_q4(&s.attitude), body_rates: to_v3(&s.body_rates),
            thrust_body: to_v3(&s.thrust_body),
        }
    }
}

/// Every topic the flight logger takes, named once: the in-process reference's `TopicStore`
/// field it fills, and its payload. `$callback!` is called with the list — the logger's
/// receive queues and its samples waiting to be logged are both made from it — so a topic
/// added here is received and logged with no other code, and a scheduled topic left out does
/// not compile (the assertion below it).
#[macro_export]
macro_rules! with_logged_topics {
    ($callback:ident) => {
        $callback! {
            imu: $crate::Imu,
            baro: $crate::Baro,
            mag: $crate::Mag,
            gps: $crate::Gps,
            truth: $crate::GroundTruth,
            angular_velocity: $crate::AngularVelocity,
            attitude: $crate::Attitude,
            local_position: $crate::LocalPosition,
            global_position: $crate::GlobalPosition,
            status: $crate::VehicleStatus,
            setpoint: $crate::PositionSetpoint,
            attitude_setpoint: $crate::AttitudeSetpoint,
            torque_thrust: $crate::TorqueThrustSetpoint,
            allocator_status: $crate::AllocatorStatus,
            motors: $crate::MotorCommands,
            outputs: $crate::ActuatorOutputs,
            local_setpoint: $crate::LocalPositionSetpoint,
            estimator_status: $crate::EstimatorStatus,
        }
    };
}

/// The payloads' topics, in the order of [`with_logged_topics!`].
macro_rules! logged_topic_list {
    ($($field:ident: $wire:ty),* $(,)?) => {
        [$(<$wire as $crate::Wire>::TOPIC),*]
    };
}

/// Whether `logged` holds `topic`.
const fn holds(logged: &[Option<Topic>], topic: Topic) -> bool {
    let mut i = 0;
    while i < logged.len() {
        if let Some(t) = logged[i]
            && t as u8 == topic as u8
        {
            return true;
        }
        i += 1;
    }
    false
}

// Forgetting the logger for a new topic fails to compile, here, instead of silently not
// logging it.
const _: () = {
    let logged = with_logged_topics!(logged_topic_list);
    let mut i = 0;
    while i < Topic::COUNT {
        assert!(
            holds(&logged, Topic::ALL[i]),
            "a scheduled topic is missing from with_logged_topics!: the flight logger would not receive it"
        );
        i += 1;
    }
};

#[cfg(test)]
mod logged_topics_tests {
    use crate::Wire;
    use rtflight_laws::schedule::Topic;

    macro_rules! topics_of {
        ($($field:ident: $wire:ty),* $(,)?) => {
            [$(<$wire as Wire>::TOPIC),*]
        };
    }

    #[test]
    fn every_scheduled_topic_is_logged() {
        let logged = with_logged_topics!(topics_of);
        for topic in Topic::ALL {
            assert!(
                logged.contains(&Some(topic)),
                "{topic} is not in with_logged_topics!: the flight logger would not receive it"
            );
        }
    }
}
