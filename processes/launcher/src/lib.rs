//! The launcher (`rtflight fly`): validates the configuration, spawns one process per role,
//! waits until each reports ready (no fixed sleeps), arms, starts the plant, shows progress,
//! supervises (restarts a role that dies or hangs, per its policy; gives up past its limit and
//! lets the vehicle failsafe bring it down), and at the end — or on Ctrl-C/SIGTERM — stops
//! every child, reaps it, cleans up iceoryx2 resources and reports.

pub mod chaos;
pub mod children;
pub mod error;
pub mod estimation_monitor;
pub mod flight_log;
pub mod output_gap;
pub mod policy;
pub mod report;
pub mod sensor_chaos;
pub mod soak;
pub mod summary;
pub mod supervisor;
pub mod systemd;

pub use error::{ActivateError, ChaosError, LaunchError, OutputError, SpawnError};
pub use summary::FlightSummary;
pub use supervisor::{EventRecord, FaultRecord};

use children::Exit;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use rtflight_config::{RestartPolicy, SensorSource};
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::{ARM_AND_START, mission_final_target};
use rtflight_laws::stages::ArmingCheck;
use rtflight_msg as msg;
use rtflight_msg::{ProcessState, Wire};
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::{Input, InputPort, StackArgs, signals};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervisor::{Supervisor, SupervisorOptions, Verdict};

/// Options of `rtflight fly`.
#[derive(Debug, Clone, Default)]
pub struct FlyOptions {
    /// What to fly and how, passed on to every process (the trajectory to the plant only).
    pub stack: StackArgs,
    /// Stop after this much simulated time [s].
    pub duration: Option<f64>,
    /// No progress output.
    pub quiet: bool,
    /// Write the latency report (JSON summary, `.hlog` interval logs, SVG plots) here.
    pub report: Option<PathBuf>,
    /// Restart policy for every role but the plant (`None`: each role's configured one).
    pub restart: Option<RestartPolicy>,
    /// Faults to inject (`rtflight chaos`).
    pub chaos: Option<Injection>,
    /// The world the stack flies in (`None`: `[stack] profile` decides).
    pub simulator: Option<Simulator>,
    /// Who flies the vehicle: the launcher arms and starts the mission, or a ground station
    /// does, through `rtflight-gcs` (real time only).
    pub operator: Operator,
    /// Run the ground-station endpoint in a real-time flight when `[gcs] enabled` says so
    /// (benchmarks turn it off so that it does not load the machine they measure).
    pub allow_gcs: bool,
    /// Write the flight log (ULog, `rtflight-logger`) to this file; `None`: no log.
    pub log: Option<PathBuf>,
}

rtflight_laws::named_enum! {
    /// Who flies the vehicle (`rtflight fly --operator`).
    #[derive(Debug, Default)]
    pub enum Operator: "operator" {
        /// The launcher arms and starts the mission, and the flight ends when it completes.
        #[default]
        Launcher => "launcher",
        /// A ground station uploads, arms and starts; the flight ends once the vehicle has
        /// landed and disarmed.
        Gcs => "gcs",
    }
}

rtflight_laws::named_enum! {
    /// The world of `rtflight fly --simulator`.
    #[derive(Debug)]
    pub enum Simulator: "simulator" {
        /// The built-in plant over iceoryx2 (profile `sim`).
        Plant => "plant",
        /// The built-in plant serving PX4's simulator MAVLink API, the bridge in the plant's
        /// place: the whole loop closed over one TCP connection (profile `mavlink-sim`).
        Mavlink => "mavlink",
        /// The built-in plant playing an autopilot board (`[sensors.board] serve`), the board
        /// source in the plant's place reading its sensor stream and sending it the motor
        /// frames (needs `[sensors] source = "board"`; real time).
        Board => "board",
        /// The built-in plant playing the companion's IIO devices (an IIO tree at
        /// `[sensors.iio] sysfs` and `dev`), a u-blox receiver read by a gpsd it starts, and
        /// the output board at the other end of `[actuator.mavlink] url` (needs
        /// `[sensors] source = "iio"`; real time).
        Iio => "iio",
    }
}

/// What the built-in plant serves as the world of `fly --simulator`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WorldServes {
    /// PX4's simulator MAVLink API (`--serve-mavlink`).
    SimulatorApi,
    /// An autopilot board's sensor stream (`--serve-board`), and a GPS receiver for gpsd
    /// when the GPS is gpsd's.
    Board {
        /// gpsd to start on the world's receiver: (binary, its arguments).
        gpsd: Option<(PathBuf, Vec<String>)>,
    },
    /// IIO devices and a GPS receiver for gpsd (`--serve-iio --serve-gps`), the output
    /// board taking the actuator's frames at this address (`--serve-board`).
    Iio {
        /// The output board's end of the actuator's link.
        outputs: String,
        /// gpsd to start on the world's receiver.
        gpsd: (PathBuf, Vec<String>),
    },
}

impl WorldServes {
    /// The plant's flag.
    pub const fn flag(&self) -> &'static str {
        match self {
            Self::SimulatorApi => "--serve-mavlink",
            Self::Board { .. } => "--serve-board",
            Self::Iio { .. } => "--serve-iio",
        }
    }

    /// The plant's arguments beyond the stack's.
    pub fn args(&self) -> Vec<String> {
        let own = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        match self {
            Self::SimulatorApi => own(&["--serve-mavlink", "config"]),
            Self::Board { gpsd: None } => own(&["--serve-board", "config"]),
            Self::Board { gpsd: Some(_) } => own(&["--serve-board", "config", "--serve-gps"]),
            Self::Iio { outputs, .. } => {
                own(&["--serve-board", outputs, "--serve-iio", "--serve-gps"])
            }
        }
    }

    /// gpsd to start once the world serves its receiver.
    pub fn gpsd(&self) -> Option<&(PathBuf, Vec<String>)> {
        match self {
            Self::Board { gpsd } => gpsd.as_ref(),
            Self::Iio { gpsd, .. } => Some(gpsd),
            Self::SimulatorApi => None,
        }
    }
}

/// gpsd reading the world's u-blox receiver at `[sensors.gps] serve`, serving its JSON at
/// `[sensors.gps] gpsd`'s port: in the foreground, at once, without configuring the
/// receiver.
fn gpsd_for_world(config: &rtflight_config::Config) -> Result<(PathBuf, Vec<String>), LaunchError> {
    let binary = ["/usr/sbin/gpsd", "/usr/local/sbin/gpsd", "/sbin/gpsd"]
        .iter()
        .map(PathBuf::from)
        .chain(
            std::env::var_os("PATH")
                .map(|p| {
                    std::env::split_paths(&p)
                        .map(|d| d.join("gpsd"))
                        .collect::<Vec<_>>()
                })
                .unwrap_or_default(),
        )
        .find(|p| p.is_file())
        .ok_or(LaunchError::GpsdNotInstalled)?;
    let serve = config.gps_serve_address()?;
    let gpsd = config.gpsd_address()?;
    let port = gpsd.rsplit_once(':').map_or("2947", |(_, p)| p).to_owned();
    Ok((
        binary,
        vec![
            "-N".to_owned(),
            "-n".to_owned(),
            "-b".to_owned(),
            "-S".to_owned(),
            port,
            format!("tcp://{serve}"),
        ],
    ))
}

