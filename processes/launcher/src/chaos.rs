//! `rtflight chaos`: fault injection with measured recovery (faults.md §5–§6). In lockstep the
//! faults fall on exact simulation steps planned from a seed, so the same configuration,
//! mission and seed give a byte-identical trajectory, faults included; the fault-free run to
//! compare against is the in-process reference. In real time the faults fall at random wall
//! times and the deviation is measured from the mission's path. Each fault is measured phase
//! by phase; the run reports per-role percentiles, crashes and leaks.

use crate::error::{ChaosError, LaunchError, OutputError, TruthCsvError};
use crate::report::draw_lines;
use crate::sensor_chaos::{self, SensorChaos, SensorFaultRecord};
use crate::supervisor::FaultRecord;
use crate::{FlyOptions, FlyReport, Injection, fly};
use rtflight_laws::geo::MapProjection;
use rtflight_laws::math::Vec3d;
use rtflight_laws::mission::{Horizontal, ItemKind, Mission};
use rtflight_laws::model::Rng;
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::{ReferenceSim, mission_final_target};
use rtflight_msg as msg;
use rtflight_msg::{FaultSignal, GoCommand, PlannedFault};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of `rtflight chaos`.
#[derive(Debug, Clone)]
pub struct ChaosOptions {
    /// What to fly (config, mission, real time, trajectory, report, progress).
    pub fly: FlyOptions,
    /// Faults to inject.
    pub kills: usize,
    /// Seed of the fault plan.
    pub seed: u64,
    /// Roles to fault (round robin in a seeded order).
    pub roles: Vec<Role>,
    /// How each fault is injected.
    pub signal: FaultSignal,
    /// Lockstep: simulated time a faulted role stays down before its respawn [ms].
    pub downtime_ms: f64,
    /// Sensor faults to inject beside the process faults.
    pub sensors: SensorChaos,
}

/// A fault-free reference flight, step by step.
struct Reference {
    positions: Vec<Vec3d>,
    takeoff_s: f64,
    end_s: f64,
}

/// One row of a trajectory file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    time_s: f64,
    position: Vec3d,
    vz: f64,
    tilt_deg: f64,
}

/// Simulated time between one fault's rejoin and the next fault: the longest topic period of a
/// control role (the vehicle status, 50 ms) several times over, so at most one fault is ever
/// within the look-back of a lockstep readiness decision, and each recovery is measured alone.
const MIN_SETTLE_S: f64 = 0.2;
/// A recovery is measured from the fault to this long after the role's rejoin [s].
const RECOVERY_WINDOW_S: f64 = 2.0;
/// Tilt beyond which the vehicle counts as crashed [deg].
const CRASH_TILT_DEG: f64 = 60.0;

/// The outcome of a chaos run.
#[derive(Debug, Clone)]
pub struct ChaosReport {
    /// The flight.
    pub flight: FlyReport,
    /// Lockstep or real time.
    pub lockstep: bool,
    /// The faults planned (lockstep: step; real time: seconds after the start).
    pub planned: usize,
    /// Crashes found in the trajectory (what and when).
    pub crashes: Vec<String>,
    /// Processes and shared-memory files of the vehicle left after the run.
    pub leaks: Vec<String>,
    /// Deviation over time (s, m) for the plot.
    pub deviation: Vec<(f64, f64)>,
    /// The sensor faults, measured.
    pub sensor_faults: Vec<SensorFaultRecord>,
}

/// What became of the planned process faults: a fault run that did not fault is a failed
/// run, not a clean one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultCounts {
    /// Planned.
    pub planned: usize,
    /// Sent to a running target.
    pub injected: usize,
    /// Took effect: ended the target (it died, or was found hung and killed), or — a silent
    /// fault — was seen by the replica divergence check.
    pub effective: usize,
}

impl FaultCounts {
    /// Counts `faults` against `planned`.
    pub fn of<'a>(planned: usize, faults: impl Iterator<Item = &'a FaultRecord>) -> Self {
        let (mut injected, mut effective) = (0, 0);
        for f in faults.filter(|f| f.injected) {
            injected += 1;
            effective += usize::from(f.took_effect());
        }
        Self {
            planned,
            injected,
            effective,
        }
    }

    /// Every planned fault was injected and took effect.
    pub fn all_effective(&self) -> bool {
        self.injected == self.planned && self.effective == self.injected
    }
}

