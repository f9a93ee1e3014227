//! What the commander's tests feed it: a valid estimate at a position and velocity about an
//! origin at 47° N 8° E, 400 m; the global position that goes with it; hover thrust in the
//! air and none on the ground (what the land detector reads); ground-station commands.

use super::*;
use crate::estimation::{GlobalPosition, LocalPosition};

/// The local origin: latitude, longitude [deg], altitude AMSL [m].
pub(super) const ORIGIN: (f64, f64, f32) = (47.0, 8.0, 400.0);

/// A ground station's command `sequence`, served at once, as `f` sets it.
pub(super) fn gcs(sequence: u32, f: impl FnOnce(&mut OperatorCommand)) -> OperatorCommand {
    let mut c = OperatorCommand {
        sequence,
        immediate: true,
        ..OperatorCommand::NONE
    };
    f(&mut c);
    c
}

/// The inputs of a step at `t_s` with the vehicle at `position` moving at `velocity`.
pub(super) fn inputs_at(
    t_s: f64,
    position: Vec3,
    velocity: Vec3,
    command: Option<OperatorCommand>,
    offboard: Option<Sample<OffboardSetpoint>>,
) -> CommanderInputs {
    let t = (t_s * 1e9) as u64;
    let (lat, lon) = crate::geo::MapProjection::new(ORIGIN.0, ORIGIN.1)
        .reproject(f64::from(position.x), f64::from(position.y));
    let local = LocalPosition {
        position,
        velocity,
        acceleration: Vec3::zeros(),
        heading: 0.0,
        xy_valid: true,
        z_valid: true,
        v_xy_valid: true,
        v_z_valid: true,
        ref_lat: ORIGIN.0,
        ref_lon: ORIGIN.1,
        ref_alt: ORIGIN.2,
        resets: Default::default(),
    };
    CommanderInputs {
        local_position: Sample::new(0, t, local),
        global_position: Some(Sample::new(
            0,
            t,
            GlobalPosition {
                lat,
                lon,
                alt: ORIGIN.2 - position.z,
                valid: true,
            },
        )),
        attitude_setpoint: Some(Sample::new(
            0,
            t,
            AttitudeSetpoint {
                q_d: crate::math::Quat::identity(),
                thrust_body: Vec3::new(0.0, 0.0, if position.z < -0.5 { -0.5 } else { 0.0 }),
                yaw_sp_move_rate: 0.0,
            },
        )),
        command,
        supervision_lost: false,
        arming_check: ArmingCheck::Pass,
        offboard,
    }
}
