//! `rtflight compare`: mission-mode setpoint generation compared on the seed paper's scenario
//! and the survey. Each mission is flown by the in-process reference (bit-identical to a
//! lockstep `fly`) with `trajectory = "v1.6.5"`, `"px4"` and `"step"`, and the first
//! mission also with the seed paper's linearised attitude conversion (Eq. 14) beside PX4's
//! geometric one, same gains.
//!
//! It reports max tilt, max horizontal speed, time to complete, cross-track error and
//! overshoot per flight, and writes SVG plots: speed against distance to the waypoint per leg
//! (steps I–III next to the jerk-limited profile), tilt over time, and the paper's Fig. 14
//! (position and attitude against time), Fig. 15 (heading and line of sight in the x–y plane)
//! and Fig. 16 (geometric against linearised conversion), redrawn from the runs.

use clap::Args;
use rtflight_config::{Config, MissionFile};
use rtflight_launcher::report::{line_chart, xy_chart};
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::mission::SetpointKind;
use rtflight_laws::sim::ReferenceSim;
use rtflight_laws::stages::position::MissionTrajectory;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `rtflight compare`.
#[derive(Args, Debug, Clone)]
pub struct CompareArgs {
    /// Configuration file (default: the embedded x500 configuration).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A mission to fly; repeat for more (default: the embedded paper scenario, then the
    /// survey). The paper's figures are drawn from the first.
    #[arg(long)]
    pub mission: Vec<PathBuf>,
    /// Write report.json and the SVG plots to this directory (created if absent).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Longest flight [s simulated]; a flight not done by then counts as incomplete.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Compare the estimators instead: the complementary pair and the EKF fly each mission
    /// on the same seed and every `estimation` figure is set side by side (no plots).
    #[arg(long, conflicts_with = "out")]
    pub estimators: bool,
    /// With --estimators: fly each mission on this many seeds (the configuration's `[plant]
    /// seed` and the next ones) and pool every figure over them. One seed draws one GPS
    /// wander, and the wander dominates the position figures.
    #[arg(long, default_value_t = 1, requires = "estimators", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub seeds: u32,
}

/// The setpoint generations compared, in table order.
const TRAJECTORIES: [MissionTrajectory; 3] = [
    MissionTrajectory::V165,
    MissionTrajectory::Px4,
    MissionTrajectory::Step,
];
/// A leg shorter than this is a hold, not a leg [m].
const MIN_LEG_M: f64 = 0.5;
/// Plot one point in this many physics steps (100 Hz at 800 Hz).
const PLOT_DECIMATION: usize = 8;

/// One physics step of a flight, as the comparison uses it (NED, SI, angles in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    t: f64,
    position: [f64; 3],
    velocity: [f64; 3],
    /// Roll, pitch, yaw of the vehicle.
    euler: [f64; 3],
    /// Roll, pitch, yaw of the attitude setpoint.
    euler_sp: [f64; 3],
    tilt: f64,
    /// The mission item being flown to.
    target: Option<Target>,
}

/// The current mission setpoint: where the vehicle flies to, and from where.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Target {
    from: Option<[f64; 2]>,
    to: [f64; 3],
    /// A waypoint, with or without a hold there (not a takeoff or a landing).
    waypoint: bool,
}

/// One leg flown: from → to, and the points (indices) while it was the current one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    from: [f64; 2],
    to: [f64; 2],
    start: usize,
    end: usize,
}

impl Leg {
    fn unit(&self) -> [f64; 2] {
        let (x, y) = (self.to[0] - self.from[0], self.to[1] - self.from[1]);
        let l = x.hypot(y);
        [x / l, y / l]
    }
}

/// One flight of the comparison.
struct Flight {
    mission: String,
    trajectory: String,
    conversion: AttitudeSetpointConversion,
    points: Vec<Point>,
    completed: bool,
}

/// What the table reports of one flight.
#[derive(Debug, Clone, PartialEq)]
struct Metrics {
    max_tilt_deg: f64,
    max_speed_m_s: f64,
    time_s: Option<f64>,
    cross_track_max_m: f64,
    cross_track_rms_m: f64,
    overshoot_max_m: f64,
    legs: Vec<LegMetrics>,
}