impl ChaosReport {
    /// Exit status: 0 only when the mission completed with no crash and no leak, and every
    /// planned fault was injected and took effect.
    pub fn exit_code(&self) -> u8 {
        if let Some(s) = self.flight.interrupted {
            return (128 + s) as u8;
        }
        u8::from(
            !(self.flight.summary.completed
                && self.crashes.is_empty()
                && self.leaks.is_empty()
                && self.fault_counts().all_effective()),
        )
    }

    /// Planned, injected and effective process faults.
    pub fn fault_counts(&self) -> FaultCounts {
        FaultCounts::of(self.planned, self.faults())
    }

    /// The injected faults.
    pub fn faults(&self) -> impl Iterator<Item = &FaultRecord> {
        self.flight.faults.iter()
    }

    /// The JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        let faults: Vec<serde_json::Value> =
            self.faults().map(|f| f.to_json(self.lockstep)).collect();
        let mut summary = serde_json::Map::new();
        for role in Role::ALL {
            let of_role: Vec<&FaultRecord> = self.faults().filter(|f| f.role == role).collect();
            if of_role.is_empty() {
                continue;
            }
            let stat = |values: Vec<f64>| percentiles(&values);
            summary.insert(
                role.name().to_owned(),
                serde_json::json!({
                    "count": of_role.len(),
                    "detected_after_us": stat(of_role.iter().filter_map(|f| f.detected_after_us()).collect()),
                    "failsafe_after_us": stat(of_role.iter().filter_map(|f| f.failsafe_after_us(self.lockstep)).collect()),
                    "first_output_after_ms": stat(of_role.iter().filter_map(|f| f.first_output_after_ms()).collect()),
                    "output_gap_ms": stat(of_role.iter().filter_map(|f| f.output_gap_ms()).collect()),
                    "output_gap_baseline_ms": stat(of_role.iter().filter_map(|f| f.output_gap_baseline.map(|g| g.ms)).collect()),
                    "missed_outputs": stat(of_role.iter().filter_map(|f| f.output_gap.map(|(_, m)| m as f64)).collect()),
                    "max_deviation_m": stat(of_role.iter().filter_map(|f| f.max_deviation_m).collect()),
                    "deviation_added_m": stat(of_role.iter().filter_map(|f| f.deviation_added_m).collect()),
                    "max_tilt_deg": stat(of_role.iter().filter_map(|f| f.max_tilt_deg).collect()),
                }),
            );
        }
        let mut phases = serde_json::Map::new();
        for f in self.faults() {
            for (name, ms) in f.phases_ms() {
                let entry = phases
                    .entry(name.to_owned())
                    .or_insert_with(|| serde_json::Value::Array(Vec::new()));
                if let serde_json::Value::Array(a) = entry {
                    a.push(ms.into());
                }
            }
        }
        let phases: serde_json::Map<String, serde_json::Value> = phases
            .into_iter()
            .map(|(k, v)| {
                let values: Vec<f64> = v
                    .as_array()
                    .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
                    .unwrap_or_default();
                (k, percentiles(&values))
            })
            .collect();
        let counts = self.fault_counts();
        serde_json::json!({
            "mode": if self.lockstep { "lockstep" } else { "realtime" },
            "completed": self.flight.summary.completed,
            "crashes": self.crashes.len(),
            "crash_details": self.crashes,
            "leaks": self.leaks.len(),
            "leak_details": self.leaks,
            "planned_faults": self.planned,
            "injected_faults": counts.injected,
            "effective_faults": counts.effective,
            "ineffective_faults": self
                .faults()
                .filter(|f| f.injected && !f.took_effect())
                .map(|f| format!("{} at {:.3} s: {} had no effect", f.role.name(), f.sim_time_s, f.signal))
                .collect::<Vec<_>>(),
            "restarts": self.flight.restarts_json(),
            "standby_takeovers": self.faults().filter(|f| f.standby_took_over).count(),
            "replica_divergences": self.flight.replica_divergences,
            "failsafe_events": self.flight.failsafe_counts,
            "faults": faults,
            "summary": summary,
            "planned_sensor_faults": self.sensor_faults.len(),
            "sensor_faults": self.sensor_faults.iter().map(SensorFaultRecord::to_json).collect::<Vec<_>>(),
            "sensor_fault_summary": sensor_chaos::summary(&self.sensor_faults),
            "restart_phases_ms": phases,
            "failure": self.flight.failure,
            "flight": self.flight.summary.json_map(),
        })
    }

    /// The human report.
    pub fn print(&self) {
        println!("{}", self.flight.summary.text());
        let counts = self.fault_counts();
        println!(
            "{} faults injected ({} planned, {} effective), {} restarts, {} crashes, {} leaks",
            counts.injected,
            counts.planned,
            counts.effective,
            self.flight.restarts.iter().map(|(_, n)| n).sum::<u32>(),
            self.crashes.len(),
            self.leaks.len()
        );
        println!(
            "{:<10} {:>5} {:>22} {:>22} {:>22} {:>18} {:>16} {:>20} {:>16}",
            "role",
            "n",
            "detected [µs] p50/p99",
            if self.lockstep {
                "failsafe [sim µs]"
            } else {
                "failsafe [µs]"
            },
            "first output [ms]",
            "output gap [ms]",
            "its baseline [ms]",
            "deviation [m] max/+",
            "tilt [°] max"
        );
        for role in Role::ALL {
            let of_role: Vec<&FaultRecord> = self.faults().filter(|f| f.role == role).collect();
            if of_role.is_empty() {
                continue;
            }
            let pair = |v: Vec<f64>| {
                let p = percentile_values(&v);
                p.map_or("-".to_owned(), |(p50, p99, _)| format!("{p50:.0}/{p99:.0}"))
            };
            let pair_ms = |v: Vec<f64>| {
                let p = percentile_values(&v);
                p.map_or("-".to_owned(), |(p50, p99, _)| format!("{p50:.1}/{p99:.1}"))
            };
            let max = |v: Vec<f64>| {
                percentile_values(&v).map_or("-".to_owned(), |(_, _, m)| format!("{m:.3}"))
            };
            let deviation = format!(
                "{}/{}",
                max(of_role.iter().filter_map(|f| f.max_deviation_m).collect()),
                max(of_role.iter().filter_map(|f| f.deviation_added_m).collect())
            );
            println!(
                "{:<10} {:>5} {:>22} {:>22} {:>22} {:>18} {:>16} {:>20} {:>16}",
                role.name(),
                of_role.len(),
                pair(
                    of_role
                        .iter()
                        .filter_map(|f| f.detected_after_us())
                        .collect()
                ),
                pair(
                    of_role
                        .iter()
                        .filter_map(|f| f.failsafe_after_us(self.lockstep))
                        .collect()
                ),
                pair_ms(
                    of_role
                        .iter()
                        .filter_map(|f| f.first_output_after_ms())
                        .collect()
                ),
                pair_ms(of_role.iter().filter_map(|f| f.output_gap_ms()).collect()),
                pair_ms(
                    of_role
                        .iter()
                        .filter_map(|f| f.output_gap_baseline.map(|g| g.ms))
                        .collect()
                ),
                deviation,
                max(of_role.iter().filter_map(|f| f.max_tilt_deg).collect()),
            );
        }
        sensor_chaos::print(&self.sensor_faults);
        for c in &self.crashes {
            println!("crash: {c}");
        }
        for l in &self.leaks {
            println!("leak: {l}");
        }
        if let Some(f) = &self.flight.failure {
            println!("failure: {f}");
        }
    }
}

