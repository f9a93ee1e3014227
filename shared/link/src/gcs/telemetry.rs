//! What a ground station sees (mavlink-reference.md §4.2): the telemetry messages built from
//! the stack's state, and the per-link stream table that SET_MESSAGE_INTERVAL edits. Pure:
//! the state and the time are arguments.

use super::commands::custom_mode;
use crate::messages;
use mavlink::dialects::common::{
    ATTITUDE_QUATERNION_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA,
    GpsFixType, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA, MISSION_CURRENT_DATA, MavAutopilot,
    MavLandedState, MavMessage, MavModeFlag, MavState, MavSysStatusSensor,
    MavSysStatusSensorExtended, MavType, MavVtolState, MissionState, SYS_STATUS_DATA, VFR_HUD_DATA,
};
use rtflight_laws::estimation::{GlobalPosition, LocalPosition};
use rtflight_laws::math::{Quat, Vec3};
use rtflight_laws::model::GpsSample;
use rtflight_laws::stages::{FlightMode, VehicleStatus};

/// MAVLink message ids of the streams.
pub mod id {
    /// HEARTBEAT.
    pub const HEARTBEAT: u32 = 0;
    /// SYS_STATUS.
    pub const SYS_STATUS: u32 = 1;
    /// GPS_RAW_INT.
    pub const GPS_RAW_INT: u32 = 24;
    /// ATTITUDE_QUATERNION.
    pub const ATTITUDE_QUATERNION: u32 = 31;
    /// LOCAL_POSITION_NED.
    pub const LOCAL_POSITION_NED: u32 = 32;
    /// GLOBAL_POSITION_INT.
    pub const GLOBAL_POSITION_INT: u32 = 33;
    /// MISSION_CURRENT.
    pub const MISSION_CURRENT: u32 = 42;
    /// VFR_HUD.
    pub const VFR_HUD: u32 = 74;
    /// AUTOPILOT_VERSION.
    pub const AUTOPILOT_VERSION: u32 = 148;
    /// HOME_POSITION.
    pub const HOME_POSITION: u32 = 242;
    /// EXTENDED_SYS_STATE.
    pub const EXTENDED_SYS_STATE: u32 = 245;
    /// PROTOCOL_VERSION.
    pub const PROTOCOL_VERSION: u32 = 300;
}

/// Default stream rates [Hz] (PX4's `normal` link profile, `mavlink_main.cpp`).
pub const DEFAULT_STREAMS: &[(u32, f32)] = &[
    (id::HEARTBEAT, 1.0),
    (id::SYS_STATUS, 1.0),
    (id::EXTENDED_SYS_STATE, 1.0),
    (id::ATTITUDE_QUATERNION, 10.0),
    (id::GLOBAL_POSITION_INT, 5.0),
    (id::LOCAL_POSITION_NED, 5.0),
    (id::GPS_RAW_INT, 2.0),
    (id::HOME_POSITION, 0.5),
    (id::VFR_HUD, 4.0),
    (id::MISSION_CURRENT, 1.0),
];

/// Fastest stream rate a ground station may ask for [Hz].
pub const MAX_RATE_HZ: f32 = 100.0;

/// Per-link stream table.
#[derive(Debug, Clone)]
pub struct Streams {
    /// (message id, interval [ns], 0 = off, next due [ns]).
    entries: Vec<(u32, u64, u64)>,
}

impl Default for Streams {
    fn default() -> Self {
        Self::new()
    }
}

fn interval_ns(hz: f32) -> u64 {
    (1e9 / f64::from(hz)) as u64
}

impl Streams {
    /// The default streams.
    pub fn new() -> Self {
        Self {
            entries: DEFAULT_STREAMS
                .iter()
                .map(|(id, hz)| (*id, interval_ns(*hz), 0))
                .collect(),
        }
    }

    /// SET_MESSAGE_INTERVAL: `interval_us` −1 stops the stream, 0 restores the default, else
    /// the interval (at most [`MAX_RATE_HZ`]). `false` if `message` is not a stream here.
    pub fn set_interval(&mut self, message: u32, interval_us: i32) -> bool {
        let Some(default) = DEFAULT_STREAMS.iter().find(|(id, _)| *id == message) else {
            return false;
        };
        let interval = match interval_us {
            -1 => 0,
            0 => interval_ns(default.1),
            us if us > 0 => (us as u64 * 1000).max(interval_ns(MAX_RATE_HZ)),
            _ => return false,
        };
        if let Some(e) = self.entries.iter_mut().find(|e| e.0 == message) {
            e.1 = interval;
            e.2 = 0;
        }
        true
    }