/// Per leg: cross-track error while it is flown, overshoot past its end (along it, until the
/// leg after the next begins), and the speed where the navigator switched to the next item.
#[derive(Debug, Clone, PartialEq)]
struct LegMetrics {
    from: [f64; 2],
    to: [f64; 2],
    cross_track_max_m: f64,
    overshoot_m: f64,
    speed_at_switch_m_s: f64,
}

fn speed_xy(p: &Point) -> f64 {
    p.velocity[0].hypot(p.velocity[1])
}

/// The legs of a flight, in order: runs of points with the same waypoint target that has a
/// start at least [`MIN_LEG_M`] away.
fn legs(points: &[Point]) -> Vec<Leg> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < points.len() {
        let target = points[i].target;
        let mut j = i + 1;
        while j < points.len() && points[j].target == target {
            j += 1;
        }
        if let Some(Target {
            from: Some(from),
            to,
            waypoint: true,
        }) = target
            && (to[0] - from[0]).hypot(to[1] - from[1]) >= MIN_LEG_M
        {
            out.push(Leg {
                from,
                to: [to[0], to[1]],
                start: i,
                end: j,
            });
        }
        i = j;
    }
    out
}

/// Distance of `p` from the line through `leg` (horizontal) [m].
fn cross_track(leg: &Leg, p: &Point) -> f64 {
    let u = leg.unit();
    let (dx, dy) = (p.position[0] - leg.from[0], p.position[1] - leg.from[1]);
    (dx * u[1] - dy * u[0]).abs()
}

/// How far `p` is past the end of `leg`, along it (negative: not there yet) [m].
fn past_end(leg: &Leg, p: &Point) -> f64 {
    let u = leg.unit();
    (p.position[0] - leg.to[0]) * u[0] + (p.position[1] - leg.to[1]) * u[1]
}

fn metrics(flight: &Flight) -> Metrics {
    let points = &flight.points;
    let legs = legs(points);
    let mut sum_sq = 0.0;
    let mut n = 0usize;
    let mut leg_metrics = Vec::with_capacity(legs.len());
    for (k, leg) in legs.iter().enumerate() {
        let flown = &points[leg.start..leg.end];
        let xt_max = flown
            .iter()
            .map(|p| cross_track(leg, p))
            .fold(0.0, f64::max);
        sum_sq += flown
            .iter()
            .map(|p| cross_track(leg, p).powi(2))
            .sum::<f64>();
        n += flown.len();
        // Past the end: from the leg's start until the leg after the next begins.
        let window_end = legs.get(k + 2).map_or(points.len(), |l| l.start);
        let overshoot = points[leg.start..window_end]
            .iter()
            .map(|p| past_end(leg, p))
            .fold(0.0, f64::max);
        leg_metrics.push(LegMetrics {
            from: leg.from,
            to: leg.to,
            cross_track_max_m: xt_max,
            overshoot_m: overshoot,
            speed_at_switch_m_s: flown.last().map_or(f64::NAN, speed_xy),
        });
    }
    Metrics {
        max_tilt_deg: points
            .iter()
            .map(|p| p.tilt)
            .fold(0.0, f64::max)
            .to_degrees(),
        max_speed_m_s: points.iter().map(speed_xy).fold(0.0, f64::max),
        time_s: flight.completed.then(|| points.last().map_or(0.0, |p| p.t)),
        cross_track_max_m: leg_metrics
            .iter()
            .map(|l| l.cross_track_max_m)
            .fold(0.0, f64::max),
        cross_track_rms_m: if n > 0 {
            (sum_sq / n as f64).sqrt()
        } else {
            0.0
        },
        overshoot_max_m: leg_metrics
            .iter()
            .map(|l| l.overshoot_m)
            .fold(0.0, f64::max),
        legs: leg_metrics,
    }
}

/// Roll, pitch, yaw (ZYX) of a unit quaternion (w, x, y, z) [rad].
fn euler(w: f64, x: f64, y: f64, z: f64) -> [f64; 3] {
    [
        (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y)),
        (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin(),
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)),
    ]
}