/// The other end of the actuator's MAVLink link, for the world to take the frames at.
fn output_board_end(config: &rtflight_config::Config) -> Result<String, LaunchError> {
    use rtflight_config::Endpoint;
    let Some(link) = config.output_link()? else {
        return Err(LaunchError::IioNeedsOutputLink(
            "[actuator] backend is not \"mavlink\"".to_owned(),
        ));
    };
    match link.endpoint {
        Endpoint::UdpOut(a) => Ok(format!("udpin:{a}")),
        Endpoint::UdpIn(a) => Ok(format!("udpout:{a}")),
        Endpoint::TcpOut(a) => Ok(format!("tcpin:{a}")),
        Endpoint::TcpIn(a) => Ok(format!("tcpout:{a}")),
        Endpoint::Serial { path, .. } => Err(LaunchError::IioNeedsOutputLink(format!(
            "serial:{path} has no other end to play (use udpout: or tcpout:)"
        ))),
    }
}

/// The faults a chaos run injects.
#[derive(Debug, Clone)]
pub enum Injection {
    /// Lockstep: the plant holds at each planned step while the supervisor injects the fault.
    Lockstep(Box<msg::GoCommand>),
    /// Real time: (wall time after the start, role, signal), in order; a fault waits until
    /// its role is up.
    Realtime(Vec<(Duration, Role, msg::FaultSignal)>),
}

/// Per-process figures.
#[derive(Debug, Clone)]
pub struct ProcessReport {
    /// Role.
    pub role: Role,
    /// Pid.
    pub pid: i32,
    /// How it ended.
    pub exit: Option<Exit>,
}

/// The result of a flight.
#[derive(Debug, Clone)]
pub struct FlyReport {
    /// The mission's outcome (the fields `rtflight sim` prints).
    pub summary: FlightSummary,
    /// Lockstep or real time.
    pub realtime: bool,
    /// Per process (its last instance).
    pub processes: Vec<ProcessReport>,
    /// The pid of every instance of every role (restarts included).
    pub instance_pids: Vec<i32>,
    /// Restarts per role.
    pub restarts: Vec<(Role, u32)>,
    /// Every recovery the supervisor measured.
    pub faults: Vec<FaultRecord>,
    /// Every failsafe transition seen.
    pub events: Vec<EventRecord>,
    /// Failsafe transitions per role and kind (engaged).
    pub failsafe_counts: serde_json::Value,
    /// Replica divergences consumers reported (active standby, lockstep): each the first
    /// step of a run of steps on which the two replicas' copies of a topic differed.
    pub replica_divergences: u64,
    /// The role the supervisor gave up on, and why.
    pub given_up: Option<(Role, String)>,
    /// The run reached `--duration`.
    pub duration_reached: bool,
    /// Why the flight ended early, if it did.
    pub failure: Option<String>,
    /// The arming check that kept the launcher's arm from being served (the vehicle never
    /// armed), and the role that reported it.
    pub arming_refused: Option<(Role, ArmingCheck)>,
    /// Signal that interrupted the launcher (SIGINT/SIGTERM), if any.
    pub interrupted: Option<i32>,
    /// Latency figures of every process (JSON).
    pub latency: serde_json::Value,
    /// The cyclictest-style latency table.
    pub latency_table: String,
    /// Restarts of the ground-station endpoint (`None`: it did not run).
    pub gcs_restarts: Option<u32>,
    /// Its instances' pids.
    pub gcs_pids: Vec<i32>,
    /// A ground station's flight ended landed and disarmed.
    pub operator_landed: bool,
    /// Missions started: 1, plus one per re-arm of a repeated mission (`--repeat-mission`).
    pub missions_started: u32,
    /// The flight log, if one was written.
    pub log: Option<flight_log::LogReport>,
    /// From the launch to every process ready [ms].
    pub ready_ms: Option<f64>,
    /// From the launch to the first vehicle status that could be armed (armable, or armed
    /// already) [ms]: what a vehicle waits at boot before a ground station may arm it.
    pub ready_to_arm_ms: Option<f64>,
    /// The estimate against the simulator's truth (`None` with real sensors): the filter's
    /// name and its figures.
    pub estimation: Option<(String, rtflight_laws::estimation::accuracy::AccuracyReport)>,
}

impl FlyReport {
    /// Exit status: 0 when the run ended as asked (mission completed, or `--duration`
    /// reached) with no failure — recovered faults included; 130/143 when interrupted.
    pub fn exit_code(&self) -> u8 {
        match self.interrupted {
            Some(s) => (128 + s) as u8,
            None if self.failure.is_some() => 1,
            None if self.summary.completed || self.duration_reached || self.operator_landed => 0,
            None => 1,
        }
    }

    /// `restarts` as a JSON object, one count per role.
    pub fn restarts_json(&self) -> serde_json::Value {
        let m: serde_json::Map<String, serde_json::Value> = self
            .restarts
            .iter()
            .map(|(r, n)| (r.name().to_owned(), (*n).into()))
            .collect();
        serde_json::Value::Object(m)
    }

    /// The JSON object (the fields of `rtflight sim` plus per-process figures).
    pub fn to_json(&self) -> serde_json::Value {
        let mut m = self.summary.json_map();
        m.insert(
            "mode".into(),
            if self.realtime {
                "realtime"
            } else {
                "lockstep"
            }
            .into(),
        );
        let mut procs = serde_json::Map::new();
        for p in &self.processes {
            let mut e = serde_json::Map::new();
            e.insert("pid".into(), p.pid.into());
            if let Some(x) = &p.exit {
                e.insert("cpu_time_s".into(), x.cpu_time_s.into());
                e.insert(
                    "cpu_s_per_sim_s".into(),
                    (x.cpu_time_s / self.summary.sim_time_s.max(1e-9)).into(),
                );
                e.insert("max_rss_kib".into(), x.max_rss_kib.into());
                e.insert("context_switches".into(), x.context_switches.into());
                e.insert("exit".into(), x.describe().into());
            }
            procs.insert(p.role.name().into(), e.into());
        }
        m.insert("processes".into(), procs.into());
        m.insert("missions_started".into(), self.missions_started.into());
        m.insert(
            "startup_ms".into(),
            serde_json::json!({ "ready": self.ready_ms, "ready_to_arm": self.ready_to_arm_ms }),
        );
        m.insert("restarts".into(), self.restarts_json());
        if let Some((filter, a)) = &self.estimation {
            m.insert("estimation".into(), summary::estimation_json(filter, a));
        }
        if let Some(r) = self.gcs_restarts {
            m.insert(
                "gcs".into(),
                serde_json::json!({ "restarts": r, "pids": self.gcs_pids }),
            );
        }
        m.insert(
            "recoveries".into(),
            self.faults
                .iter()
                .map(|f| f.to_json(!self.realtime))
                .collect::<Vec<_>>()
                .into(),
        );
        m.insert("failsafe_events".into(), self.failsafe_counts.clone());
        m.insert(
            "replica_divergences".into(),
            self.replica_divergences.into(),
        );
        m.insert(
            "given_up".into(),
            self.given_up.as_ref().map_or(
                serde_json::Value::Null,
                |(r, why)| serde_json::json!({ "role": r.name(), "reason": why }),
            ),
        );
        m.insert(
            "arming_refused".into(),
            self.arming_refused
                .map_or(serde_json::Value::Null, |(role, check)| {
                    serde_json::json!({
                        "role": role.name(),
                        "check": check.name(),
                        "reason": check.reason(),
                    })
                }),
        );
        m.insert("duration_reached".into(), self.duration_reached.into());
        m.insert(
            "failure".into(),
            self.failure
                .clone()
                .map_or(serde_json::Value::Null, Into::into),
        );
        m.insert("latency".into(), self.latency.clone());
        m.insert(
            "log".into(),
            self.log
                .as_ref()
                .map_or(serde_json::Value::Null, flight_log::LogReport::to_json),
        );
        serde_json::Value::Object(m)
    }

