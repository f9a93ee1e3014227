//! Offboard setpoints, vehicle side: SET_POSITION_TARGET_LOCAL_NED,
//! SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET turned into one local-NED
//! [`OffboardSetpoint`], as PX4's `mavlink_receiver.cpp` reads them
//! (`handle_message_set_position_target_local_ned`, `_global_int`, `_set_attitude_target`):
//! each IGNORE bit makes its field NaN; a body-frame velocity is rotated by the heading and
//! a body-frame acceleration by the attitude; a global position is projected at the local
//! origin. Pure: the vehicle's frame is an argument. What the setpoint may ask is the law's
//! [`OffboardSetpoint::check`].

use mavlink::dialects::common::{
    AttitudeTargetTypemask as Att, MavFrame, PositionTargetTypemask as Pos,
    SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_GLOBAL_INT_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use num_traits::ToPrimitive;
use rtflight_laws::geo::MapProjection;
use rtflight_laws::math::{Quat, Vec3};
use rtflight_laws::mission::{OffboardControl, OffboardRefusal, OffboardSetpoint};
use rtflight_laws::stages::HomePosition;

/// What turning a setpoint into local NED needs of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleFrame {
    /// Heading [rad] (a body-frame velocity's rotation).
    pub heading: f32,
    /// Attitude, body FRD → NED (a body-frame acceleration's rotation).
    pub attitude: Quat,
    /// The local frame's origin: latitude, longitude [deg] and altitude AMSL [m].
    pub origin: Option<(f64, f64, f32)>,
    /// Home altitude AMSL [m] (a relative-altitude global setpoint's reference).
    pub home_alt: Option<f32>,
}

impl VehicleFrame {
    /// The frame from the vehicle's estimate and home (no origin before the first estimate).
    pub fn new(
        local: Option<&rtflight_laws::estimation::LocalPosition>,
        attitude: Option<Quat>,
        home: Option<&HomePosition>,
    ) -> Self {
        Self {
            heading: local.map_or(0.0, |l| l.heading),
            attitude: attitude.unwrap_or_else(Quat::identity),
            origin: local
                .filter(|l| l.ref_lat.is_finite() && l.ref_lon.is_finite())
                .map(|l| (l.ref_lat, l.ref_lon, l.ref_alt)),
            home_alt: home.filter(|h| h.valid).map(|h| h.alt),
        }
    }
}

const NAN3: Vec3 = Vec3::new(f32::NAN, f32::NAN, f32::NAN);

/// `v` with each component NaN whose IGNORE bit (of `bits`, the x, y, z ones) is set.
fn masked(v: Vec3, mask: Pos, bits: [Pos; 3]) -> Vec3 {
    Vec3::from_fn(|i, _| {
        if mask.contains(bits[i]) {
            f32::NAN
        } else {
            v[i]
        }
    })
}

fn any(mask: Pos, bits: [Pos; 3]) -> bool {
    bits.iter().any(|b| mask.contains(*b))
}

const POSITION: [Pos; 3] = [
    Pos::POSITION_TARGET_TYPEMASK_X_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_Y_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_Z_IGNORE,
];
const VELOCITY: [Pos; 3] = [
    Pos::POSITION_TARGET_TYPEMASK_VX_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_VY_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
];
const ACCELERATION: [Pos; 3] = [
    Pos::POSITION_TARGET_TYPEMASK_AX_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_AY_IGNORE,
    Pos::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
];

/// The heading and heading rate of a position target (their IGNORE bits).
fn yaw_of(mask: Pos, yaw: f32, yaw_rate: f32) -> (f32, f32) {
    let yaw = if mask.contains(Pos::POSITION_TARGET_TYPEMASK_YAW_IGNORE) {
        f32::NAN
    } else {
        yaw
    };
    let rate = if mask.contains(Pos::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) {
        f32::NAN
    } else {
        yaw_rate
    };
    (yaw, rate)
}

fn acceleration_of(mask: Pos, a: Vec3) -> Result<Vec3, OffboardRefusal> {
    let a = masked(a, mask, ACCELERATION);
    if mask.contains(Pos::POSITION_TARGET_TYPEMASK_FORCE_SET) && a.iter().any(|c| !c.is_nan()) {
        return Err(OffboardRefusal::Unsupported("force setpoints (FORCE_SET)"));
    }
    Ok(a)
}

fn frame_number(frame: MavFrame) -> u8 {
    frame.to_u8().unwrap_or(u8::MAX)
}