/// Flies `mission` with `trajectory` and `conversion` on `config` in the reference.
fn fly_reference(
    config: &Config,
    mission: &MissionFile,
    trajectory: MissionTrajectory,
    conversion: AttitudeSetpointConversion,
    duration_s: f64,
) -> Result<Flight, String> {
    let overrides = rtflight_config::Overrides {
        trajectory: Some(trajectory),
        attitude_setpoint: Some(conversion),
        ..Default::default()
    };
    let flight = rtflight_config::Flight::new(config.clone(), mission.clone(), &overrides)
        .map_err(|e| e.to_string())?;
    let config = &flight.config;
    let params = flight.stack_params().map_err(|e| e.to_string())?;
    let mut sim =
        ReferenceSim::new(&params).map_err(|e| format!("{}: [mixer] {e}", config.file))?;
    let step_s = params.schedule.step_period_ns() as f64 * 1e-9;
    let max_steps = (duration_s / step_s).ceil() as u64;
    let mut points = Vec::with_capacity(max_steps.min(1 << 20) as usize);
    let mut completed = false;
    while sim.next_step() < max_steps {
        let truth = sim.step();
        let store = sim.store();
        let q = truth.attitude;
        let r22 = q.w * q.w - q.i * q.i - q.j * q.j + q.k * q.k;
        let euler_sp = store.attitude_setpoint.map_or([f64::NAN; 3], |s| {
            let q = s.value.q_d;
            euler(q.w.into(), q.i.into(), q.j.into(), q.k.into())
        });
        // The targets in the ground truth's frame (home-relative NED), from their lat/lon
        // and altitude: the estimator's local origin is off home by its GPS error at start.
        let (home_lat, home_lon, home_alt) = (
            config.plant.home_lat,
            config.plant.home_lon,
            config.plant.home_alt,
        );
        let ne = |lat: f64, lon: f64| {
            let (n, e) = rtflight_laws::geo::vector_to(home_lat, home_lon, lat, lon);
            [n, e]
        };
        let target = store.setpoint.and_then(|s| {
            let t = s.value;
            let c = t.current;
            (c.valid && c.kind != SetpointKind::Idle && c.lat.is_finite()).then(|| {
                let [n, e] = ne(c.lat, c.lon);
                Target {
                    from: (t.previous.valid && t.previous.lat.is_finite())
                        .then(|| ne(t.previous.lat, t.previous.lon)),
                    to: [n, e, home_alt - f64::from(c.alt)],
                    waypoint: matches!(c.kind, SetpointKind::Position | SetpointKind::Loiter),
                }
            })
        });
        points.push(Point {
            t: sim.next_step() as f64 * step_s,
            position: truth.position.into(),
            velocity: truth.velocity.into(),
            euler: euler(q.w, q.i, q.j, q.k),
            euler_sp,
            tilt: r22.clamp(-1.0, 1.0).acos(),
            target,
        });
        if sim.status().is_some_and(|s| s.mission_completed) {
            completed = true;
            break;
        }
    }
    Ok(Flight {
        mission: mission.name.clone(),
        trajectory: trajectory.name().to_owned(),
        conversion,
        points,
        completed,
    })
}

fn conversion_name(c: AttitudeSetpointConversion) -> &'static str {
    c.name()
}

fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

fn to_json(flight: &Flight, m: &Metrics) -> serde_json::Value {
    serde_json::json!({
        "mission": flight.mission,
        "trajectory": flight.trajectory,
        "attitude_setpoint": conversion_name(flight.conversion),
        "completed": flight.completed,
        "time_s": m.time_s.map(|t| round(t, 3)),
        "max_tilt_deg": round(m.max_tilt_deg, 3),
        "max_speed_m_s": round(m.max_speed_m_s, 3),
        "cross_track_max_m": round(m.cross_track_max_m, 4),
        "cross_track_rms_m": round(m.cross_track_rms_m, 4),
        "overshoot_max_m": round(m.overshoot_max_m, 4),
        "legs": m.legs.iter().map(|l| serde_json::json!({
            "from_ne_m": [round(l.from[0], 3), round(l.from[1], 3)],
            "to_ne_m": [round(l.to[0], 3), round(l.to[1], 3)],
            "cross_track_max_m": round(l.cross_track_max_m, 4),
            "overshoot_m": round(l.overshoot_m, 4),
            "speed_at_switch_m_s": round(l.speed_at_switch_m_s, 3),
        })).collect::<Vec<_>>(),
    })
}