/// (p50, p99, max) of `values`, if any.
fn percentile_values(values: &[f64]) -> Option<(f64, f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some((at(0.5), at(0.99), v[v.len() - 1]))
}

fn percentiles(values: &[f64]) -> serde_json::Value {
    match percentile_values(values) {
        None => serde_json::Value::Null,
        Some((p50, p99, max)) => serde_json::json!({ "p50": p50, "p99": p99, "max": max }),
    }
}

/// Runs the fault-free in-process reference of `options`' configuration and mission.
fn reference(
    options: &FlyOptions,
) -> Result<
    (
        Reference,
        rtflight_laws::sim::StackParams,
        Mission,
        (f64, f64),
    ),
    LaunchError,
> {
    // The fault-free run flies what the stack flies: the same flight, overrides included.
    let flight = options.stack.load()?;
    let (config, mission) = (&flight.config, &flight.mission);
    let params = flight.stack_params()?;
    let mut sim = ReferenceSim::new(&params).map_err(LaunchError::Geometry)?;
    let hz = f64::from(params.schedule.rates().physics_hz);
    let max_steps = options.duration.map_or(3600.0 * hz, |d| d * hz).ceil() as u64;
    let mut positions = Vec::new();
    let mut takeoff_s = None;
    while (positions.len() as u64) < max_steps {
        let t = sim.step();
        if takeoff_s.is_none() && -t.position.z > 2.0 {
            takeoff_s = Some(positions.len() as f64 / hz);
        }
        positions.push(t.position);
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    let end_s = positions.len() as f64 / hz;
    Ok((
        Reference {
            positions,
            takeoff_s: takeoff_s.unwrap_or(end_s),
            end_s,
        },
        params,
        mission.mission,
        (config.plant.home_lat, config.plant.home_lon),
    ))
}

/// The fault times of a plan: `kills` times in [`start`, `end`] [s], one in each of `kills`
/// equal slots, each followed by `needs` seconds of its own; an error when they do not fit.
fn fault_times(
    kills: usize,
    start: f64,
    end: f64,
    needs: f64,
    rng: &mut Rng,
) -> Result<Vec<f64>, ChaosError> {
    if kills == 0 {
        return Ok(Vec::new());
    }
    let slot = (end - start) / kills as f64;
    if slot < needs {
        return Err(ChaosError::DoNotFit {
            kills,
            flight_s: end - start,
            needs_s: needs,
        });
    }
    Ok((0..kills)
        .map(|i| start + i as f64 * slot + rng.uniform() * (slot - needs))
        .collect())
}

/// The roles of `kills` faults: round robin through `roles` in a seeded order.
fn fault_roles(kills: usize, roles: &[Role], rng: &mut Rng) -> Vec<Role> {
    let mut order = roles.to_vec();
    for i in (1..order.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    (0..kills).map(|i| order[i % order.len()]).collect()
}

/// Reads a trajectory file (`rtflight fly --trajectory`).
pub(crate) fn read_trajectory(path: &Path) -> Result<Vec<Row>, TruthCsvError> {
    let text = std::fs::read_to_string(path).map_err(|source| TruthCsvError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let bad_row = |line: usize, what: String| TruthCsvError::Row {
        path: path.to_path_buf(),
        line,
        what,
    };
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .take(11)
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| bad_row(n + 1, e.to_string()))?;
        if v.len() < 11 {
            return Err(bad_row(n + 1, "too few columns".to_owned()));
        }
        let (w, x, y, z) = (v[7], v[8], v[9], v[10]);
        let r22 = w * w - x * x - y * y + z * z;
        rows.push(Row {
            time_s: v[0],
            position: Vec3d::new(v[1], v[2], v[3]),
            vz: v[6],
            tilt_deg: r22.clamp(-1.0, 1.0).acos().to_degrees(),
        });
    }
    Ok(rows)
}

/// The mission as a path of points in home-relative NED [m].
fn mission_path(mission: &Mission, home: (f64, f64)) -> Vec<Vec3d> {
    let projection = MapProjection::new(home.0, home.1);
    let mut points = vec![Vec3d::zeros()];
    let (mut n, mut e, mut alt) = (0.0f64, 0.0f64, 0.0f64);
    for item in mission.items() {
        match item.horizontal {
            Horizontal::Global { lat, lon } => (n, e) = projection.project(lat, lon),
            Horizontal::Local { north, east } => (n, e) = (f64::from(north), f64::from(east)),
            Horizontal::Here => {}
        }
        if item.altitude.is_finite() {
            alt = f64::from(item.altitude);
        }
        let down = if item.kind == ItemKind::Land {
            0.0
        } else {
            -alt
        };
        points.push(Vec3d::new(n, e, down));
    }
    points
}

/// Distance of `p` from the polyline `path` [m].
fn distance_to_path(path: &[Vec3d], p: &Vec3d) -> f64 {
    path.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (a + ab * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Crashes in `rows`: a tilt past 60°, or a touchdown away from the landing point or too fast.
pub(crate) fn crashes(
    rows: &[Row],
    land_target: &Vec3d,
    acceptance_m: f64,
    land_speed: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(r) = rows.iter().find(|r| r.tilt_deg > CRASH_TILT_DEG) {
        out.push(format!(
            "tilted {:.0}° at {:.2} s (more than {CRASH_TILT_DEG}°)",
            r.tilt_deg, r.time_s
        ));
    }
    let mut airborne = false;
    for r in rows {
        let height = -r.position.z;
        if height > 0.5 {
            airborne = true;
        } else if airborne && height < 0.05 {
            airborne = false;
            let horizontal = (r.position.xy() - land_target.xy()).norm();
            if horizontal > acceptance_m + 1.0 || r.vz > 2.5 * land_speed.max(0.5) {
                out.push(format!(
                    "touched the ground at {:.2} s, {horizontal:.1} m from the landing point at {:.1} m/s",
                    r.time_s, r.vz
                ));
            }
        }
    }
    out
}

/// Where the flight writes its ground truth: the caller's `--truth-csv`, or a temporary file
/// of the run's own (`true`: remove it after), set on `fly` under its one spelling.
pub(crate) fn take_truth_csv(fly: &mut FlyOptions, tag: &str) -> (PathBuf, bool) {
    let own = fly.stack.truth_csv().is_none();
    let path = fly
        .stack
        .truth_csv()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| {
            std::env::temp_dir().join(format!("rtflight-{tag}-{}.csv", std::process::id()))
        });
    fly.stack.truth_csv = Some(path.clone());
    fly.stack.deprecated_trajectory = None;
    (path, own)
}

/// Processes and shared-memory files of `vehicle` left after the run.
pub(crate) fn leaks(vehicle: &str, instances: &[i32]) -> Vec<String> {
    let mut out = Vec::new();
    for pid in instances {
        // SAFETY: signal 0 only checks that the process exists.
        if unsafe { libc::kill(*pid, 0) } == 0 {
            out.push(format!("process {pid} is still running"));
        }
    }
    out.extend(
        msg::shm_files(vehicle, msg::ShmFiles::Resources)
            .into_iter()
            .map(|name| format!("/dev/shm/{name}")),
    );
    out
}

/// Runs `rtflight chaos`.
pub fn chaos(options: &ChaosOptions) -> Result<ChaosReport, ChaosError> {
    let lockstep = !options.fly.stack.realtime;
    if options.roles.is_empty() {
        return Err(ChaosError::NoRoles);
    }
    if let Some(role) = options.roles.iter().find(|r| !r.restartable()) {
        return Err(ChaosError::WorldRole(*role));
    }
    if options.kills > msg::MAX_PLANNED_FAULTS {
        return Err(ChaosError::TooManyFaults {
            max: msg::MAX_PLANNED_FAULTS,
        });
    }
    if !(options.downtime_ms.is_finite() && options.downtime_ms >= 0.0) {
        return Err(ChaosError::BadDowntime(options.downtime_ms));
    }
    if options.signal == FaultSignal::Corrupt {
        if !lockstep {
            return Err(ChaosError::CorruptUnseen { role: None });
        }
        let flight = options.fly.stack.load().map_err(LaunchError::from)?;
        if let Some(role) = options
            .roles
            .iter()
            .find(|r| flight.config.supervision(**r).standby != rtflight_config::Standby::Active)
        {
            return Err(ChaosError::CorruptUnseen { role: Some(*role) });
        }
    }
    let (reference, params, mission, home) = reference(&options.fly)?;
    let step_s = params.schedule.step_period_ns() as f64 * 1e-9;
    let mut rng = Rng::new(options.seed ^ 0x6368_616f_735f_7631);
    // Faults fall between take-off (plus a few seconds) and the approach to the landing.
    let start = reference.takeoff_s + 3.0;
    let end = (reference.end_s - 8.0).max(start);
    let downtime_s = options.downtime_ms * 1e-3;
    let times = fault_times(
        options.kills,
        start,
        end,
        downtime_s + MIN_SETTLE_S,
        &mut rng,
    )?;
    let roles = fault_roles(options.kills, &options.roles, &mut rng);
    sensor_chaos::check(&options.sensors)?;
    let sensor_times = fault_times(
        options.sensors.count,
        start,
        end,
        options.sensors.duration_s + sensor_chaos::AFTER_FAULT_S,
        &mut rng,
    )?;
    // The plant reads the sensor faults from the configuration: the flight's, with the plan.
    let flight = if options.sensors.count > 0 {
        Some(options.fly.stack.load().map_err(LaunchError::from)?)
    } else {
        None
    };
    let imus = flight.as_ref().map_or(1, |f| {
        f.config
            .plant
            .SIM_IMU_COUNT
            .min(rtflight_laws::model::MAX_IMUS as u32) as u8
    });
    let sensor_plan = sensor_chaos::plan(&options.sensors, &sensor_times, imus, &mut rng);
    let mut fly_options = options.fly.clone();
    let sensor_flight = if let (false, Some(mut flight)) = (sensor_plan.is_empty(), flight) {
        flight
            .config
            .sensor_faults
            .extend(sensor_plan.iter().copied());
        let faulted = flight.stack_params().map_err(LaunchError::from)?;
        let path = sensor_chaos::write_config(&flight.config.to_toml())?;
        fly_options.stack.config = Some(path.clone());
        let home = &flight.config.plant;
        Some((path, faulted, (home.home_lat, home.home_lon, home.home_alt)))
    } else {
        None
    };
    // A chaos run that goes wrong must still end: a minute past the fault-free run.
    fly_options.duration.get_or_insert(reference.end_s + 60.0);
    let (trajectory, own_trajectory) = take_truth_csv(&mut fly_options, "chaos");
    fly_options.chaos = Some(if lockstep {
        let mut plan = GoCommand::new(0);
        plan.downtime_steps = (downtime_s / step_s).round() as u64;
        plan.fault_count = times.len();
        for (i, (t, role)) in times.iter().zip(&roles).enumerate() {
            plan.faults[i] = PlannedFault {
                step: (t / step_s).round() as u64,
                role: *role as u8,
                signal: options.signal as u8,
                reserved: [0; 6],
            };
        }
        Injection::Lockstep(Box::new(plan))
    } else {
        Injection::Realtime(
            times
                .iter()
                .zip(&roles)
                .map(|(t, r)| (Duration::from_secs_f64(*t), *r, options.signal))
                .collect(),
        )
    });
    let flight = fly(&fly_options);
    if let Some((path, _, _)) = &sensor_flight {
        sensor_chaos::remove_config(path);
    }
    if flight.is_err() && own_trajectory {
        let _ = std::fs::remove_file(&trajectory);
    }
    let flight = flight?;
    let rows = read_trajectory(&trajectory).map_err(ChaosError::Truth);
    if own_trajectory {
        let _ = std::fs::remove_file(&trajectory);
    }
    let rows = rows?;
    let path = mission_path(&mission, home);
    let deviation_at = |i: usize, r: &Row| -> f64 {
        if lockstep {
            reference
                .positions
                .get(i)
                .map_or(f64::NAN, |p| (r.position - p).norm())
        } else {
            distance_to_path(&path, &r.position)
        }
    };
    let deviation: Vec<(f64, f64)> = rows
        .iter()
        .enumerate()
        .step_by(8)
        .map(|(i, r)| (r.time_s, deviation_at(i, r)))
        .filter(|(_, d)| d.is_finite())
        .collect();
    let mut flight = flight;
    let fault_times: Vec<f64> = flight.faults.iter().map(|f| f.sim_time_s).collect();
    for (n, f) in flight.faults.iter_mut().enumerate() {
        let from = f.sim_time_s;
        let rejoin = f
            .first_output_ns
            .map_or(0.0, |t| t.saturating_sub(f.signal_ns) as f64 * 1e-9);
        let mut to = from + if lockstep { downtime_s } else { rejoin } + RECOVERY_WINDOW_S;
        if let Some(next) = fault_times.get(n + 1) {
            to = to.min(*next);
        }
        let window = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.time_s >= from && r.time_s <= to);
        let (mut dev, mut tilt, mut at_fault) = (0.0f64, 0.0f64, None);
        for (i, r) in window {
            let d = deviation_at(i, r);
            if d.is_finite() {
                dev = dev.max(d);
                at_fault.get_or_insert(d);
            }
            tilt = tilt.max(r.tilt_deg);
        }
        f.max_deviation_m = Some(dev);
        f.deviation_added_m = Some((dev - at_fault.unwrap_or(0.0)).max(0.0));
        f.max_tilt_deg = Some(tilt);
    }
    let land_target = mission_final_target(&mission, home.0, home.1);
    let crashes = crashes(
        &rows,
        &land_target,
        f64::from(params.commander.navigator.acceptance_radius),
        f64::from(params.position.mission.land_speed),
    );
    let sensor_faults = match &sensor_flight {
        None => Vec::new(),
        Some((_, faulted, home)) => {
            let hz = f64::from(params.schedule.rates().physics_hz);
            let errors = sensor_chaos::estimate_errors(faulted, *home, rows.len() as u64)?;
            let truth: Vec<(f64, Vec3d, f64, f64)> = rows
                .iter()
                .map(|r| (r.time_s, r.position, r.vz, r.tilt_deg))
                .collect();
            let fault_free: &[Vec3d] = if lockstep { &reference.positions } else { &[] };
            sensor_chaos::measure(
                &sensor_plan,
                &sensor_chaos::Evidence {
                    events: &flight.events,
                    rows: &truth,
                    fault_free,
                    estimate_errors: &errors,
                    hz,
                    land_speed: f64::from(params.position.mission.land_speed),
                },
            )
        }
    };
    let config = options.fly.stack.load().map_err(LaunchError::from)?.config;
    let pids: Vec<i32> = flight.instance_pids.clone();
    let leaks = leaks(&config.vehicle.name, &pids);
    let report = ChaosReport {
        flight,
        lockstep,
        planned: times.len(),
        crashes,
        leaks,
        deviation,
        sensor_faults,
    };
    if let Some(dir) = &options.fly.report {
        write_report(dir, &report).map_err(ChaosError::Output)?;
    }
    Ok(report)
}

/// `chaos.json` and `deviation.svg` (deviation over time, faults marked) in `dir`.
pub fn write_report(dir: &Path, report: &ChaosReport) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(OutputError::create(dir))?;
    let json = dir.join("chaos.json");
    std::fs::write(&json, format!("{:#}\n", report.to_json())).map_err(OutputError::io(&json))?;
    plot_deviation(&dir.join("deviation.svg"), report)
}