    /// The human summary.
    pub fn print_summary(&self) {
        let sum = &self.summary;
        println!("{}", sum.text());
        println!(
            "{:.1} s simulated in {:.2} s wall ({}: {:.1}× real time)",
            sum.sim_time_s,
            sum.wall_time_s,
            if self.realtime {
                "real time"
            } else {
                "lockstep"
            },
            sum.real_time_factor()
        );
        if let Some((filter, a)) = &self.estimation {
            println!("{}", summary::estimation_text(filter, a));
        }
        println!(
            "{:<10} {:>8} {:>10} {:>14} {:>12} {:>9}  exit",
            "process", "pid", "cpu [s]", "cpu/sim [%]", "peak RSS", "restarts"
        );
        for p in &self.processes {
            let restarts = self
                .restarts
                .iter()
                .find(|(r, _)| *r == p.role)
                .map_or(0, |(_, n)| *n);
            if let Some(x) = &p.exit {
                println!(
                    "{:<10} {:>8} {:>10.3} {:>14.2} {:>9} KiB {:>9}  {}",
                    p.role.name(),
                    p.pid,
                    x.cpu_time_s,
                    100.0 * x.cpu_time_s / self.summary.sim_time_s.max(1e-9),
                    x.max_rss_kib,
                    restarts,
                    x.describe()
                );
            }
        }
        for f in &self.faults {
            println!(
                "recovered {} ({}) at {:.2} s: noticed after {} µs, first output after {} ms",
                f.role,
                f.signal,
                f.sim_time_s,
                f.detected_after_us()
                    .map_or("-".to_owned(), |v| format!("{v:.0}")),
                f.first_output_after_ms()
                    .map_or("-".to_owned(), |v| format!("{v:.1}")),
            );
        }
        if let Some(counts) = self.failsafe_counts.as_object()
            && !counts.is_empty()
        {
            let list: Vec<String> = counts.iter().map(|(k, n)| format!("{k} ×{n}")).collect();
            println!("failsafes engaged: {}", list.join(", "));
        }
        if self.replica_divergences > 0 {
            println!(
                "replica divergences: {} (an active standby's two instances published different samples of one step)",
                self.replica_divergences
            );
        }
        print!("{}", self.latency_table);
        if let Some(l) = &self.log {
            println!("{}", l.line());
        }
        if let Some(f) = &self.failure {
            println!("failure: {f}");
        }
    }
}

/// Startup must finish within this long (processes report ready).
const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// Grace between SIGTERM and SIGKILL when stopping a child.
const STOP_GRACE: Duration = Duration::from_secs(3);
/// How long the ground-station endpoint outlives the flight, so that the ground station
/// sees its end (two heartbeats).
const GCS_LINGER: Duration = Duration::from_secs(2);
/// The supervision loop wakes at least this often (a death wakes it at once).
const SUPERVISION_TICK: Duration = Duration::from_millis(2);
/// After giving up on a role, how long (wall) the vehicle failsafe may take to bring the
/// vehicle down and disarmed before the run is stopped anyway.
const GIVE_UP_LANDING_TIMEOUT: Duration = Duration::from_secs(120);

struct Monitor {
    vehicle: Input<msg::VehicleStatus>,
    /// Every restartable role's output, for the output gap of each fault.
    outputs: std::cell::RefCell<output_gap::OutputWatch>,
    telemetry: Vec<msg::BytesSub>,
    collector: std::cell::RefCell<report::Collector>,
    start: Instant,
    /// The estimate against the simulator's truth (none without truth: real sensors).
    estimation: Option<std::cell::RefCell<estimation_monitor::EstimationMonitor>>,
}

impl Monitor {
    fn drain(&self) {
        self.vehicle.drain();
        self.outputs.borrow_mut().drain();
        if let Some(e) = &self.estimation {
            e.borrow_mut().drain();
        }
        let elapsed = self.start.elapsed();
        for sub in &self.telemetry {
            while let Ok(Some(sample)) = sub.receive() {
                self.collector.borrow_mut().add(&sample, elapsed);
            }
        }
    }
}

/// What a flight needs, checked before anything starts.
struct Plan {
    config: rtflight_config::Config,
    mission: rtflight_config::MissionFile,
    params: rtflight_laws::sim::StackParams,
    source: SensorSource,
    binaries: Vec<(Role, PathBuf)>,
    gcs_binary: Option<PathBuf>,
    world_binary: Option<(WorldServes, PathBuf)>,
    logger_binary: Option<PathBuf>,
}