    /// The interval of `message` [ns] (0: off).
    pub fn interval_ns(&self, message: u32) -> Option<u64> {
        self.entries.iter().find(|e| e.0 == message).map(|e| e.1)
    }

    /// The streams due at `now_ns` (each then scheduled one interval on, without drift
    /// accumulating over a late loop).
    pub fn due(&mut self, now_ns: u64, out: &mut Vec<u32>) {
        for (id, interval, next) in &mut self.entries {
            if *interval == 0 || now_ns < *next {
                continue;
            }
            out.push(*id);
            *next = if *next == 0 || now_ns - *next > *interval {
                now_ns + *interval
            } else {
                *next + *interval
            };
        }
    }
}

/// The stack's state as the endpoint last read it.
#[derive(Debug, Clone, Copy, Default)]
pub struct VehicleView {
    /// Commander status.
    pub status: Option<VehicleStatus>,
    /// Local position estimate.
    pub local: Option<LocalPosition>,
    /// Global position estimate.
    pub global: Option<GlobalPosition>,
    /// Attitude estimate (body FRD → NED).
    pub attitude: Option<Quat>,
    /// Body rates [rad/s].
    pub rates: Option<Vec3>,
    /// Last GPS fix.
    pub gps: Option<GpsSample>,
    /// Collective thrust [0, 1].
    pub thrust: Option<f32>,
    /// The supervisor gave up on a role (the stack is not whole).
    pub stack_degraded: bool,
    /// Mission identity (opaque id) of the mission the GCS downloads.
    pub mission_id: u32,
    /// MAV_CMD of the mission item being flown.
    pub current_command: Option<u16>,
}

/// What the HEARTBEAT's system status says: standby on the ground, active armed, critical in
/// a failsafe, emergency once the stack is not whole.
pub fn system_status(view: &VehicleView) -> MavState {
    match view.status {
        _ if view.stack_degraded => MavState::MAV_STATE_EMERGENCY,
        Some(s) if s.failsafe && s.armed => MavState::MAV_STATE_CRITICAL,
        Some(s) if s.armed => MavState::MAV_STATE_ACTIVE,
        Some(_) => MavState::MAV_STATE_STANDBY,
        None => MavState::MAV_STATE_BOOT,
    }
}

/// Our HEARTBEAT: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC, PX4 custom mode, AUTO enabled,
/// SAFETY_ARMED only when armed.
pub fn heartbeat(view: &VehicleView) -> MavMessage {
    let status = view.status.unwrap_or_default();
    let mut m = messages::heartbeat(
        MavType::MAV_TYPE_QUADROTOR,
        MavAutopilot::MAV_AUTOPILOT_GENERIC,
        status.armed,
        custom_mode(status.mode),
        system_status(view),
    );
    if let MavMessage::HEARTBEAT(h) = &mut m {
        h.base_mode |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    }
    m
}

fn deg_e7(deg: f64) -> i32 {
    if deg.is_finite() {
        (deg * 1e7).round() as i32
    } else {
        0
    }
}

fn mm(m: f32) -> i32 {
    if m.is_finite() {
        (f64::from(m) * 1000.0).round() as i32
    } else {
        0
    }
}

fn cm_s(v: f32) -> i16 {
    if v.is_finite() {
        (v * 100.0).round().clamp(-32767.0, 32767.0) as i16
    } else {
        0
    }
}

fn heading_cdeg(yaw: f32) -> u16 {
    if !yaw.is_finite() {
        return u16::MAX;
    }
    let deg = yaw.to_degrees().rem_euclid(360.0);
    ((deg * 100.0).round() as u16) % 36000
}

fn home_alt(view: &VehicleView) -> Option<f32> {
    let s = view.status?;
    if s.home.valid {
        Some(s.home.alt)
    } else {
        view.local.map(|l| l.ref_alt).filter(|a| a.is_finite())
    }
}