fn plot_deviation(path: &PathBuf, report: &ChaosReport) -> Result<(), OutputError> {
    use plotters::prelude::*;
    let x_max = report.deviation.last().map_or(1.0, |(t, _)| *t).max(1.0);
    let y_max = report.deviation.iter().map(|(_, d)| *d).fold(0.1, f64::max) * 1.2;
    let root = SVGBackend::new(path, (1100, 600)).into_drawing_area();
    let err = |e: &dyn std::fmt::Debug| OutputError::Plot {
        path: path.clone(),
        detail: format!("{e:?}"),
    };
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let caption = if report.lockstep {
        "Position deviation from the fault-free run (lockstep), faults marked"
    } else {
        "Position deviation from the mission path (real time), faults marked"
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..x_max, 0f64..y_max)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("simulated time [s]")
        .y_desc("deviation [m]")
        .draw()
        .map_err(|e| err(&e))?;
    for f in report.faults() {
        let x = f.sim_time_s;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, y_max)],
                RED.mix(0.35),
            )))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(std::iter::once(Text::new(
                f.role.name().to_owned(),
                (x, y_max * 0.97),
                ("sans-serif", 11).into_font().color(&RED),
            )))
            .map_err(|e| err(&e))?;
    }
    draw_lines(
        &mut chart,
        vec![("deviation".to_owned(), report.deviation.clone())],
        path,
    )?;
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn a_fault_not_injected_or_without_effect_fails_the_run() {
        let fault = |injected: bool, exit: &str| {
            let mut f = FaultRecord::new(Role::Mixer, "segv", injected, 0);
            f.exit = exit.to_owned();
            f
        };
        let died = "was killed by signal 11 (SIGSEGV)";
        let all = [fault(true, died), fault(true, died)];
        let c = FaultCounts::of(2, all.iter());
        assert_eq!((c.injected, c.effective), (2, 2));
        assert!(c.all_effective());
        // One of two planned never sent (its target was not up).
        assert!(!FaultCounts::of(2, all[..1].iter()).all_effective());
        // Sent, and the target ran on.
        let survived = [fault(true, died), fault(true, "")];
        let c = FaultCounts::of(2, survived.iter());
        assert_eq!((c.injected, c.effective), (2, 1));
        assert!(!c.all_effective());
        // An unplanned death is no injected fault.
        let unplanned = [fault(true, died), fault(false, "crash")];
        assert!(FaultCounts::of(1, unplanned.iter()).all_effective());
    }

    #[test]
    fn fault_times_keep_their_spacing_and_refuse_what_does_not_fit() {
        let mut rng = Rng::new(7);
        let t = fault_times(10, 10.0, 20.0, 0.5, &mut rng).unwrap();
        assert_eq!(t.len(), 10);
        for w in t.windows(2) {
            assert!(w[1] - w[0] >= 0.5, "{w:?}");
        }
        assert!(t.iter().all(|x| (10.0..=20.0).contains(x)));
        let e = fault_times(30, 10.0, 20.0, 0.5, &mut Rng::new(7)).unwrap_err();
        assert!(matches!(e, ChaosError::DoNotFit { kills: 30, .. }), "{e:?}");
        assert!(e.to_string().contains("30 faults do not fit"), "{e}");
    }

    #[test]
    fn fault_roles_cover_every_role_once_per_round() {
        let roles = [Role::Estimator, Role::Attitude, Role::Mixer];
        let r = fault_roles(6, &roles, &mut Rng::new(1));
        for role in roles {
            assert_eq!(r.iter().filter(|x| **x == role).count(), 2);
        }
        assert_eq!(r[..3], r[3..]);
    }

    #[test]
    fn distance_to_a_path_is_the_nearest_segment() {
        let path = [
            Vec3d::zeros(),
            Vec3d::new(0.0, 0.0, -10.0),
            Vec3d::new(10.0, 0.0, -10.0),
        ];
        assert!((distance_to_path(&path, &Vec3d::new(5.0, 2.0, -10.0)) - 2.0).abs() < 1e-12);
        assert!((distance_to_path(&path, &Vec3d::new(-1.0, 0.0, -5.0)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_touchdown_away_from_the_landing_point_is_a_crash() {
        let row = |t: f64, x: f64, z: f64, vz: f64| Row {
            time_s: t,
            position: Vec3d::new(x, 0.0, z),
            vz,
            tilt_deg: 0.0,
        };
        let target = Vec3d::zeros();
        let landing = [row(0.0, 0.0, -5.0, 0.7), row(1.0, 0.0, -0.01, 0.5)];
        assert!(crashes(&landing, &target, 2.0, 0.7).is_empty());
        let away = [row(0.0, 20.0, -5.0, 0.7), row(1.0, 20.0, -0.01, 0.5)];
        assert_eq!(crashes(&away, &target, 2.0, 0.7).len(), 1);
        let hard = [row(0.0, 0.0, -5.0, 6.0), row(1.0, 0.0, -0.01, 6.0)];
        assert_eq!(crashes(&hard, &target, 2.0, 0.7).len(), 1);
        let mut tilted = landing;
        tilted[0].tilt_deg = 75.0;
        assert_eq!(crashes(&tilted, &target, 2.0, 0.7).len(), 1);
    }

    fn options() -> ChaosOptions {
        ChaosOptions {
            fly: FlyOptions::default(),
            kills: 2,
            seed: 1,
            roles: vec![Role::Attitude],
            signal: FaultSignal::Kill,
            downtime_ms: 50.0,
            sensors: SensorChaos::default(),
        }
    }

    #[test]
    fn a_plan_that_cannot_be_flown_is_refused_before_anything_runs() {
        let refused = |o: ChaosOptions| chaos(&o).err().unwrap();
        let e = refused(ChaosOptions {
            roles: Vec::new(),
            ..options()
        });
        assert!(matches!(e, ChaosError::NoRoles), "{e:?}");
        let e = refused(ChaosOptions {
            roles: vec![Role::Attitude, Role::Plant],
            ..options()
        });
        assert!(matches!(e, ChaosError::WorldRole(Role::Plant)), "{e:?}");
        assert!(e.to_string().contains("simulated world"), "{e}");
        let e = refused(ChaosOptions {
            kills: msg::MAX_PLANNED_FAULTS + 1,
            ..options()
        });
        assert!(matches!(e, ChaosError::TooManyFaults { .. }), "{e:?}");
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let e = refused(ChaosOptions {
                downtime_ms: bad,
                ..options()
            });
            assert!(matches!(e, ChaosError::BadDowntime(_)), "{e:?}");
        }
    }

    #[test]
    fn a_truth_csv_that_is_not_one_is_an_error_naming_the_line() {
        let dir = std::env::temp_dir().join(format!("rtflight-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("truth.csv");
        let header = "t,x,y,z,vx,vy,vz,qw,qx,qy,qz\n";
        std::fs::write(&path, format!("{header}0,1,2,3,0,0,0,1,0,0,0\n0.004,1,2\n")).unwrap();
        let e = read_trajectory(&path).unwrap_err();
        assert!(matches!(e, TruthCsvError::Row { line: 3, .. }), "{e:?}");
        assert!(e.to_string().ends_with("line 3: too few columns"), "{e}");
        std::fs::write(&path, format!("{header}0,1,x,3,0,0,0,1,0,0,0\n")).unwrap();
        let e = read_trajectory(&path).unwrap_err();
        assert!(matches!(e, TruthCsvError::Row { line: 2, .. }), "{e:?}");
        std::fs::write(&path, format!("{header}0,1,2,3,0,0,-0.5,1,0,0,0\n")).unwrap();
        let rows = read_trajectory(&path).unwrap();
        assert_eq!(rows.len(), 1);
        assert!((rows[0].vz + 0.5).abs() < 1e-12 && rows[0].tilt_deg.abs() < 1e-9);
        std::fs::remove_dir_all(&dir).unwrap();
        let e = read_trajectory(&path).unwrap_err();
        assert!(matches!(e, TruthCsvError::Read { .. }), "{e:?}");
    }
}