fn table(rows: &[(&Flight, Metrics)]) -> String {
    let mut s = format!(
        "{:<10} {:<7} {:<10} {:>8} {:>9} {:>10} {:>13} {:>13} {:>10}\n",
        "mission",
        "setpoint",
        "attitude",
        "time [s]",
        "tilt [°]",
        "speed [m/s]",
        "xtrack max [m]",
        "xtrack rms [m]",
        "overshoot [m]"
    );
    for (f, m) in rows {
        let time = m
            .time_s
            .map_or_else(|| "incomplete".to_owned(), |t| format!("{t:.1}"));
        s.push_str(&format!(
            "{:<10} {:<8} {:<10} {:>8} {:>9.1} {:>11.2} {:>14.3} {:>14.3} {:>13.3}\n",
            f.mission,
            f.trajectory,
            conversion_name(f.conversion),
            time,
            m.max_tilt_deg,
            m.max_speed_m_s,
            m.cross_track_max_m,
            m.cross_track_rms_m,
            m.overshoot_max_m
        ));
    }
    s
}

/// `points` decimated for a plot, as (x, y) by `f`.
fn series(points: &[Point], f: impl Fn(&Point) -> (f64, f64)) -> Vec<(f64, f64)> {
    points.iter().step_by(PLOT_DECIMATION).map(f).collect()
}

/// A file name from a mission name.
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The plots of one mission: speed against distance per leg, and tilt over time.
fn mission_plots(dir: &Path, flights: &[&Flight]) -> Result<Vec<PathBuf>, String> {
    let Some(first) = flights.first() else {
        return Ok(Vec::new());
    };
    let stem = file_stem(&first.mission);
    let mut files = Vec::new();
    let legs_of: Vec<Vec<Leg>> = flights.iter().map(|f| legs(&f.points)).collect();
    let count = legs_of.iter().map(Vec::len).max().unwrap_or(0);
    for k in 0..count {
        let lines = flights
            .iter()
            .zip(&legs_of)
            .filter_map(|(f, legs)| {
                let leg = legs.get(k)?;
                let pts = f.points[leg.start..leg.end]
                    .iter()
                    .step_by(PLOT_DECIMATION / 2)
                    .map(|p| {
                        let d = (p.position[0] - leg.to[0]).hypot(p.position[1] - leg.to[1]);
                        (d, speed_xy(p))
                    })
                    .collect();
                Some((f.trajectory.clone(), pts))
            })
            .collect();
        let path = dir.join(format!("speed_vs_distance_{stem}_leg{}.svg", k + 1));
        let leg = legs_of.iter().find_map(|l| l.get(k)).copied();
        let caption = leg.map_or_else(String::new, |l| {
            format!(
                "{}: horizontal speed against distance to waypoint {} (N {:.1}, E {:.1} m), flown right to left",
                first.mission,
                k + 1,
                l.to[0],
                l.to[1]
            )
        });
        line_chart(
            &path,
            &caption,
            "distance to the waypoint [m]",
            "horizontal speed [m/s]",
            lines,
        )
        .map_err(|e| e.to_string())?;
        files.push(path);
    }
    let path = dir.join(format!("tilt_{stem}.svg"));
    line_chart(
        &path,
        &format!("{}: tilt over time", first.mission),
        "time [s]",
        "tilt [°]",
        flights
            .iter()
            .map(|f| {
                (
                    f.trajectory.clone(),
                    series(&f.points, |p| (p.t, p.tilt.to_degrees())),
                )
            })
            .collect(),
    )
    .map_err(|e| e.to_string())?;
    files.push(path);
    Ok(files)
}