/// The message with id `message`, if it can be built from `view` now (`time_boot_ms` since
/// the endpoint started).
pub fn build(
    message: u32,
    view: &VehicleView,
    time_boot_ms: u32,
    drop_rate: u16,
) -> Option<MavMessage> {
    match message {
        id::HEARTBEAT => Some(heartbeat(view)),
        id::SYS_STATUS => {
            let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
            let sensors = sensors | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            let mut health = sensors;
            if !view.gps.is_some_and(|g| g.fix_3d) {
                health &= !MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
            }
            // The pre-arm bit is what MAVSDK's `is_armable` reads.
            if !view.status.is_some_and(|s| s.armable || s.armed) {
                health &= !MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
            }
            if view.stack_degraded {
                health = MavSysStatusSensor::empty();
            }
            Some(MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: sensors,
                onboard_control_sensors_enabled: sensors,
                onboard_control_sensors_health: health,
                load: 0,
                // No battery model: unknown, as the protocol says.
                voltage_battery: u16::MAX,
                current_battery: -1,
                drop_rate_comm: drop_rate,
                errors_comm: 0,
                errors_count1: 0,
                errors_count2: 0,
                errors_count3: 0,
                errors_count4: 0,
                battery_remaining: -1,
                onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
                onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
                onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
            }))
        }
        id::ATTITUDE_QUATERNION => {
            let q = view.attitude?;
            let r = view.rates.unwrap_or_else(Vec3::zeros);
            Some(MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms,
                q1: q.w,
                q2: q.i,
                q3: q.j,
                q4: q.k,
                rollspeed: r.x,
                pitchspeed: r.y,
                yawspeed: r.z,
                repr_offset_q: [0.0; 4],
            }))
        }
        id::GLOBAL_POSITION_INT => {
            let g = view.global.filter(|g| g.valid)?;
            let l = view.local.unwrap_or_default();
            let relative = home_alt(view).map_or(0.0, |h| g.alt - h);
            Some(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms,
                lat: deg_e7(g.lat),
                lon: deg_e7(g.lon),
                alt: mm(g.alt),
                relative_alt: mm(relative),
                vx: cm_s(l.velocity.x),
                vy: cm_s(l.velocity.y),
                vz: cm_s(l.velocity.z),
                hdg: heading_cdeg(l.heading),
            }))
        }
        id::LOCAL_POSITION_NED => {
            let l = view.local.filter(|l| l.xy_valid && l.z_valid)?;
            Some(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms,
                x: l.position.x,
                y: l.position.y,
                z: l.position.z,
                vx: l.velocity.x,
                vy: l.velocity.y,
                vz: l.velocity.z,
            }))
        }
        id::GPS_RAW_INT => {
            let g = view.gps?;
            let speed = g.vel_ned.xy().norm();
            let cog = if speed > 0.1 {
                heading_cdeg(g.vel_ned.y.atan2(g.vel_ned.x))
            } else {
                u16::MAX
            };
            Some(MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: u64::from(time_boot_ms) * 1000,
                lat: deg_e7(g.lat),
                lon: deg_e7(g.lon),
                alt: mm(g.alt),
                eph: (g.eph * 100.0).clamp(0.0, 65534.0) as u16,
                epv: (g.epv * 100.0).clamp(0.0, 65534.0) as u16,
                vel: (speed * 100.0).clamp(0.0, 65534.0) as u16,
                cog,
                fix_type: if g.fix_3d {
                    GpsFixType::GPS_FIX_TYPE_3D_FIX
                } else {
                    GpsFixType::GPS_FIX_TYPE_NO_FIX
                },
                // The simulated receiver does not count satellites.
                satellites_visible: u8::MAX,
                alt_ellipsoid: 0,
                h_acc: (g.eph * 1000.0).max(0.0) as u32,
                v_acc: (g.epv * 1000.0).max(0.0) as u32,
                vel_acc: (g.s_variance * 1000.0).max(0.0) as u32,
                hdg_acc: 0,
                yaw: 0,
            }))
        }
        id::HOME_POSITION => {
            let s = view.status?;
            if !s.home.valid {
                return None;
            }
            Some(MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: deg_e7(s.home.lat),
                longitude: deg_e7(s.home.lon),
                altitude: mm(s.home.alt),
                x: s.home.position.x,
                y: s.home.position.y,
                z: s.home.position.z,
                q: [1.0, 0.0, 0.0, 0.0],
                approach_x: 0.0,
                approach_y: 0.0,
                approach_z: 0.0,
                time_usec: u64::from(time_boot_ms) * 1000,
            }))
        }
        id::EXTENDED_SYS_STATE => {
            let s = view.status?;
            // Armed on the ground is on the ground (the land detector needs a moment after
            // arming); the item being flown tells a mission's takeoff and landing.
            let landed_state = match s.mode {
                FlightMode::Standby | FlightMode::Ready => {
                    MavLandedState::MAV_LANDED_STATE_ON_GROUND
                }
                _ if s.land.landed => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                FlightMode::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                FlightMode::Land => MavLandedState::MAV_LANDED_STATE_LANDING,
                FlightMode::Mission if view.current_command == Some(22) => {
                    MavLandedState::MAV_LANDED_STATE_TAKEOFF
                }
                FlightMode::Mission if view.current_command == Some(21) => {
                    MavLandedState::MAV_LANDED_STATE_LANDING
                }
                _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
            };
            Some(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
                landed_state,
            }))
        }
        id::VFR_HUD => {
            let l = view.local?;
            let g = view.global.unwrap_or_default();
            let speed = l.velocity.xy().norm();
            Some(MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: speed,
                groundspeed: speed,
                alt: g.alt,
                climb: -l.velocity.z,
                heading: if l.heading.is_finite() {
                    l.heading.to_degrees().rem_euclid(360.0) as i16
                } else {
                    0
                },
                throttle: view
                    .thrust
                    .map_or(0, |t| (t.clamp(0.0, 1.0) * 100.0) as u16),
            }))
        }
        id::MISSION_CURRENT => {
            let s = view.status?;
            let m = s.mission;
            let state = if m.count == 0 {
                MissionState::MISSION_STATE_NO_MISSION
            } else if m.finished {
                MissionState::MISSION_STATE_COMPLETE
            } else if s.mode == FlightMode::Mission {
                MissionState::MISSION_STATE_ACTIVE
            } else if m.reached > 0 || m.current > 0 {
                MissionState::MISSION_STATE_PAUSED
            } else {
                MissionState::MISSION_STATE_NOT_STARTED
            };
            Some(MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
                // MAVSDK reads "finished" from seq == total.
                seq: m.current.min(m.count),
                total: m.count,
                mission_state: state,
                mission_mode: u8::from(s.mode == FlightMode::Mission),
                mission_id: view.mission_id,
                fence_id: 0,
                rally_points_id: 0,
            }))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtflight_laws::stages::{HomePosition, VehicleStatus};

    fn view(armed: bool, mode: FlightMode) -> VehicleView {
        VehicleView {
            status: Some(VehicleStatus {
                armed,
                mode,
                home: HomePosition {
                    valid: true,
                    position: Vec3::zeros(),
                    lat: 47.397742,
                    lon: 8.545594,
                    alt: 488.0,
                },
                ..VehicleStatus::default()
            }),
            global: Some(GlobalPosition {
                lat: 47.3978,
                lon: 8.5456,
                alt: 498.0,
                valid: true,
            }),
            local: Some(LocalPosition {
                position: Vec3::new(1.0, 2.0, -10.0),
                velocity: Vec3::new(1.0, 0.0, -0.5),
                acceleration: Vec3::zeros(),
                heading: -std::f32::consts::FRAC_PI_2,
                xy_valid: true,
                z_valid: true,
                v_xy_valid: true,
                v_z_valid: true,
                ref_lat: 47.397742,
                ref_lon: 8.545594,
                ref_alt: 488.0,
                resets: Default::default(),
            }),
            ..VehicleView::default()
        }
    }

    #[test]
    fn the_heartbeat_says_armed_only_when_armed_and_the_failsafe_state() {
        let MavMessage::HEARTBEAT(h) = heartbeat(&view(false, FlightMode::Standby)) else {
            panic!()
        };
        assert!(
            !h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
        assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
        let mut v = view(true, FlightMode::Land);
        if let Some(s) = v.status.as_mut() {
            s.failsafe = true;
        }
        let MavMessage::HEARTBEAT(h) = heartbeat(&v) else {
            panic!()
        };
        assert!(
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(h.system_status, MavState::MAV_STATE_CRITICAL);
        assert_eq!(h.custom_mode, (4 << 16) | (6 << 24));
        v.stack_degraded = true;
        let MavMessage::HEARTBEAT(h) = heartbeat(&v) else {
            panic!()
        };
        assert_eq!(h.system_status, MavState::MAV_STATE_EMERGENCY);
    }

    #[test]
    fn global_position_int_units_and_the_altitude_above_home() {
        let Some(MavMessage::GLOBAL_POSITION_INT(g)) = build(
            id::GLOBAL_POSITION_INT,
            &view(true, FlightMode::Mission),
            5,
            0,
        ) else {
            panic!()
        };
        assert_eq!((g.lat, g.lon), (473_978_000, 85_456_000));
        assert_eq!((g.alt, g.relative_alt), (498_000, 10_000));
        assert_eq!((g.vx, g.vz), (100, -50));
        assert_eq!(g.hdg, 27000, "west is 270°");
    }

    #[test]
    fn a_message_without_its_data_is_not_sent() {
        let v = VehicleView::default();
        for m in [
            id::GLOBAL_POSITION_INT,
            id::ATTITUDE_QUATERNION,
            id::HOME_POSITION,
            id::GPS_RAW_INT,
        ] {
            assert!(build(m, &v, 0, 0).is_none());
        }
        assert!(build(id::HEARTBEAT, &v, 0, 0).is_some());
    }

    #[test]
    fn set_message_interval_changes_stops_and_restores_a_stream() {
        let mut s = Streams::new();
        assert!(s.set_interval(id::ATTITUDE_QUATERNION, 20_000));
        assert_eq!(s.interval_ns(id::ATTITUDE_QUATERNION), Some(20_000_000));
        assert!(s.set_interval(id::ATTITUDE_QUATERNION, 1));
        assert_eq!(
            s.interval_ns(id::ATTITUDE_QUATERNION),
            Some(10_000_000),
            "capped at 100 Hz"
        );
        assert!(s.set_interval(id::VFR_HUD, -1));
        assert_eq!(s.interval_ns(id::VFR_HUD), Some(0));
        assert!(s.set_interval(id::VFR_HUD, 0));
        assert_eq!(s.interval_ns(id::VFR_HUD), Some(250_000_000));
        assert!(!s.set_interval(12345, 1000));
        let mut due = vec![];
        let mut n = 0;
        for t in 0..1000u64 {
            due.clear();
            s.due(t * 1_000_000, &mut due);
            n += due
                .iter()
                .filter(|m| **m == id::ATTITUDE_QUATERNION)
                .count();
        }
        assert_eq!(n, 100, "100 Hz over one second");
    }

    #[test]
    fn armed_on_the_ground_is_on_the_ground_and_a_mission_takeoff_is_a_takeoff() {
        let state = |v: &VehicleView| match build(id::EXTENDED_SYS_STATE, v, 0, 0) {
            Some(MavMessage::EXTENDED_SYS_STATE(e)) => e.landed_state,
            other => panic!("{other:?}"),
        };
        let v = view(true, FlightMode::Ready);
        assert_eq!(state(&v), MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        let mut v = view(true, FlightMode::Mission);
        v.current_command = Some(22);
        assert_eq!(state(&v), MavLandedState::MAV_LANDED_STATE_TAKEOFF);
        v.current_command = Some(16);
        assert_eq!(state(&v), MavLandedState::MAV_LANDED_STATE_IN_AIR);
        v.current_command = Some(21);
        assert_eq!(state(&v), MavLandedState::MAV_LANDED_STATE_LANDING);
    }

    #[test]
    fn sys_status_reports_the_pre_arm_checks_as_health() {
        let health = |v: &VehicleView| match build(id::SYS_STATUS, v, 0, 0) {
            Some(MavMessage::SYS_STATUS(s)) => s.onboard_control_sensors_health,
            other => panic!("{other:?}"),
        };
        let mut v = view(false, FlightMode::Standby);
        assert!(!health(&v).contains(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK));
        if let Some(s) = v.status.as_mut() {
            s.armable = true;
        }
        assert!(health(&v).contains(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK));
    }

    #[test]
    fn mission_current_reports_finished_as_seq_equal_to_total() {
        let mut v = view(true, FlightMode::Hold);
        if let Some(s) = v.status.as_mut() {
            s.mission.count = 4;
            s.mission.current = 4;
            s.mission.finished = true;
        }
        let Some(MavMessage::MISSION_CURRENT(m)) = build(id::MISSION_CURRENT, &v, 0, 0) else {
            panic!()
        };
        assert_eq!((m.seq, m.total), (4, 4));
        assert_eq!(m.mission_state, MissionState::MISSION_STATE_COMPLETE);
    }
}