/// Phase 1 of [`fly`]: configuration, mission, the options' consistency, and every binary
/// (in `dir`).
fn validate(options: &FlyOptions, dir: &Path) -> Result<Plan, LaunchError> {
    let rtflight_config::Flight { config, mission } = options.stack.load()?;
    let params = config.stack_params(&mission)?;
    if options.operator == Operator::Gcs && !options.stack.realtime {
        return Err(LaunchError::GcsNeedsRealtime);
    }
    let run_gcs = options.stack.realtime
        && (options.operator == Operator::Gcs || (options.allow_gcs && config.gcs.enabled));
    if options.stack.realtime && matches!(options.chaos, Some(Injection::Lockstep(_))) {
        return Err(LaunchError::LockstepPlanInRealtime);
    }
    let source = match options.simulator {
        Some(Simulator::Plant) => SensorSource::Plant,
        Some(Simulator::Mavlink) => SensorSource::Simulator,
        Some(Simulator::Board) => {
            if config.sensor_source()? != SensorSource::Board {
                return Err(LaunchError::BoardNeedsBoardSource);
            }
            if !options.stack.realtime {
                return Err(LaunchError::BoardNeedsRealtime);
            }
            SensorSource::Board
        }
        Some(Simulator::Iio) => {
            if config.sensor_source()? != SensorSource::Iio {
                return Err(LaunchError::IioNeedsIioSource);
            }
            if !options.stack.realtime {
                return Err(LaunchError::IioNeedsRealtime);
            }
            SensorSource::Iio
        }
        None => config.sensor_source()?,
    };
    let serve_world = match options.simulator {
        Some(Simulator::Mavlink) => Some(WorldServes::SimulatorApi),
        Some(Simulator::Board) => Some(WorldServes::Board {
            gpsd: match config.gps_source()? {
                rtflight_config::GpsSource::Gpsd => Some(gpsd_for_world(&config)?),
                _ => None,
            },
        }),
        Some(Simulator::Iio) => Some(WorldServes::Iio {
            outputs: output_board_end(&config)?,
            gpsd: gpsd_for_world(&config)?,
        }),
        _ => None,
    };
    let binaries: Vec<(Role, PathBuf)> = Role::ALL
        .iter()
        .map(|r| {
            let name = if *r == Role::Plant {
                source.binary().to_owned()
            } else {
                format!("rtflight-{}", r.name())
            };
            children::binary_named(dir, &name, *r).map(|p| (*r, p))
        })
        .collect::<Result<_, _>>()?;
    let gcs_binary = if run_gcs {
        Some(children::binary_named(
            dir,
            "rtflight-gcs",
            Role::Commander,
        )?)
    } else {
        None
    };
    let world_binary = match serve_world {
        Some(serves) => Some((serves, children::binary(dir, Role::Plant)?)),
        None => None,
    };
    let logger_binary = match &options.log {
        Some(path) => {
            // The file must be writable before anything starts (the logger truncates it).
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(|source| LaunchError::LogFile {
                    path: parent.to_path_buf(),
                    directory: true,
                    source,
                })?;
            }
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .map_err(|source| LaunchError::LogFile {
                    path: path.clone(),
                    directory: false,
                    source,
                })?;
            Some(children::binary_named(
                dir,
                "rtflight-logger",
                Role::Commander,
            )?)
        }
        None => None,
    };
    Ok(Plan {
        config,
        mission,
        params,
        source,
        binaries,
        gcs_binary,
        world_binary,
        logger_binary,
    })
}

/// Phase 5 of [`fly`]: the flight's outcome from the plant's and the commander's last status.
fn final_figures(
    supervisor: &Supervisor,
    monitor: &Monitor,
    config: &rtflight_config::Config,
    mission: &rtflight_config::MissionFile,
    source: SensorSource,
    max_steps: u64,
    report: &mut FlyReport,
) {
    monitor.drain();
    report.estimation = monitor.estimation.as_ref().map(|e| {
        (
            config.estimator.filter.name().to_owned(),
            e.borrow().report(),
        )
    });
    if let Some(p) = supervisor.status(Role::Plant) {
        report.summary.sim_time_s = p.sim_time_ns as f64 * 1e-9;
        report.summary.max_tilt_deg = p.max_tilt_rad.to_degrees();
        let target = mission_final_target(
            &mission.mission,
            config.plant.home_lat,
            config.plant.home_lon,
        );
        let pos = rtflight_laws::math::Vec3d::new(p.position[0], p.position[1], p.position[2]);
        report.summary.final_position_error_m = (pos - target).norm();
        if matches!(source, SensorSource::Board | SensorSource::Iio) {
            // Real sensors bring no ground truth: the vehicle's true position and tilt are
            // not known here (a stand-in world writes them with --truth-csv).
            report.summary.final_position_error_m = f64::NAN;
            report.summary.max_tilt_deg = f64::NAN;
        }
        // Landed and disarmed, as the commander says.
        report.summary.landed = monitor
            .vehicle
            .latest_received()
            .is_some_and(|s| s.value.land.landed && !s.value.armed);
        report.duration_reached = max_steps > 0
            && p.process_state() == Ok(ProcessState::Finished)
            && p.header.step + 1 >= max_steps;
    }
    if let Some(s) = monitor.vehicle.latest_received() {
        report.summary.waypoints_reached = u32::from(s.value.mission.items_done());
        report.summary.completed = s.value.mission_completed;
        // A mission the ground station uploaded replaced the start-up one.
        if s.value.mission_id > 0 {
            report.summary.mission =
                format!("uploaded by the ground station (id {})", s.value.mission_id);
            report.summary.waypoints_total = u32::from(s.value.mission.count);
            report.summary.final_position_error_m = f64::NAN;
        }
    }
    // The source stopped on its own (its simulator went away) before the mission ended.
    if let Some(p) = supervisor.status(Role::Plant)
        && p.process_state() == Ok(ProcessState::Finished)
        && !report.summary.completed
        && !report.duration_reached
        && report.failure.is_none()
        && report.interrupted.is_none()
    {
        report.failure = Some(format!(
            "the source ({}) ended at step {} before the mission completed",
            source.binary(),
            p.header.step
        ));
    }
}

/// Phase 6 of [`fly`], once everything stopped: how each process ended, restarts, faults,
/// events; a process that did not stop cleanly is the run's failure.
fn collect_exits(supervisor: &Supervisor, report: &mut FlyReport) {
    report.processes = supervisor
        .slots
        .iter()
        .map(|s| ProcessReport {
            role: s.role,
            pid: s.child.pid,
            exit: s.child.exit,
        })
        .collect();
    report.instance_pids = supervisor
        .instances()
        .iter()
        .map(|(_, pid, _)| *pid)
        .collect();
    report.restarts = supervisor.restarts();
    report.faults = supervisor.faults.clone();
    report.events = supervisor.events_seen.clone();
    report.failsafe_counts = supervisor.failsafe_counts();
    report.replica_divergences = supervisor
        .events_seen
        .iter()
        .filter(|e| e.engaged && e.kind == msg::FailsafeKind::ReplicaDivergence)
        .count() as u64;
    if report.failure.is_none()
        && let Some(bad) = supervisor
            .slots
            .iter()
            .find(|s| s.child.exit.is_some_and(|e| !e.clean()))
    {
        report.failure = Some(format!(
            "rtflight-{} (pid {}) {} while stopping",
            bad.role,
            bad.child.pid,
            bad.child.exit.map_or(String::new(), |e| e.describe())
        ));
    }
}