/// Position (north, east, altitude) and attitude (roll, pitch, yaw) against time of
/// `flights`, each labelled by `label`: the paper's Fig. 14 (one flight) and Fig. 16 (two).
fn position_and_attitude(
    dir: &Path,
    figure: &str,
    caption: &str,
    flights: &[(&Flight, &str)],
    with_setpoints: bool,
) -> Result<Vec<PathBuf>, String> {
    let mut position = Vec::new();
    let mut attitude = Vec::new();
    for (f, label) in flights {
        let tag = |what: &str| {
            if label.is_empty() {
                what.to_owned()
            } else {
                format!("{what} ({label})")
            }
        };
        position.push((tag("north"), series(&f.points, |p| (p.t, p.position[0]))));
        position.push((tag("east"), series(&f.points, |p| (p.t, p.position[1]))));
        position.push((
            tag("altitude"),
            series(&f.points, |p| (p.t, -p.position[2])),
        ));
        for (i, name) in ["roll", "pitch", "yaw"].into_iter().enumerate() {
            attitude.push((
                tag(name),
                series(&f.points, |p| (p.t, p.euler[i].to_degrees())),
            ));
        }
        if with_setpoints {
            let target = |i: usize, sign: f64| {
                series(&f.points, move |p| {
                    (p.t, p.target.map_or(f64::NAN, |t| sign * t.to[i]))
                })
            };
            position.push((tag("north target"), target(0, 1.0)));
            position.push((tag("east target"), target(1, 1.0)));
            position.push((tag("altitude target"), target(2, -1.0)));
            for (i, name) in ["roll", "pitch", "yaw"].into_iter().enumerate() {
                attitude.push((
                    tag(&format!("{name} setpoint")),
                    series(&f.points, |p| (p.t, p.euler_sp[i].to_degrees())),
                ));
            }
        }
    }
    let pos_path = dir.join(format!("{figure}_position.svg"));
    line_chart(
        &pos_path,
        &format!("{caption}: position"),
        "time [s]",
        "[m]",
        position,
    )
    .map_err(|e| e.to_string())?;
    let att_path = dir.join(format!("{figure}_attitude.svg"));
    line_chart(
        &att_path,
        &format!("{caption}: attitude"),
        "time [s]",
        "[°]",
        attitude,
    )
    .map_err(|e| e.to_string())?;
    Ok(vec![pos_path, att_path])
}

/// The paper's Fig. 15: the path in the x–y plane (east right, north up), with the heading
/// and the line of sight to the target drawn along it every 0.25 s of the legs.
fn line_of_sight(dir: &Path, flight: &Flight) -> Result<Vec<PathBuf>, String> {
    let legs = legs(&flight.points);
    let Some(first) = legs.first() else {
        eprintln!(
            "rtflight compare: {} has no leg between waypoints: no Fig. 15",
            flight.mission
        );
        return Ok(Vec::new());
    };
    let last = legs.last().map_or(first.end, |l| l.end);
    let span = legs
        .iter()
        .map(|l| (l.to[0] - l.from[0]).hypot(l.to[1] - l.from[1]))
        .fold(0.0, f64::max);
    let tick = span * 0.08;
    let step_s = flight.points.get(1).map_or(1.0, |p| p.t) - flight.points[0].t;
    let every = ((0.25 / step_s).round() as usize).max(1);
    let mut heading = Vec::new();
    let mut sight = Vec::new();
    for p in flight.points[first.start..last].iter().step_by(every) {
        let (n, e) = (p.position[0], p.position[1]);
        let yaw = p.euler[2];
        heading.push([(e, n), (e + tick * yaw.sin(), n + tick * yaw.cos())]);
        if let Some(t) = p.target {
            let (dn, de) = (t.to[0] - n, t.to[1] - e);
            let d = dn.hypot(de);
            if d > 0.05 {
                sight.push([(e, n), (e + tick * de / d, n + tick * dn / d)]);
            }
        }
    }
    let path_pts = flight.points[first.start.saturating_sub(1)..]
        .iter()
        .step_by(PLOT_DECIMATION)
        .map(|p| (p.position[1], p.position[0]))
        .collect();
    let targets = legs
        .iter()
        .flat_map(|l| [(l.from[1], l.from[0]), (l.to[1], l.to[0])])
        .collect();
    let path = dir.join("fig15_line_of_sight.svg");
    xy_chart(
        &path,
        &format!(
            "{} ({}): heading and line of sight in the x–y plane",
            flight.mission, flight.trajectory
        ),
        "east [m]",
        "north [m]",
        vec![
            ("path".to_owned(), path_pts),
            ("planned legs".to_owned(), targets),
        ],
        vec![
            ("heading".to_owned(), heading),
            ("line of sight to the target".to_owned(), sight),
        ],
    )
    .map_err(|e| e.to_string())?;
    Ok(vec![path])
}

