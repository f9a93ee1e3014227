//! `rtflight log replay`: a logged flight's attitude-loop inputs fed through the attitude
//! law again (PX4's attitude and rate controllers, `shared/laws/src/stages/attitude.rs`),
//! with the parameters the log recorded, overridden by the ones given, and the new
//! torque/thrust setpoints written beside the logged ones. With unchanged parameters a log
//! from `sim` or a lockstep flight replays bit for bit: every input is logged at its full
//! f32 precision, and each is taken as the schedule gave it (the latest of the same step;
//! the allocator's feedback of the step before).

use rtflight_config::Config;
use rtflight_laws::control::allocation::AllocatorStatus;
use rtflight_laws::control::control_math::AttitudeSetpoint;
use rtflight_laws::estimation::estimator::{AngularVelocity, AttitudeEstimate};
use rtflight_laws::math::{Quat, Vec3};
use rtflight_laws::stages::attitude::{AttitudeInputs, AttitudeStage};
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
    let (t, cols) = columns(log, topic, fields)?;
    let mut row = vec![0f32; fields.len()];
    Ok(t.iter()
        .enumerate()
        .map(|(i, t_us)| {
            for (r, c) in row.iter_mut().zip(&cols) {
                *r = c[i] as f32;
            }
            let ns = t_us * 1000;
            Sample::new(ns / step_ns, ns, make(&row))
        })
        .collect())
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
    /// Largest |replayed − logged| over the torque components.
    pub max_torque_diff: f32,
    /// Largest |replayed − logged| over the thrust components.
    pub max_thrust_diff: f32,
    /// Steps whose setpoint differs in any bit.
    pub steps_differing: usize,
}

/// Replays the attitude loop of `log` under `config`; writes the CSV (time, logged and
/// replayed torque and thrust) to `out`.
pub fn replay_attitude(log: &Ulog, config: &Config, out: &Path) -> Result<ReplaySummary, String> {
    let mission = rtflight_config::default_mission().map_err(|e| e.to_string())?;
    let params = config
        .stack_params(&mission.mission)
        .map_err(|e| e.to_string())?;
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
    let sp_fields: Vec<String> = [
        names("q_d", 4),
        names("thrust_body", 3),
        vec!["yaw_sp_move_rate".to_owned()],
    ]
    .concat();
    let setpoints = samples(log, "vehicle_attitude_setpoint", &sp_fields, step_ns, |r| {
        AttitudeSetpoint {
            q_d: Quat::new(r[0], r[1], r[2], r[3]),
            thrust_body: v3(&r[4..]),
            yaw_sp_move_rate: r[7],
        }
    })?;
    // What the attitude loop reads of the vehicle status: arming and the land detector.
    let armed = samples(
        log,
        "vehicle_status",
        &["arming_state".to_owned()],
        step_ns,
        |r| r[0] == 2.0,
    )?;
    let land_fields = ["landed".to_owned(), "maybe_landed".to_owned()];
    let land = samples(log, "vehicle_land_detected", &land_fields, step_ns, |r| {
        (r[0] != 0.0, r[1] != 0.0)
    })?;
    if armed.len() != land.len() || armed.iter().zip(&land).any(|(a, l)| a.step != l.step) {
        return Err("vehicle_status and vehicle_land_detected are not logged in step".into());
    }
    let status: Vec<Sample<VehicleStatus>> = armed
        .iter()
        .zip(&land)
        .map(|(a, l)| {
            let mut v = VehicleStatus {
                armed: a.value,
                ..VehicleStatus::default()
            };
            v.land.landed = l.value.0;
            v.land.maybe_landed = l.value.1;
            Sample::new(a.step, a.timestamp_ns, v)
        })
        .collect();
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
        max_torque_diff: 0.0,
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
        };
        let TorqueThrustSetpoint { torque, thrust } = stage.step(&inputs);
        let (lt, lf) = (logged_torque[i].value, logged_thrust[i].value);
        let diff = |a: Vec3, b: Vec3| (a - b).abs().max();
        summary.max_torque_diff = summary.max_torque_diff.max(diff(torque, lt));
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