/// Phase 3 of [`fly`]: waits until every process is ready, the supervisor gives up, a stop is
/// requested or [`READY_TIMEOUT`] passes (the last three are the report's failure).
fn wait_ready(
    supervisor: &mut Supervisor,
    monitor: &Monitor,
    logger: Option<&flight_log::FlightLogger>,
    report: &mut FlyReport,
) {
    let started = Instant::now();
    loop {
        supervisor.poll(SUPERVISION_TICK);
        monitor.drain();
        if let Some(exit) = logger.and_then(flight_log::FlightLogger::ended) {
            report.failure = Some(format!(
                "rtflight-logger {} before the flight started",
                exit.describe()
            ));
            break;
        }
        if let Some(Verdict::GaveUp { reason, .. }) = &supervisor.verdict {
            report.failure = Some(format!("{reason} before the flight started"));
            break;
        }
        if signals::stop_requested() {
            report.interrupted = Some(signals::stop_signal());
            break;
        }
        if supervisor.all_ready() && logger.is_none_or(flight_log::FlightLogger::ready) {
            break;
        }
        if started.elapsed() > READY_TIMEOUT {
            report.failure = Some(format!(
                "not ready after {} s: {}",
                READY_TIMEOUT.as_secs(),
                supervisor
                    .not_ready()
                    .into_iter()
                    .chain(logger.filter(|l| !l.ready()).map(|_| "logger".to_owned()))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            break;
        }
    }
}

/// The launcher's own ports a flight is driven through.
struct FlightPorts<'a> {
    node: &'a Node<rtflight_msg::Ipc>,
    command: &'a msg::Pub<msg::OperatorCommand>,
    go: &'a msg::Pub<msg::Go>,
}

/// What a flight shows its observer at every supervision tick (`rtflight bench soak`
/// samples the processes through it).
pub struct FlightView<'a> {
    /// The supervised roles: each slot's current instance, its spare, its restarts.
    pub supervisor: &'a Supervisor,
    /// The latest telemetry snapshot of every process.
    pub telemetry: &'a report::Collector,
    /// The flight logger's pid, while it runs.
    pub logger_pid: Option<i32>,
    /// The ground-station endpoint's pid, while it runs.
    pub gcs_pid: Option<i32>,
    /// Since the go.
    pub since_go: Duration,
    /// Missions started so far (1 + each re-arm of a repeated mission).
    pub missions_started: u32,
}

/// Watches a flight from the supervision loop (never from a side thread: what it reads is
/// the loop's own state). `()` watches nothing.
pub trait FlightObserver {
    /// Called once per supervision tick after the go.
    fn tick(&mut self, view: &FlightView);
}

impl FlightObserver for () {
    fn tick(&mut self, _: &FlightView) {}
}

/// How long the launcher waits for a re-armed vehicle to leave standby before it sends the
/// arm-and-start of a repeated mission again.
const REARM_RETRY: Duration = Duration::from_secs(5);