/// SET_POSITION_TARGET_LOCAL_NED: LOCAL_NED as sent; BODY_NED (MAVSDK's `set_velocity_body`)
/// without a position, its velocity rotated by the heading (all of it, or none when any
/// axis is ignored), its acceleration by the attitude.
pub fn from_local_ned(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    f: &VehicleFrame,
) -> Result<OffboardSetpoint, OffboardRefusal> {
    let mask = m.type_mask;
    let (yaw, yawspeed) = yaw_of(mask, m.yaw, m.yaw_rate);
    let v = Vec3::new(m.vx, m.vy, m.vz);
    let a = acceleration_of(mask, Vec3::new(m.afx, m.afy, m.afz))?;
    let (position, velocity, acceleration) = match m.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (
            masked(Vec3::new(m.x, m.y, m.z), mask, POSITION),
            masked(v, mask, VELOCITY),
            a,
        ),
        MavFrame::MAV_FRAME_BODY_NED => {
            let (s, c) = f.heading.sin_cos();
            let velocity = if any(mask, VELOCITY) {
                NAN3
            } else {
                Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
            };
            let acceleration = if a.iter().any(|c| c.is_nan()) {
                NAN3
            } else {
                rtflight_laws::math::rotate_vector(&f.attitude, &a)
            };
            (NAN3, velocity, acceleration)
        }
        other => return Err(OffboardRefusal::Frame(frame_number(other))),
    };
    Ok(OffboardSetpoint::trajectory(
        position,
        velocity,
        acceleration,
        yaw,
        yawspeed,
    ))
}

/// SET_POSITION_TARGET_GLOBAL_INT: a latitude, longitude (degE7) and altitude (AMSL for
/// GLOBAL_INT, above home for GLOBAL_RELATIVE_ALT_INT) projected at the local origin; the
/// velocity and acceleration are NED.
pub fn from_global_int(
    m: &SET_POSITION_TARGET_GLOBAL_INT_DATA,
    f: &VehicleFrame,
) -> Result<OffboardSetpoint, OffboardRefusal> {
    let mask = m.type_mask;
    let relative = match m.coordinate_frame {
        MavFrame::MAV_FRAME_GLOBAL_INT | MavFrame::MAV_FRAME_GLOBAL => false,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT => {
            true
        }
        other => return Err(OffboardRefusal::Frame(frame_number(other))),
    };
    let mut position = NAN3;
    if !(mask.contains(POSITION[0]) && mask.contains(POSITION[1]) && mask.contains(POSITION[2])) {
        let Some((lat0, lon0, alt0)) = f.origin else {
            return Err(OffboardRefusal::NoOrigin);
        };
        if !mask.contains(POSITION[0]) || !mask.contains(POSITION[1]) {
            let (n, e) = MapProjection::new(lat0, lon0)
                .project(f64::from(m.lat_int) * 1e-7, f64::from(m.lon_int) * 1e-7);
            position.x = if mask.contains(POSITION[0]) {
                f32::NAN
            } else {
                n as f32
            };
            position.y = if mask.contains(POSITION[1]) {
                f32::NAN
            } else {
                e as f32
            };
        }
        if !mask.contains(POSITION[2]) {
            let amsl = if relative {
                let Some(home) = f.home_alt else {
                    return Err(OffboardRefusal::NoOrigin);
                };
                home + m.alt
            } else {
                m.alt
            };
            position.z = -(amsl - alt0);
        }
    }
    let (yaw, yawspeed) = yaw_of(mask, m.yaw, m.yaw_rate);
    Ok(OffboardSetpoint::trajectory(
        position,
        masked(Vec3::new(m.vx, m.vy, m.vz), mask, VELOCITY),
        acceleration_of(mask, Vec3::new(m.afx, m.afy, m.afz))?,
        yaw,
        yawspeed,
    ))
}

