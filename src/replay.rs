//! `rtflight log replay`: a logged flight's inputs of one loop fed through its law again —
//! the attitude loop (PX4's attitude and rate controllers, `shared/laws/src/stages/attitude.rs`)
//! or the position loop (mc_pos_control with the mission task,
//! `shared/laws/src/stages/position.rs`) — with the parameters the log recorded, overridden by
//! the ones given, and the law's new outputs written beside the logged ones. With unchanged parameters a log
//! from `sim` or a lockstep flight replays bit for bit: every input is logged at its full
//! f32 precision, and each is taken as the schedule gave it (the latest of the same step;
//! the allocator's feedback of the step before).

use rtflight_config::Config;
use rtflight_laws::control::allocation::AllocatorStatus;
use rtflight_laws::control::control_math::AttitudeSetpoint;
use rtflight_laws::estimation::estimator::{
    AngularVelocity, AttitudeEstimate, LocalPosition, Resets,
};
use rtflight_laws::math::{Quat, Vec3};
use rtflight_laws::mission::setpoint::{PositionSetpoint, PositionSetpointTriplet, SetpointKind};
use rtflight_laws::stages::attitude::{AttitudeInputs, AttitudeStage};
use rtflight_laws::stages::position::{PositionInputs, PositionStage};
use rtflight_laws::stages::{Sample, Stage, TorqueThrustSetpoint, VehicleStatus};
use rtflight_ulog::Ulog;
use rtflight_ulog::reader::Subscription;
use std::fmt::Write as _;
use std::path::Path;