/// Phase 4 of [`fly`]: arms and starts the mission (unless a ground station does), sends the
/// go, then supervises the flight (faults to inject, failsafe endings, a given-up role, the
/// ground station's landing, progress) until it ends; records its wall time.
#[allow(
    clippy::too_many_arguments,
    reason = "the flight's live parts, each used here"
)]
fn arm_start_and_supervise(
    options: &FlyOptions,
    supervisor: &mut Supervisor,
    monitor: &Monitor,
    gcs: &mut Option<children::Auxiliary>,
    logger: &mut Option<flight_log::FlightLogger>,
    ports: &FlightPorts,
    max_steps: u64,
    waypoints: usize,
    observer: &mut dyn FlightObserver,
    report: &mut FlyReport,
    notifier: &mut systemd::Notifier,
    launched: Instant,
) {
    let header = || msg::Header {
        publish_wall_ns: monotonic_ns(),
        publisher_pid: std::process::id(),
        ..msg::Header::default()
    };
    // The command first: the commander reads it at step 0, which starts only on "go".
    // A ground station arms and starts the vehicle itself.
    if options.operator == Operator::Launcher {
        let _ = msg::send(ports.command, header(), &ARM_AND_START);
    }
    let mut go_command = match &options.chaos {
        Some(Injection::Lockstep(plan)) => **plan,
        _ => msg::GoCommand::new(0),
    };
    go_command.max_steps = max_steps;
    let _ = msg::send(ports.go, header(), &go_command);
    let mut realtime_faults: std::collections::VecDeque<(Duration, Role, msg::FaultSignal)> =
        match &options.chaos {
            Some(Injection::Realtime(kills)) => kills.iter().copied().collect(),
            _ => Default::default(),
        };
    let go_time = Instant::now();
    let mut flight_wall: Option<Duration> = None;
    let mut display = Display::new(options.quiet, waypoints);
    let mut landing_deadline: Option<Instant> = None;
    let mut was_armed = false;
    let mut was_airborne = false;
    // A repeated mission: the arm-and-start sent after each landing, and when.
    let mut start_command = ARM_AND_START;
    let mut rearmed_at: Option<Instant> = None;
    loop {
        supervisor.poll(SUPERVISION_TICK);
        notifier.tick(&service_status(supervisor));
        monitor.drain();
        monitor
            .outputs
            .borrow_mut()
            .measure(&mut supervisor.faults, monotonic_ns());
        if let Some(g) = gcs.as_mut()
            && let Some(line) = g.poll(|| {
                ports.node.try_cleanup_dead_nodes();
            })
        {
            eprintln!("rtflight: {line}");
        }
        if let Some(l) = logger.as_mut()
            && let Some(line) = l.poll(supervisor, ports.node)
        {
            eprintln!("rtflight: {line}");
        }
        if signals::stop_requested() {
            report.interrupted = Some(signals::stop_signal());
            break;
        }
        if let Some((at, role, signal)) = realtime_faults.front().copied()
            && go_time.elapsed() >= at
            && supervisor
                .slot(role)
                .is_some_and(|s| s.state == msg::Supervised::Up)
            && supervisor
                .slots
                .iter()
                .all(|s| s.state == msg::Supervised::Up)
        {
            realtime_faults.pop_front();
            supervisor.inject(role, signal, None);
        }
        let plant = supervisor.status(Role::Plant);
        // A failsafe that landed and disarmed the vehicle ends the flight: nothing else
        // will happen (nobody arms it again), and the mission did not complete.
        if let Some(v) = supervisor.vehicle_status() {
            if report.ready_to_arm_ms.is_none() && (v.armable || v.armed) {
                report.ready_to_arm_ms = Some(launched.elapsed().as_secs_f64() * 1e3);
            }
            if v.armed {
                was_armed = true;
                // A repeated mission's re-arm was served: another flight begins.
                if rearmed_at.take().is_some() {
                    report.missions_started += 1;
                }
                // Took off: the commander left the armed-on-the-ground mode.
                was_airborne |= !matches!(
                    v.mode,
                    rtflight_laws::stages::FlightMode::Standby
                        | rtflight_laws::stages::FlightMode::Ready
                );
            } else if was_armed && !v.mission_completed && v.failsafe && v.land.landed {
                report.failure.get_or_insert_with(|| {
                    format!(
                        "a failsafe landed and disarmed the vehicle at mission item {} of {}",
                        v.mission.current + 1,
                        v.mission.count
                    )
                });
                break;
            } else if options.stack.repeat_mission
                && options.operator == Operator::Launcher
                && v.mission_completed
                && v.land.landed
                && v.armable
                && rearmed_at.is_none_or(|t| t.elapsed() > REARM_RETRY)
            {
                // Landed and disarmed at the end of a repeated mission: fly it again.
                start_command.sequence += 1;
                let _ = msg::send(ports.command, header(), &start_command);
                rearmed_at = Some(Instant::now());
            } else if options.operator == Operator::Gcs
                && was_airborne
                && v.land.landed
                && !options.stack.repeat_mission
            {
                // The ground station's flight is over: it flew, landed and disarmed (an
                // arming on the ground and a disarm are not a flight). With
                // `--repeat-mission` (a service) the stack stays up for the next one.
                flight_wall = Some(go_time.elapsed());
                report.operator_landed = true;
                break;
            }
        }
        // An arming check that waiting cannot pass (the output board refused to be driven):
        // the launcher's arm will never be served, so the run ends here, naming it.
        if options.operator == Operator::Launcher
            && !was_armed
            && let Some(slot) = supervisor.slots.iter().find(|s| s.arming_check.is_final())
        {
            refuse_arming(report, slot.role, slot.arming_check);
            break;
        }
        if let Some(Verdict::GaveUp {
            role,
            reason,
            stop_now,
        }) = supervisor.verdict.clone()
        {
            if report.given_up.is_none() {
                report.given_up = Some((role, reason.clone()));
                report.failure = Some(format!("gave up on rtflight-{role}: {reason}"));
            }
            // Given up on the world (the exit table says stop_now for it): the flight is over.
            if stop_now || !role.restartable() {
                break;
            }
            // The vehicle failsafe runs (the commander lands; without it the actuator
            // disarms): the run ends once the vehicle is down and disarmed.
            let deadline =
                *landing_deadline.get_or_insert_with(|| Instant::now() + GIVE_UP_LANDING_TIMEOUT);
            let disarmed =
                supervisor.vehicle_status().is_none_or(|v| !v.armed) || role == Role::Commander;
            // Down as the commander's land detector says; without a commander, as the
            // source's ground truth says.
            let down = if role == Role::Commander {
                plant.is_some_and(|p| p.on_ground)
            } else {
                supervisor.vehicle_status().is_some_and(|v| v.land.landed)
            };
            if (disarmed && down) || Instant::now() > deadline {
                break;
            }
        }
        observer.tick(&FlightView {
            supervisor,
            telemetry: &monitor.collector.borrow(),
            logger_pid: logger.as_ref().and_then(flight_log::FlightLogger::pid),
            gcs_pid: gcs.as_ref().and_then(children::Auxiliary::pid),
            since_go: go_time.elapsed(),
            missions_started: report.missions_started,
        });
        let status = monitor.vehicle.latest_received().map(|s| s.value);
        let sim_s = plant.map_or(0.0, |p| p.sim_time_ns as f64 * 1e-9);
        display.update(
            status.map_or(0, |s| s.mission.current),
            status.map_or(0, |s| s.mission.count),
            sim_s,
            go_time.elapsed().as_secs_f64(),
        );
        if plant.is_some_and(|p| p.process_state() == Ok(ProcessState::Finished)) {
            // The flight ends here (the wait below is bookkeeping, not flying).
            flight_wall = Some(go_time.elapsed());
            // Every loop has stopped stepping: wait for one more snapshot from each
            // live process (they come once a second), so the histograms are complete.
            let finished_at = monitor.start.elapsed();
            let until = Instant::now() + Duration::from_millis(2500);
            while Instant::now() < until {
                supervisor.poll(Duration::from_millis(10));
                monitor.drain();
                monitor
                    .outputs
                    .borrow_mut()
                    .measure(&mut supervisor.faults, monotonic_ns());
                let collector = monitor.collector.borrow();
                let complete = supervisor.slots.iter().all(|s| {
                    s.state != msg::Supervised::Up
                        || collector
                            .received_at(s.role)
                            .is_some_and(|t| t > finished_at)
                });
                if complete {
                    break;
                }
            }
            break;
        }
    }
    display.finish();
    // The run ended (its duration, a signal) with the launcher's arm never served because a
    // check failed: the flight did not happen, and the run says why.
    if options.operator == Operator::Launcher
        && !was_armed
        && let Some(slot) = supervisor
            .slots
            .iter()
            .find(|s| s.arming_check != ArmingCheck::Pass)
    {
        refuse_arming(report, slot.role, slot.arming_check);
    }
    report.summary.wall_time_s = flight_wall
        .unwrap_or_else(|| go_time.elapsed())
        .as_secs_f64();
}

/// The flight's state in a line, for systemd's `STATUS=` (`systemctl status` shows it).
fn service_status(supervisor: &Supervisor) -> String {
    let down: Vec<&str> = supervisor
        .slots
        .iter()
        .filter(|s| s.state != msg::Supervised::Up)
        .map(|s| s.role.name())
        .collect();
    let vehicle = supervisor.vehicle_status().map_or_else(
        || "ready, no vehicle status yet".to_owned(),
        |v| {
            format!(
                "{}, {}, mission item {} of {}{}",
                if v.armed { "armed" } else { "disarmed" },
                v.mode.name(),
                (v.mission.current + 1).min(v.mission.count.max(1)),
                v.mission.count,
                if v.failsafe { ", failsafe" } else { "" }
            )
        },
    );
    if down.is_empty() {
        vehicle
    } else {
        format!("{vehicle}; restarting {}", down.join(", "))
    }
}

/// Records that the vehicle never armed because `role`'s arming `check` failed: the run's
/// failure (it exits non-zero), unless an earlier one came first.
fn refuse_arming(report: &mut FlyReport, role: Role, check: ArmingCheck) {
    report.arming_refused.get_or_insert((role, check));
    report.failure.get_or_insert_with(|| {
        format!(
            "arming refused: rtflight-{role} reports {} ({})",
            check.name(),
            check.reason()
        )
    });
}