/// SET_ATTITUDE_TARGET: an attitude (unless ATTITUDE_IGNORE) with the yaw rate as its
/// feed-forward, or else body rates (roll and pitch both given; yaw NaN when ignored); the
/// thrust from `thrust_body` with THRUST_BODY_SET, else the scalar `thrust` (up) unless
/// THROTTLE_IGNORE.
pub fn from_attitude_target(m: &SET_ATTITUDE_TARGET_DATA) -> OffboardSetpoint {
    let mask = m.type_mask;
    let thrust_body = if mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET) {
        Vec3::from(m.thrust_body)
    } else if mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE) {
        NAN3
    } else {
        Vec3::new(0.0, 0.0, -m.thrust)
    };
    let yaw_rate = if mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE) {
        f32::NAN
    } else {
        m.body_yaw_rate
    };
    let rates = !mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE)
        && !mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE);
    if !mask.contains(Att::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE) {
        OffboardSetpoint {
            control: OffboardControl::Attitude,
            attitude: Quat::new(m.q[0], m.q[1], m.q[2], m.q[3]),
            yawspeed: yaw_rate,
            thrust_body,
            ..OffboardSetpoint::NONE
        }
    } else if rates {
        OffboardSetpoint {
            control: OffboardControl::BodyRate,
            body_rates: Vec3::new(m.body_roll_rate, m.body_pitch_rate, yaw_rate),
            thrust_body,
            ..OffboardSetpoint::NONE
        }
    } else {
        OffboardSetpoint::NONE
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "fields copied or set to NaN by a bit are compared exactly; a tolerance would hide a changed value"
    )]
    use super::*;

    fn frame(heading: f32) -> VehicleFrame {
        VehicleFrame {
            heading,
            attitude: Quat::identity(),
            origin: Some((47.397742, 8.545594, 488.0)),
            home_alt: Some(490.0),
        }
    }

    fn local(mask: u16, frame: MavFrame) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: 0,
            x: 1.0,
            y: 2.0,
            z: -3.0,
            vx: 0.5,
            vy: 0.0,
            vz: -0.2,
            afx: 0.1,
            afy: 0.2,
            afz: 0.3,
            yaw: 0.7,
            yaw_rate: 0.1,
            type_mask: Pos::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
        }
    }

    /// MAVSDK's `set_position_ned`: position and yaw, everything else ignored.
    const POSITION_YAW: u16 = 8 | 16 | 32 | 64 | 128 | 256 | 2048;
    /// MAVSDK's `set_velocity_ned`: velocity and yaw.
    const VELOCITY_YAW: u16 = 1 | 2 | 4 | 64 | 128 | 256 | 2048;

    #[test]
    fn each_ignore_bit_makes_its_field_nan_as_px4_reads_them() {
        let sp = from_local_ned(
            &local(POSITION_YAW, MavFrame::MAV_FRAME_LOCAL_NED),
            &frame(0.0),
        )
        .expect("local NED");
        assert_eq!(sp.control, OffboardControl::Position);
        assert_eq!(sp.position, Vec3::new(1.0, 2.0, -3.0));
        assert!(sp.velocity.iter().all(|c| c.is_nan()));
        assert!(sp.acceleration.iter().all(|c| c.is_nan()));
        assert_eq!(sp.yaw, 0.7);
        assert!(sp.yawspeed.is_nan());
        let sp = from_local_ned(
            &local(VELOCITY_YAW, MavFrame::MAV_FRAME_LOCAL_NED),
            &frame(0.0),
        )
        .expect("local NED");
        assert_eq!(sp.control, OffboardControl::Velocity);
        assert_eq!(sp.velocity, Vec3::new(0.5, 0.0, -0.2));
        assert!(sp.position.iter().all(|c| c.is_nan()));
        // Only z of the position: a velocity setpoint horizontally, an altitude vertically.
        let sp = from_local_ned(
            &local(
                1 | 2 | 32 | 64 | 128 | 256 | 1024 | 2048,
                MavFrame::MAV_FRAME_LOCAL_NED,
            ),
            &frame(0.0),
        )
        .expect("local NED");
        assert_eq!(sp.control, OffboardControl::Position);
        assert!(sp.position.x.is_nan() && sp.position.z == -3.0);
        assert_eq!(sp.velocity.xy(), Vec3::new(0.5, 0.0, 0.0).xy());
        assert!(sp.yaw.is_nan());
    }

    #[test]
    fn a_body_frame_velocity_is_rotated_by_the_heading_and_has_no_position() {
        let half_pi = core::f32::consts::FRAC_PI_2;
        let sp = from_local_ned(
            &local(VELOCITY_YAW, MavFrame::MAV_FRAME_BODY_NED),
            &frame(half_pi),
        )
        .expect("body NED");
        // Forward 0.5 m/s facing east is east 0.5 m/s.
        assert!(
            (sp.velocity - Vec3::new(0.0, 0.5, -0.2)).norm() < 1e-6,
            "{:?}",
            sp.velocity
        );
        assert!(sp.position.iter().all(|c| c.is_nan()));
        // Any velocity axis ignored: all of it is (PX4).
        let sp = from_local_ned(
            &local(POSITION_YAW | 8, MavFrame::MAV_FRAME_BODY_NED),
            &frame(0.0),
        )
        .expect("body NED");
        assert_eq!(sp.control, OffboardControl::None);
    }

    #[test]
    fn other_frames_and_force_setpoints_are_refused() {
        for f in [
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        ] {
            assert!(matches!(
                from_local_ned(&local(POSITION_YAW, f), &frame(0.0)),
                Err(OffboardRefusal::Frame(_))
            ));
        }
        assert_eq!(
            from_local_ned(
                &local(1 | 2 | 4 | 8 | 16 | 32 | 512, MavFrame::MAV_FRAME_LOCAL_NED),
                &frame(0.0)
            ),
            Err(OffboardRefusal::Unsupported("force setpoints (FORCE_SET)"))
        );
    }

    fn global(
        frame: MavFrame,
        lat: f64,
        lon: f64,
        alt: f32,
    ) -> SET_POSITION_TARGET_GLOBAL_INT_DATA {
        SET_POSITION_TARGET_GLOBAL_INT_DATA {
            time_boot_ms: 0,
            lat_int: (lat * 1e7).round() as i32,
            lon_int: (lon * 1e7).round() as i32,
            alt,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: 0.0,
            yaw_rate: 0.0,
            type_mask: Pos::from_bits_truncate(POSITION_YAW),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
        }
    }

    #[test]
    fn a_global_setpoint_is_projected_at_the_local_origin_with_amsl_or_relative_altitude() {
        let f = frame(0.0);
        // 0.0001° of latitude north of the origin is 11.1 m north.
        let sp = from_global_int(
            &global(MavFrame::MAV_FRAME_GLOBAL_INT, 47.397842, 8.545594, 498.0),
            &f,
        )
        .expect("global");
        assert!((sp.position.x - 11.12).abs() < 0.05, "{:?}", sp.position);
        assert!(sp.position.y.abs() < 0.01);
        assert_eq!(
            sp.position.z, -10.0,
            "498 m AMSL is 10 m above the 488 m origin"
        );
        let sp = from_global_int(
            &global(
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                47.397742,
                8.545594,
                5.0,
            ),
            &f,
        )
        .expect("relative");
        assert_eq!(sp.position.z, -7.0, "5 m above a home at 490 m AMSL");
        let no_origin = VehicleFrame { origin: None, ..f };
        assert_eq!(
            from_global_int(
                &global(MavFrame::MAV_FRAME_GLOBAL_INT, 47.0, 8.0, 500.0),
                &no_origin
            ),
            Err(OffboardRefusal::NoOrigin)
        );
        assert!(matches!(
            from_global_int(
                &global(MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 47.0, 8.0, 5.0),
                &f
            ),
            Err(OffboardRefusal::Frame(11))
        ));
    }

    fn attitude_target(mask: u8) -> SET_ATTITUDE_TARGET_DATA {
        SET_ATTITUDE_TARGET_DATA {
            time_boot_ms: 0,
            q: [1.0, 0.0, 0.0, 0.0],
            body_roll_rate: 0.1,
            body_pitch_rate: -0.2,
            body_yaw_rate: 0.3,
            thrust: 0.6,
            target_system: 1,
            target_component: 1,
            type_mask: Att::from_bits_truncate(mask),
            thrust_body: [0.0, 0.0, -0.4],
        }
    }

    #[test]
    fn attitude_targets_give_an_attitude_or_body_rates_and_a_thrust() {
        // MAVSDK's set_attitude: rates ignored.
        let sp = from_attitude_target(&attitude_target(1 | 2 | 4));
        assert_eq!(sp.control, OffboardControl::Attitude);
        assert_eq!(sp.thrust_body, Vec3::new(0.0, 0.0, -0.6));
        assert!(sp.yawspeed.is_nan());
        // MAVSDK's set_attitude_rate: attitude ignored.
        let sp = from_attitude_target(&attitude_target(128));
        assert_eq!(sp.control, OffboardControl::BodyRate);
        assert_eq!(sp.body_rates, Vec3::new(0.1, -0.2, 0.3));
        let sp = from_attitude_target(&attitude_target(128 | 4 | 32));
        assert!(sp.body_rates.z.is_nan());
        assert_eq!(sp.thrust_body, Vec3::new(0.0, 0.0, -0.4), "THRUST_BODY_SET");
        // A yaw rate alone is not a rate setpoint (PX4).
        assert_eq!(
            from_attitude_target(&attitude_target(128 | 1)).control,
            OffboardControl::None
        );
        assert!(
            from_attitude_target(&attitude_target(64))
                .thrust_body
                .z
                .is_nan()
        );
    }
}