/// Runs the comparison.
pub fn run(args: &CompareArgs) -> Result<ExitCode, String> {
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(format!(
            "--duration {}: must be a positive number of seconds",
            args.duration
        ));
    }
    let (config, _) = crate::sim::load(args.config.as_deref(), None)?;
    let missions: Vec<MissionFile> = if args.mission.is_empty() {
        vec![
            rtflight_config::paper_mission().map_err(|e| e.to_string())?,
            rtflight_config::default_mission().map_err(|e| e.to_string())?,
        ]
    } else {
        args.mission
            .iter()
            .map(|p| rtflight_config::load_mission(p).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?
    };
    if args.estimators {
        return crate::compare_estimators::run(
            &config,
            &missions,
            args.duration,
            args.seeds,
            args.json,
        );
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    use AttitudeSetpointConversion::{Geometric, Linearized};
    // Every mission with each generation; the first also with the linearised conversion
    // (paper Eq. 14), for Fig. 16 and its rows of the table.
    let mut flights = Vec::new();
    for (i, mission) in missions.iter().enumerate() {
        let conversions: &[AttitudeSetpointConversion] = if i == 0 {
            &[Geometric, Linearized]
        } else {
            &[Geometric]
        };
        for &c in conversions {
            for t in TRAJECTORIES {
                flights.push(fly_reference(&config, mission, t, c, args.duration)?);
            }
        }
    }
    let first = &missions[0];
    let own = first
        .trajectory
        .unwrap_or(config.position.trajectory)
        .name();
    let rows: Vec<(&Flight, Metrics)> = flights.iter().map(|f| (f, metrics(f))).collect();
    let mut files = Vec::new();
    if let Some(dir) = &args.out {
        for mission in &missions {
            let of_mission: Vec<&Flight> = flights
                .iter()
                .filter(|f| f.mission == mission.name && f.conversion == Geometric)
                .collect();
            files.extend(mission_plots(dir, &of_mission)?);
        }
        let geometric = flights
            .iter()
            .find(|f| f.mission == first.name && f.trajectory == own && f.conversion == Geometric)
            .ok_or("no geometric flight of the first mission")?;
        let linearized = flights
            .iter()
            .find(|f| f.mission == first.name && f.trajectory == own && f.conversion == Linearized)
            .ok_or("no linearised flight of the first mission")?;
        let caption = format!("{} ({})", first.name, own);
        files.extend(position_and_attitude(
            dir,
            "fig14",
            &caption,
            &[(geometric, "")],
            true,
        )?);
        files.extend(line_of_sight(dir, geometric)?);
        files.extend(position_and_attitude(
            dir,
            "fig16",
            &format!("{caption}, geometric against linearised, same gains"),
            &[(geometric, "geometric"), (linearized, "linearized")],
            false,
        )?);
    }
    let json = serde_json::json!({
        "config": config.file,
        "runs": rows.iter().map(|(f, m)| to_json(f, m)).collect::<Vec<_>>(),
        "files": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    });
    if let Some(dir) = &args.out {
        let path = dir.join("report.json");
        let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
        std::fs::write(&path, text + "\n")
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if args.json {
        println!("{json}");
    } else {
        print!("{}", table(&rows));
        for f in &files {
            println!("wrote {}", f.display());
        }
    }
    Ok(if flights.iter().all(|f| f.completed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a zero, a copy, a parsed or decoded literal); a tolerance would hide a changed result"
    )]
    use super::*;

    fn at(t: f64, n: f64, e: f64, target: Option<Target>) -> Point {
        Point {
            t,
            position: [n, e, -10.0],
            velocity: [1.0, 0.0, 0.0],
            euler: [0.0; 3],
            euler_sp: [0.0; 3],
            tilt: 0.0,
            target,
        }
    }

    fn leg_to(from: [f64; 2], to: [f64; 2]) -> Option<Target> {
        Some(Target {
            from: Some(from),
            to: [to[0], to[1], -10.0],
            waypoint: true,
        })
    }

    #[test]
    fn legs_are_runs_of_one_waypoint_target_with_a_start() {
        let a = leg_to([0.0, 0.0], [10.0, 0.0]);
        let hold = Some(Target {
            from: Some([10.0, 0.0]),
            to: [10.0, 0.0, -10.0],
            waypoint: false,
        });
        let b = leg_to([10.0, 0.0], [10.0, 10.0]);
        let points = [
            at(0.0, 0.0, 0.0, None),
            at(1.0, 2.0, 0.0, a),
            at(2.0, 8.0, 0.0, a),
            at(3.0, 10.0, 0.0, hold),
            at(4.0, 10.0, 2.0, b),
        ];
        let legs = legs(&points);
        assert_eq!(legs.len(), 2, "{legs:?}");
        assert_eq!((legs[0].start, legs[0].end), (1, 3));
        assert_eq!((legs[1].start, legs[1].end), (4, 5));
        assert_eq!(legs[1].to, [10.0, 10.0]);
        // A leg shorter than half a metre is a hold.
        let short = leg_to([0.0, 0.0], [0.3, 0.0]);
        assert!(super::legs(&[at(0.0, 0.0, 0.0, short)]).is_empty());
    }

    #[test]
    fn cross_track_and_overshoot_are_measured_against_the_leg() {
        let a = leg_to([0.0, 0.0], [10.0, 0.0]);
        let b = leg_to([10.0, 0.0], [10.0, 10.0]);
        let points = [
            at(0.0, 1.0, 0.5, a),
            at(1.0, 5.0, -1.5, a),
            at(2.0, 9.0, 0.0, a),
            // Switched at 1 m out; carries on 0.8 m past the corner before turning.
            at(3.0, 10.8, 1.0, b),
            at(4.0, 10.2, 5.0, b),
        ];
        let flight = Flight {
            mission: "m".to_owned(),
            trajectory: "step".to_owned(),
            conversion: AttitudeSetpointConversion::Geometric,
            points: points.to_vec(),
            completed: true,
        };
        let m = metrics(&flight);
        assert_eq!(m.legs.len(), 2);
        assert!((m.legs[0].cross_track_max_m - 1.5).abs() < 1e-12);
        assert!((m.legs[0].overshoot_m - 0.8).abs() < 1e-12);
        // The second leg, east along N = 10: 0.8 and 0.2 m off its line.
        assert!((m.legs[1].cross_track_max_m - 0.8).abs() < 1e-12);
        assert_eq!(m.legs[1].overshoot_m, 0.0);
        assert!((m.cross_track_max_m - 1.5).abs() < 1e-12);
        let rms = ((0.25 + 2.25 + 0.0 + 0.64 + 0.04) / 5.0f64).sqrt();
        assert!((m.cross_track_rms_m - rms).abs() < 1e-12);
        assert!((m.overshoot_max_m - 0.8).abs() < 1e-12);
        assert_eq!(m.time_s, Some(4.0));
        assert_eq!(m.max_speed_m_s, 1.0);
        let incomplete = Flight {
            completed: false,
            ..flight
        };
        assert_eq!(metrics(&incomplete).time_s, None);
    }

    #[test]
    fn euler_angles_of_a_quaternion() {
        let (r, p, y) = (0.1f32, -0.2f32, 1.0f32);
        let q = rtflight_laws::math::quat_from_euler321(r, p, y);
        let e = euler(q.w.into(), q.i.into(), q.j.into(), q.k.into());
        assert!((e[0] - f64::from(r)).abs() < 1e-6);
        assert!((e[1] - f64::from(p)).abs() < 1e-6);
        assert!((e[2] - f64::from(y)).abs() < 1e-6);
    }
}