/// Phase 2 of [`fly`]: the world first (the bridge connects to it as it starts), every role
/// under the supervisor, then the ground-station endpoint beside the loop. When one cannot
/// start, everything started is stopped.
#[allow(
    clippy::too_many_arguments,
    reason = "the plan's parts, each used here"
)]
fn spawn_stack(
    options: &FlyOptions,
    config: &rtflight_config::Config,
    params: &rtflight_laws::sim::StackParams,
    binaries: &[(Role, PathBuf)],
    gcs_binary: Option<&PathBuf>,
    world_binary: Option<&(WorldServes, PathBuf)>,
    supervisor: &mut Supervisor,
    monitor: &Monitor,
) -> Result<(Option<children::World>, Option<children::Auxiliary>), LaunchError> {
    let step_ns = params.schedule.step_period_ns();
    // The trajectory is the plant's (or the world's) alone.
    // Only the world writes the ground truth: the plant, or the simulator serving it.
    let args = StackArgs {
        truth_csv: None,
        deprecated_trajectory: None,
        ..options.stack.clone()
    }
    .to_args();
    // The world first: the bridge connects to it as it starts.
    let mut world = match world_binary {
        Some((serves, path)) => {
            let mut a = args.clone();
            a.extend(serves.args());
            if let Some(t) = options.stack.truth_csv() {
                a.extend(["--truth-csv".to_owned(), t.display().to_string()]);
            }
            let mut w = children::World::spawn(path, &a)?;
            if let Some((gpsd, gpsd_args)) = serves.gpsd() {
                // gpsd gives up on a receiver it cannot open: start it once the world
                // serves one.
                let serve = config.gps_serve_address()?;
                children::wait_for_tcp(&serve, Duration::from_secs(10));
                w.add_helper(gpsd, gpsd_args)?;
            }
            Some(w)
        }
        None => None,
    };
    for (role, path) in binaries {
        let mut a = args.clone();
        if *role == Role::Plant
            && world.is_none()
            && let Some(t) = options.stack.truth_csv()
        {
            a.extend(["--truth-csv".to_owned(), t.display().to_string()]);
        }
        let period_ns = params.schedule.role_period(*role) * step_ns;
        let policy = config.supervision(*role);
        if let Err(e) = supervisor.spawn(
            *role,
            path.clone(),
            a,
            policy,
            policy.hang_timeout_ns(period_ns),
        ) {
            supervisor.stop_all(STOP_GRACE, || monitor.drain());
            if let Some(w) = world.as_mut() {
                w.stop(STOP_GRACE);
            }
            return Err(e.into());
        }
    }
    // The ground-station endpoint, beside the loop: its death never stops the flight.
    let gcs = match gcs_binary {
        Some(path) => {
            let a = StackArgs {
                config: options.stack.config.clone(),
                mission: options.stack.mission.clone(),
                ..StackArgs::default()
            }
            .to_args();
            match children::Auxiliary::spawn(path, &a) {
                Ok(g) => Some(g),
                Err(e) => {
                    supervisor.stop_all(STOP_GRACE, || monitor.drain());
                    if let Some(w) = world.as_mut() {
                        w.stop(STOP_GRACE);
                    }
                    return Err(e.into());
                }
            }
        }
        None => None,
    };
    Ok((world, gcs))
}

/// Flies a mission with the full multi-process stack.
pub fn fly(options: &FlyOptions) -> Result<FlyReport, LaunchError> {
    fly_observed(options, &mut ())
}

/// [`fly`], with `observer` called at every supervision tick of the flight.
pub fn fly_observed(
    options: &FlyOptions,
    observer: &mut dyn FlightObserver,
) -> Result<FlyReport, LaunchError> {
    let launched = Instant::now();
    signals::install();
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    // 1. Validate everything before starting anything.
    let Plan {
        config,
        mission,
        params,
        source,
        binaries,
        gcs_binary,
        world_binary,
        logger_binary,
    } = validate(options, &children::binary_dir())?;
    let vehicle = config.vehicle.name.clone();
    let node = msg::create_node(&vehicle, "rtflight-launcher")?;
    // Whatever a crashed earlier stack of this vehicle left behind goes now.
    node.try_cleanup_dead_nodes();
    if let Some(pid) = running_stack(&node) {
        return Err(LaunchError::AlreadyRunning { vehicle, pid });
    }
    let monitor = Monitor {
        vehicle: subscribe(&node, &vehicle, msg::VehicleStatus::NAME)?,
        outputs: std::cell::RefCell::new(output_gap::OutputWatch::new(
            &node,
            &vehicle,
            &params.schedule,
        )?),
        telemetry: Role::ALL
            .iter()
            .map(|r| msg::telemetry_subscriber(&node, &vehicle, *r))
            .collect::<Result<_, _>>()?,
        collector: std::cell::RefCell::new(report::Collector::new(options.report.as_deref())?),
        start: Instant::now(),
        estimation: match source {
            SensorSource::Board | SensorSource::Iio => None,
            _ => Some(std::cell::RefCell::new(
                estimation_monitor::EstimationMonitor::new(
                    &node,
                    &vehicle,
                    (
                        config.plant.home_lat,
                        config.plant.home_lon,
                        config.plant.home_alt,
                    ),
                )?,
            )),
        },
    };
    let command =
        msg::publisher::<msg::OperatorCommand>(&node, &vehicle, msg::OperatorCommand::NAME)?;
    let go = msg::publisher::<msg::Go>(&node, &vehicle, msg::Go::NAME)?;
    let step_ns = params.schedule.step_period_ns();
    let mut supervisor = Supervisor::new(
        &node,
        &vehicle,
        SupervisorOptions {
            lockstep: !options.stack.realtime,
            restart: options.restart,
            step_ns,
        },
    )?;

    // 2. Spawn.
    let (mut world, mut gcs) = spawn_stack(
        options,
        &config,
        &params,
        &binaries,
        gcs_binary.as_ref(),
        world_binary.as_ref(),
        &mut supervisor,
        &monitor,
    )?;
    // The flight logger, beside the loop: its death costs the log and nothing else.
    let mut logger = match (&logger_binary, &options.log) {
        (Some(binary), Some(path)) => {
            match flight_log::FlightLogger::spawn(binary, &options.stack, path, &node, &vehicle) {
                Ok(l) => Some(l),
                Err(e) => {
                    if let Some(g) = gcs.as_mut() {
                        g.stop(STOP_GRACE);
                    }
                    supervisor.stop_all(STOP_GRACE, || monitor.drain());
                    if let Some(w) = world.as_mut() {
                        w.stop(STOP_GRACE);
                    }
                    return Err(e.into());
                }
            }
        }
        _ => None,
    };
    if let Some(l) = logger.as_ref() {
        supervisor.set_logger(l.pid());
    }
    let mut report = FlyReport {
        summary: FlightSummary::new(&mission.name, mission.mission.len() as u32),
        realtime: options.stack.realtime,
        processes: Vec::new(),
        instance_pids: Vec::new(),
        restarts: Vec::new(),
        faults: Vec::new(),
        events: Vec::new(),
        failsafe_counts: serde_json::Value::Null,
        replica_divergences: 0,
        given_up: None,
        duration_reached: false,
        failure: None,
        arming_refused: None,
        interrupted: None,
        latency: serde_json::Value::Null,
        latency_table: String::new(),
        gcs_restarts: None,
        gcs_pids: Vec::new(),
        operator_landed: false,
        missions_started: 1,
        log: None,
        estimation: None,
        ready_ms: None,
        ready_to_arm_ms: None,
    };

    // 3. Wait until every process is ready.
    wait_ready(&mut supervisor, &monitor, logger.as_ref(), &mut report);
    let mut notifier = systemd::Notifier::from_env();
    if report.failure.is_none() && report.interrupted.is_none() {
        report.ready_ms = Some(launched.elapsed().as_secs_f64() * 1e3);
        notifier.ready(&service_status(&supervisor));
    }

    // 4. Arm and start, then supervise.
    let max_steps = options.duration.map_or(0, |d| {
        (d * f64::from(params.schedule.rates().physics_hz)).ceil() as u64
    });
    if report.failure.is_none() && report.interrupted.is_none() {
        let ports = FlightPorts {
            node: &node,
            command: &command,
            go: &go,
        };
        arm_start_and_supervise(
            options,
            &mut supervisor,
            &monitor,
            &mut gcs,
            &mut logger,
            &ports,
            max_steps,
            mission.mission.len(),
            observer,
            &mut report,
            &mut notifier,
            launched,
        );
    }
    notifier.stopping(&match report.interrupted {
        Some(signal) => format!("stopping: signal {signal}"),
        None => "stopping: the flight ended".to_owned(),
    });

    // A ground station sees the end of the flight (the disarmed heartbeat, the mission
    // complete) before its endpoint stops.
    if let Some(g) = gcs.as_mut()
        && report.interrupted.is_none()
    {
        let until = Instant::now() + GCS_LINGER;
        while Instant::now() < until {
            supervisor.poll(SUPERVISION_TICK);
            monitor.drain();
            let _ = g.poll(|| {
                node.try_cleanup_dead_nodes();
            });
        }
    }

    // 5. Final figures, then stop everything.
    final_figures(
        &supervisor,
        &monitor,
        &config,
        &mission,
        source,
        max_steps,
        &mut report,
    );
    // The logger first: it reads the last samples while their publishers are up.
    report.log = logger.map(|l| l.stop(&mut supervisor));
    if let Some(g) = gcs.as_mut() {
        g.stop(STOP_GRACE);
        report.gcs_restarts = Some(g.restarts);
        report.gcs_pids = g.pids.clone();
    }
    supervisor.stop_all(STOP_GRACE, || monitor.drain());
    if let Some(w) = world.as_mut() {
        let exit = w.stop(STOP_GRACE);
        if !exit.clean() && report.failure.is_none() {
            report.failure = Some(format!(
                "the world (rtflight-plant {}) {}",
                world_binary
                    .as_ref()
                    .map_or("", |(serves, _)| serves.flag()),
                exit.describe()
            ));
        }
    }
    monitor.drain();
    collect_exits(&supervisor, &mut report);
    {
        let collector = monitor.collector.borrow();
        report.latency = report::to_json(&collector);
        report.latency_table = report::table(&collector);
        if let Some(dir) = &options.report {
            report::write_files(dir, &collector, &report.to_json())?;
        }
        for e in collector.errors() {
            eprintln!("rtflight: telemetry: {e}");
        }
    }
    drop(monitor);
    drop(command);
    drop(go);
    drop(supervisor);
    node.try_cleanup_dead_nodes();
    drop(node);
    // The last one out: iceoryx2's management file of the vehicle goes too.
    msg::remove_management_file_if_unused(&vehicle);
    Ok(report)
}