/// Columns of `fields` of `topic`, every one present.
fn columns(
    log: &Ulog,
    topic: &str,
    fields: &[String],
) -> Result<(Vec<u64>, Vec<Vec<f64>>), String> {
    let sub: &Subscription = log
        .topic(topic)
        .ok_or_else(|| format!("the log has no {topic}, which the attitude loop reads"))?;
    let cols = fields
        .iter()
        .map(|f| {
            sub.values(f)
                .ok_or_else(|| format!("{topic} in the log has no field {f}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((sub.timestamps(), cols))
}

fn names(base: &str, n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{base}[{i}]")).collect()
}

/// `(step, sample)` of every row: `make` builds the value from the row's fields.
fn samples<T>(
    log: &Ulog,
    topic: &str,
    fields: &[String],
    step_ns: u64,
    make: impl Fn(&[f32]) -> T,
) -> Result<Vec<Sample<T>>, String> {
    try_samples(log, topic, fields, step_ns, |r| Ok(make(r)))
}

/// As [`samples`], where a row may not make a value (the error names the topic and row).
fn try_samples<T>(
    log: &Ulog,
    topic: &str,
    fields: &[String],
    step_ns: u64,
    make: impl Fn(&[f32]) -> Result<T, String>,
) -> Result<Vec<Sample<T>>, String> {
    let (t, cols) = columns(log, topic, fields)?;
    let mut row = vec![0f32; fields.len()];
    t.iter()
        .enumerate()
        .map(|(i, t_us)| {
            for (r, c) in row.iter_mut().zip(&cols) {
                *r = c[i] as f32;
            }
            let ns = t_us * 1000;
            let value = make(&row).map_err(|e| format!("{topic} sample {}: {e}", i + 1))?;
            Ok(Sample::new(ns / step_ns, ns, value))
        })
        .collect()
}

fn v3(r: &[f32]) -> Vec3 {
    Vec3::new(r[0], r[1], r[2])
}

/// The latest of `list` whose step is at most `max_step`, advancing `cursor` (both in step
/// order).
fn latest<T: Copy>(
    list: &[Sample<T>],
    cursor: &mut usize,
    max_step: Option<u64>,
) -> Option<Sample<T>> {
    let max = max_step?;
    while *cursor < list.len() && list[*cursor].step <= max {
        *cursor += 1;
    }
    cursor.checked_sub(1).map(|i| list[i])
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    /// Steps replayed.
    pub steps: usize,
    /// Largest |replayed − logged| over the law's main output: the torque (attitude law),
    /// the attitude quaternion (position law).
    pub max_diff: f32,
    /// Largest |replayed − logged| over the thrust components.
    pub max_thrust_diff: f32,
    /// Steps whose setpoint differs in any bit.
    pub steps_differing: usize,
}

/// Replays the attitude loop of `log` under `config`; writes the CSV (time, logged and
/// replayed torque and thrust) to `out`.
pub fn replay_attitude(log: &Ulog, config: &Config, out: &Path) -> Result<ReplaySummary, String> {
    let params = stack_params(config)?;
    let step_ns = params.schedule.step_period_ns();
    let av_fields: Vec<String> = [names("xyz", 3), names("xyz_derivative", 3)].concat();
    let rates = samples(log, "vehicle_angular_velocity", &av_fields, step_ns, |r| {
        AngularVelocity {
            xyz: v3(r),
            xyz_derivative: v3(&r[3..]),
        }
    })?;
    let attitude = samples(log, "vehicle_attitude", &names("q", 4), step_ns, |r| {
        AttitudeEstimate {
            q: Quat::new(r[0], r[1], r[2], r[3]),
        }
    })?;
    let setpoints = attitude_setpoints(log, step_ns)?;
    let status = vehicle_status(log, step_ns)?;
    let alloc_fields: Vec<String> = [
        names("unallocated_torque", 3),
        vec!["torque_setpoint_achieved".to_owned()],
    ]
    .concat();
    let allocator = samples(
        log,
        "control_allocator_status",
        &alloc_fields,
        step_ns,
        |r| {
            // The attitude loop reads only the saturation of the torque (saturation_flags).
            AllocatorStatus {
                allocated_torque: Vec3::zeros(),
                allocated_thrust: Vec3::zeros(),
                unallocated_torque: v3(r),
                unallocated_thrust: Vec3::zeros(),
                torque_setpoint_achieved: r[3] != 0.0,
                thrust_setpoint_achieved: true,
                actuator_saturation: Default::default(),
                control_sanitized: false,
            }
        },
    )?;
    let logged_torque = samples(
        log,
        "vehicle_torque_setpoint",
        &names("xyz", 3),
        step_ns,
        v3,
    )?;
    let logged_thrust = samples(
        log,
        "vehicle_thrust_setpoint",
        &names("xyz", 3),
        step_ns,
        v3,
    )?;
    if logged_torque.len() != rates.len() || logged_thrust.len() != rates.len() {
        return Err(format!(
            "the log has {} angular-velocity samples but {} torque setpoints: not a log of every attitude step",
            rates.len(),
            logged_torque.len()
        ));
    }

    let mut stage = AttitudeStage::new(params.attitude);
    let mut cursors = [0usize; 4];
    let mut csv = String::from(
        "time_s,torque_x_logged,torque_y_logged,torque_z_logged,torque_x,torque_y,torque_z,thrust_x_logged,thrust_y_logged,thrust_z_logged,thrust_x,thrust_y,thrust_z\n",
    );
    let mut summary = ReplaySummary {
        steps: 0,
        max_diff: 0.0,
        max_thrust_diff: 0.0,
        steps_differing: 0,
    };
    for (i, av) in rates.iter().enumerate() {
        let k = av.step;
        let inputs = AttitudeInputs {
            angular_velocity: *av,
            attitude: latest(&attitude, &mut cursors[0], Some(k)),
            attitude_setpoint: latest(&setpoints, &mut cursors[1], Some(k)),
            status: latest(&status, &mut cursors[2], Some(k)),
            // The allocator's feedback is of the step before (lag 1).
            allocator_status: latest(&allocator, &mut cursors[3], k.checked_sub(1)),
            offboard: None,
        };
        let TorqueThrustSetpoint { torque, thrust } = stage.step(&inputs);
        let (lt, lf) = (logged_torque[i].value, logged_thrust[i].value);
        let diff = |a: Vec3, b: Vec3| (a - b).abs().max();
        summary.max_diff = summary.max_diff.max(diff(torque, lt));
        summary.max_thrust_diff = summary.max_thrust_diff.max(diff(thrust, lf));
        let bits = |v: Vec3| v.map(f32::to_bits);
        if bits(torque) != bits(lt) || bits(thrust) != bits(lf) {
            summary.steps_differing += 1;
        }
        summary.steps += 1;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            av.timestamp_ns as f64 * 1e-9,
            lt.x,
            lt.y,
            lt.z,
            torque.x,
            torque.y,
            torque.z,
            lf.x,
            lf.y,
            lf.z,
            thrust.x,
            thrust.y,
            thrust.z
        );
    }
    std::fs::write(out, csv).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    Ok(summary)
}

/// What the loops read of the vehicle status, from `vehicle_status` (arming) and
/// `vehicle_land_detected` (the land detector), which are logged together.
#[allow(
    clippy::float_cmp,
    reason = "the log's integer fields read back as exact small integers"
)]
fn vehicle_status(log: &Ulog, step_ns: u64) -> Result<Vec<Sample<VehicleStatus>>, String> {
    let armed = samples(
        log,
        "vehicle_status",
        &["arming_state".to_owned()],
        step_ns,
        |r| r[0] == 2.0,
    )?;
    let land_fields = [
        "landed".to_owned(),
        "maybe_landed".to_owned(),
        "ground_contact".to_owned(),
    ];
    let land = samples(log, "vehicle_land_detected", &land_fields, step_ns, |r| {
        (r[0] != 0.0, r[1] != 0.0, r[2] != 0.0)
    })?;
    if armed.len() != land.len() || armed.iter().zip(&land).any(|(a, l)| a.step != l.step) {
        return Err("vehicle_status and vehicle_land_detected are not logged in step".into());
    }
    Ok(armed
        .iter()
        .zip(&land)
        .map(|(a, l)| {
            let mut v = VehicleStatus {
                armed: a.value,
                ..VehicleStatus::default()
            };
            v.land.landed = l.value.0;
            v.land.maybe_landed = l.value.1;
            v.land.ground_contact = l.value.2;
            Sample::new(a.step, a.timestamp_ns, v)
        })
        .collect())
}

/// The attitude setpoints of the log (the position loop's output, the attitude loop's input).
fn attitude_setpoints(log: &Ulog, step_ns: u64) -> Result<Vec<Sample<AttitudeSetpoint>>, String> {
    let fields: Vec<String> = [
        names("q_d", 4),
        names("thrust_body", 3),
        vec!["yaw_sp_move_rate".to_owned()],
    ]
    .concat();
    samples(log, "vehicle_attitude_setpoint", &fields, step_ns, |r| {
        AttitudeSetpoint {
            q_d: Quat::new(r[0], r[1], r[2], r[3]),
            thrust_body: v3(&r[4..]),
            yaw_sp_move_rate: r[7],
        }
    })
}

/// The stack parameters of `config` (the laws' parameters do not depend on the mission).
fn stack_params(config: &Config) -> Result<rtflight_laws::sim::StackParams, String> {
    let mission = rtflight_config::default_mission().map_err(|e| e.to_string())?;
    config.stack_params(&mission).map_err(|e| e.to_string())
}

/// Replays the position loop of `log` under `config` (PX4's mc_pos_control with the mission
/// flight task, `shared/laws/src/stages/position.rs`): each logged local position, with the
/// setpoint triplet and vehicle status of the same step; writes the CSV (time, logged and
/// replayed attitude setpoint: quaternion and body thrust) to `out`.
pub fn replay_position(log: &Ulog, config: &Config, out: &Path) -> Result<ReplaySummary, String> {
    let params = stack_params(config)?;
    let step_ns = params.schedule.step_period_ns();
    let lp_fields: Vec<String> = [
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "ax",
        "ay",
        "az",
        "heading",
        "xy_valid",
        "z_valid",
        "v_xy_valid",
        "v_z_valid",
        // The estimator's resets, which the position loop follows.
        "xy_reset_counter",
        "delta_xy[0]",
        "delta_xy[1]",
        "vxy_reset_counter",
        "delta_vxy[0]",
        "delta_vxy[1]",
        "z_reset_counter",
        "delta_z",
        "vz_reset_counter",
        "delta_vz",
        "heading_reset_counter",
        "delta_heading",
    ]
    .iter()
    .map(|f| (*f).to_owned())
    .collect();
    let local = samples(log, "vehicle_local_position", &lp_fields, step_ns, |r| {
        LocalPosition {
            position: v3(r),
            velocity: v3(&r[3..]),
            acceleration: v3(&r[6..]),
            heading: r[9],
            xy_valid: r[10] != 0.0,
            z_valid: r[11] != 0.0,
            v_xy_valid: r[12] != 0.0,
            v_z_valid: r[13] != 0.0,
            resets: Resets {
                xy_counter: r[14] as u8,
                delta_xy: [r[15], r[16]],
                vxy_counter: r[17] as u8,
                delta_vxy: [r[18], r[19]],
                z_counter: r[20] as u8,
                delta_z: r[21],
                vz_counter: r[22] as u8,
                delta_vz: r[23],
                heading_counter: r[24] as u8,
                delta_heading: r[25],
            },
            ..LocalPosition::default()
        }
    })?;
    const SP: [&str; 8] = [
        "valid",
        "type",
        "x",
        "y",
        "z",
        "yaw",
        "acceptance_radius",
        "cruising_speed",
    ];
    let sp_fields: Vec<String> = ["previous", "current", "next"]
        .iter()
        .flat_map(|which| SP.iter().map(move |f| format!("{which}.{f}")))
        .collect();
    let setpoint = |r: &[f32]| -> Result<PositionSetpoint, String> {
        Ok(PositionSetpoint {
            valid: r[0] != 0.0,
            kind: SetpointKind::try_from(r[1] as u8).map_err(|e| e.to_string())?,
            position: v3(&r[2..]),
            yaw: r[5],
            acceptance_radius: r[6],
            cruise_speed: r[7],
            ..PositionSetpoint::INVALID
        })
    };
    let triplets = try_samples(log, "position_setpoint_triplet", &sp_fields, step_ns, |r| {
        Ok(PositionSetpointTriplet {
            previous: setpoint(r)?,
            current: setpoint(&r[SP.len()..])?,
            next: setpoint(&r[2 * SP.len()..])?,
        })
    })?;
    let status = vehicle_status(log, step_ns)?;
    let logged = attitude_setpoints(log, step_ns)?;
    if logged.len() != local.len() {
        return Err(format!(
            "the log has {} local positions but {} attitude setpoints: not a log of every position step",
            local.len(),
            logged.len()
        ));
    }
    let mut stage = PositionStage::new(params.position);
    let mut cursors = [0usize; 2];
    let mut csv = String::from(
        "time_s,q_w_logged,q_x_logged,q_y_logged,q_z_logged,q_w,q_x,q_y,q_z,thrust_x_logged,thrust_y_logged,thrust_z_logged,thrust_x,thrust_y,thrust_z\n",
    );
    let mut summary = ReplaySummary {
        steps: 0,
        max_diff: 0.0,
        max_thrust_diff: 0.0,
        steps_differing: 0,
    };
    for (lp, l) in local.iter().zip(&logged) {
        let k = lp.step;
        let out = stage.step(&PositionInputs {
            local_position: *lp,
            setpoint: latest(&triplets, &mut cursors[0], Some(k)),
            status: latest(&status, &mut cursors[1], Some(k)),
            offboard: None,
        });
        let (a, b) = (out.attitude_setpoint, l.value);
        let q = |q: Quat| [q.w, q.i, q.j, q.k];
        let (qa, qb) = (q(a.q_d), q(b.q_d));
        let q_diff = qa
            .iter()
            .zip(&qb)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        summary.max_diff = summary.max_diff.max(q_diff);
        summary.max_thrust_diff = summary
            .max_thrust_diff
            .max((a.thrust_body - b.thrust_body).abs().max());
        let bits = |s: &AttitudeSetpoint| {
            (
                q(s.q_d).map(f32::to_bits),
                s.thrust_body.map(f32::to_bits),
                s.yaw_sp_move_rate.to_bits(),
            )
        };
        if bits(&a) != bits(&b) {
            summary.steps_differing += 1;
        }
        summary.steps += 1;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            lp.timestamp_ns as f64 * 1e-9,
            qb[0],
            qb[1],
            qb[2],
            qb[3],
            qa[0],
            qa[1],
            qa[2],
            qa[3],
            b.thrust_body.x,
            b.thrust_body.y,
            b.thrust_body.z,
            a.thrust_body.x,
            a.thrust_body.y,
            a.thrust_body.z
        );
    }
    std::fs::write(out, csv).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    Ok(summary)
}