fn subscribe<T: msg::Wire>(
    node: &Node<rtflight_msg::Ipc>,
    vehicle: &str,
    suffix: &str,
) -> Result<Input<T>, msg::IpcError> {
    rtflight_runtime::ports::subscribe_standalone(node, vehicle, suffix)
}

/// The pid of a live process of this vehicle's stack, if any.
fn running_stack(node: &Node<rtflight_msg::Ipc>) -> Option<u32> {
    let mut found = None;
    let own = std::process::id();
    let _ = Node::<rtflight_msg::Ipc>::list(node.config(), |state| {
        if let NodeState::Alive(view) = &state
            && let Some(details) = view.details().as_ref()
        {
            let pid = details.process_id().value() as u32;
            if pid != own && details.name().as_str().starts_with("rtflight-") {
                found = Some(pid);
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Progress on the terminal (a bar) or as plain lines (once a second) on stderr.
struct Display {
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    total: usize,
    last_line: Instant,
}

impl Display {
    fn new(quiet: bool, total: usize) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{bar:30} waypoint {pos}/{len} {msg}")
            {
                bar.set_style(style);
            }
            bar
        });
        Self {
            bar,
            quiet,
            total,
            last_line: Instant::now(),
        }
    }

    /// Shows mission item `item` of `total` (a mission a ground station uploaded has its
    /// own count).
    fn update(&mut self, item: u16, total: u16, sim_s: f64, wall_s: f64) {
        if total > 0 && usize::from(total) != self.total {
            self.total = usize::from(total);
            if let Some(bar) = &self.bar {
                bar.set_length(u64::from(total));
            }
        }
        let rtf = sim_s / wall_s.max(1e-9);
        if let Some(bar) = &self.bar {
            bar.set_position(u64::from(item));
            bar.set_message(format!("sim {sim_s:.1} s, {rtf:.1}× real time"));
        } else if !self.quiet && self.last_line.elapsed() >= Duration::from_secs(1) {
            self.last_line = Instant::now();
            eprintln!(
                "waypoint {} of {}, sim {sim_s:.1} s, {rtf:.1}× real time",
                (usize::from(item) + 1).min(self.total),
                self.total
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A directory holding an executable stand-in for every binary a flight needs.
    fn binaries(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rtflight-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names = Role::ALL
            .iter()
            .map(|r| format!("rtflight-{}", r.name()))
            .chain(["rtflight-logger".to_owned(), "rtflight-gcs".to_owned()]);
        for name in names {
            let path = dir.join(name);
            std::fs::write(&path, "#!/bin/sh\n").unwrap();
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        dir
    }

    #[test]
    fn options_that_contradict_each_other_are_refused_before_anything_starts() {
        let dir = binaries("contradictions");
        let e = validate(
            &FlyOptions {
                operator: Operator::Gcs,
                ..FlyOptions::default()
            },
            &dir,
        )
        .err()
        .unwrap();
        assert!(matches!(e, LaunchError::GcsNeedsRealtime), "{e:?}");
        assert!(e.to_string().contains("--realtime"), "{e}");
        let stack = StackArgs {
            realtime: true,
            ..StackArgs::default()
        };
        let e = validate(
            &FlyOptions {
                stack,
                chaos: Some(Injection::Lockstep(Box::new(msg::GoCommand::new(0)))),
                ..FlyOptions::default()
            },
            &dir,
        )
        .err()
        .unwrap();
        assert!(matches!(e, LaunchError::LockstepPlanInRealtime), "{e:?}");
        assert!(validate(&FlyOptions::default(), &dir).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_log_that_cannot_be_written_is_refused_naming_the_file() {
        let dir = binaries("unwritable-log");
        let e = validate(
            &FlyOptions {
                log: Some(PathBuf::from("/proc/rtflight-no-such-dir/flight.ulg")),
                ..FlyOptions::default()
            },
            &dir,
        )
        .err()
        .unwrap();
        assert!(matches!(e, LaunchError::LogFile { .. }), "{e:?}");
        assert!(e.to_string().contains("/proc/rtflight-no-such-dir"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
