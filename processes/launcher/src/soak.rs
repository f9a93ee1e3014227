//! `rtflight bench soak`: the long run. A real-time flight that repeats its mission (land,
//! re-arm, fly again) until its duration, killing a control role now and then if asked, and
//! sampling every process from the supervision loop every few seconds: memory
//! (`/proc/<pid>/smaps_rollup`), open descriptors, CPU, the vehicle's `/dev/shm` files, the
//! flight log's size, and from the telemetry the overruns (the longest run in a row), missed
//! deadlines and the end-to-end latency per minute. What it answers: does anything grow or
//! drift over an hour, and does the stack survive its kills (crashes from the ground truth,
//! leaks as `rtflight chaos` counts them).

use crate::chaos::{FaultCounts, crashes, leaks, read_trajectory, take_truth_csv};
use crate::error::{LaunchError, OutputError, SoakError};
use crate::report::line_chart;
use crate::{FlightObserver, FlightView, FlyOptions, FlyReport, Injection, fly_observed};
use hdrhistogram::Histogram;
use rtflight_laws::mission::ItemKind;
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::mission_final_target;
use rtflight_msg as msg;
use rtflight_msg::FaultSignal;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The most kills a minute: each needs its recovery (a spare's hand-over, tens of ms) and a
/// settled flight before the next.
pub const MAX_KILLS_PER_MINUTE: f64 = 30.0;
/// Growth is measured from this far into the run (start-up, the first mission's caches and
/// buffers are not a leak), or from half-way in runs shorter than twice this.
pub const WARMUP_S: f64 = 300.0;
/// The end-to-end latency whose p99 is given per minute (IMU sample → actuator output).
const E2E_METRIC: &str = "e2e.imu_to_actuator";

/// Options of `rtflight bench soak`.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// What to fly (config, mission, the flight log); made real-time and repeated here.
    pub fly: FlyOptions,
    /// How long to fly [s] (wall time, which is simulated time in real time).
    pub duration_s: f64,
    /// Control roles to kill a minute (SIGKILL, round robin in causal order).
    pub kills_per_minute: f64,
    /// Time between two samples of every process [s].
    pub sample_every_s: f64,
    /// Write the series as CSV and one SVG plot per figure here.
    pub report: Option<PathBuf>,
}

/// One reading of one process.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ProcessSample {
    /// Since the go [s].
    pub t_s: f64,
    /// The instance read.
    pub pid: i32,
    /// Resident set [KiB].
    pub rss_kib: u64,
    /// Proportional set: shared pages divided among their users [KiB].
    pub pss_kib: u64,
    /// Pages only this process maps (heap, stacks, its own copies) [KiB].
    pub private_kib: u64,
    /// Pages it shares (the binary's text, libraries, shared memory) [KiB].
    pub shared_kib: u64,
    /// Locked by `mlockall` [KiB].
    pub locked_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
    /// CPU time used so far by this instance [s].
    pub cpu_s: f64,
}

/// One reading of the whole stack.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StackSample {
    /// Since the go [s].
    pub t_s: f64,
    /// The vehicle's files in `/dev/shm` (iceoryx2's segments and its metadata).
    pub shm_files: u64,
    /// Their bytes.
    pub shm_bytes: u64,
    /// The flight log's bytes.
    pub log_bytes: u64,
    /// Overruns of every process so far (restarted instances' included).
    pub overruns: u64,
    /// Missed deadlines so far.
    pub missed_deadlines: u64,
    /// The longest run of consecutive overruns of any process so far.
    pub max_consecutive_overruns: u64,
    /// Restarts so far.
    pub restarts: u64,
}

/// The end-to-end latency of one minute of flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinuteFigures {
    /// The minute (0 = the first).
    pub minute: u32,
    /// Actuator outputs measured in it.
    pub samples: u64,
    /// Median [µs].
    pub p50_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
}

/// The outcome of a soak.
#[derive(Debug, Clone)]
pub struct SoakReport {
    /// The flight.
    pub flight: FlyReport,
    /// Asked duration [s].
    pub duration_s: f64,
    /// Growth is measured from here [s].
    pub warmup_s: f64,
    /// Kills planned.
    pub kills_planned: usize,
    /// Per process (role name, `<role> spare`, `<role> standby`, `logger`, `gcs`, `launcher`): its samples, the
    /// instance then running (a killed role's series goes on with its successor).
    pub processes: Vec<(String, Vec<ProcessSample>)>,
    /// The stack's samples.
    pub stack: Vec<StackSample>,
    /// Per minute.
    pub minutes: Vec<MinuteFigures>,
    /// Crashes, from the ground truth.
    pub crashes: Vec<String>,
    /// Processes and shared-memory files left behind.
    pub leaks: Vec<String>,
}

/// The largest growth of a figure of any process between the warm-up and the end.
#[derive(Debug, Clone, PartialEq)]
pub struct Growth {
    /// The process.
    pub process: String,
    /// At the warm-up.
    pub from: f64,
    /// At the end.
    pub to: f64,
}

impl Growth {
    /// `to − from`.
    pub fn delta(&self) -> f64 {
        self.to - self.from
    }

    /// Relative growth [%].
    pub fn percent(&self) -> f64 {
        if self.from > 0.0 {
            self.delta() / self.from * 100.0
        } else {
            0.0
        }
    }
}

/// The sample of `series` at the warm-up (the first at or after it) and the last one.
fn at_warmup_and_end<T: Copy>(
    series: &[T],
    t: impl Fn(&T) -> f64,
    warmup_s: f64,
) -> Option<(T, T)> {
    let from = series.iter().find(|s| t(s) >= warmup_s)?;
    let to = series.last()?;
    Some((*from, *to))
}

/// The process whose `figure` grew most (by `rank`) from the warm-up to the end.
fn largest_growth(
    processes: &[(String, Vec<ProcessSample>)],
    warmup_s: f64,
    figure: impl Fn(&ProcessSample) -> f64,
    rank: impl Fn(&Growth) -> f64,
) -> Option<Growth> {
    processes
        .iter()
        .filter_map(|(name, series)| {
            let (from, to) = at_warmup_and_end(series, |s| s.t_s, warmup_s)?;
            Some(Growth {
                process: name.clone(),
                from: figure(&from),
                to: figure(&to),
            })
        })
        .max_by(|a, b| rank(a).total_cmp(&rank(b)))
}

/// How long an instance started after the warm-up runs before its growth is measured [s]:
/// a warm-restarted instance touches its first-run paths (and locks them) in its first
/// seconds, which is start-up, not growth.
pub const INSTANCE_SETTLE_S: f64 = 60.0;

/// Each series cut into its instances (runs of one pid), named `<process> (pid N)`.
fn instances(processes: &[(String, Vec<ProcessSample>)]) -> Vec<(String, Vec<ProcessSample>)> {
    processes
        .iter()
        .flat_map(|(name, series)| {
            series
                .chunk_by(|a, b| a.pid == b.pid)
                .map(move |run| (format!("{name} (pid {})", run[0].pid), run.to_vec()))
        })
        .collect()
}

/// The instance whose RSS grew most, relative, from the later of the warm-up and
/// [`INSTANCE_SETTLE_S`] after its first sample, to its last sample. An instance that did
/// not live past that point has no growth to give.
fn largest_instance_rss_growth(
    processes: &[(String, Vec<ProcessSample>)],
    warmup_s: f64,
) -> Option<Growth> {
    instances(processes)
        .into_iter()
        .filter_map(|(name, run)| {
            let settled = run.first()?.t_s + INSTANCE_SETTLE_S;
            let from = run.iter().find(|s| s.t_s >= warmup_s.max(settled))?;
            let to = run.last()?;
            (to.t_s > from.t_s).then_some(Growth {
                process: name,
                from: from.rss_kib as f64,
                to: to.rss_kib as f64,
            })
        })
        .max_by(|a, b| a.percent().total_cmp(&b.percent()))
}

impl SoakReport {
    /// RSS growth of the instance that grew most, relative: each process against itself, since
    /// a process holds what it touched (`MCL_ONFAULT`) and a warm-restarted successor touches a
    /// little more or less than its predecessor — a step between instances, not growth.
    pub fn rss_growth(&self) -> Option<Growth> {
        largest_instance_rss_growth(&self.processes, self.warmup_s)
    }

    /// RSS growth of the role series that grew most (a killed role's series goes on with its
    /// successor), relative: includes the steps between instances.
    pub fn rss_growth_of_series(&self) -> Option<Growth> {
        largest_growth(
            &self.processes,
            self.warmup_s,
            |s| s.rss_kib as f64,
            Growth::percent,
        )
    }

    /// Descriptor growth of the process that grew most.
    pub fn fd_growth(&self) -> Option<Growth> {
        largest_growth(
            &self.processes,
            self.warmup_s,
            |s| s.fds as f64,
            Growth::delta,
        )
    }

    /// `/dev/shm` files and bytes: (files at the warm-up, at the end, bytes at the warm-up,
    /// at the end).
    pub fn shm_growth(&self) -> Option<(u64, u64, u64, u64)> {
        let (from, to) = at_warmup_and_end(&self.stack, |s| s.t_s, self.warmup_s)?;
        Some((from.shm_files, to.shm_files, from.shm_bytes, to.shm_bytes))
    }

    /// The stack's last sample.
    pub fn last(&self) -> StackSample {
        self.stack.last().copied().unwrap_or_default()
    }

    /// Planned, injected and effective kills.
    pub fn kill_counts(&self) -> FaultCounts {
        FaultCounts::of(self.kills_planned, self.flight.faults.iter())
    }

    /// Exit status: 0 when the flight reached its duration with no failure, no crash, no
    /// leak, and every planned kill was injected and killed.
    pub fn exit_code(&self) -> u8 {
        if let Some(s) = self.flight.interrupted {
            return (128 + s) as u8;
        }
        u8::from(
            !(self.flight.exit_code() == 0
                && self.crashes.is_empty()
                && self.leaks.is_empty()
                && self.kill_counts().all_effective()),
        )
    }

    /// The JSON object of `--json`.
    pub fn to_json(&self) -> serde_json::Value {
        let rss = self.rss_growth();
        let series_rss = self.rss_growth_of_series();
        let fds = self.fd_growth();
        let shm = self.shm_growth();
        let last = self.last();
        let kills = self.kill_counts();
        let processes: serde_json::Map<String, serde_json::Value> = self
            .processes
            .iter()
            .map(|(name, series)| {
                let column = |f: &dyn Fn(&ProcessSample) -> serde_json::Value| {
                    serde_json::Value::Array(series.iter().map(f).collect())
                };
                let mut pids: Vec<i32> = series.iter().map(|s| s.pid).collect();
                pids.dedup();
                (
                    name.clone(),
                    serde_json::json!({
                        "pids": pids,
                        "t_s": column(&|s| s.t_s.into()),
                        "rss_kib": column(&|s| s.rss_kib.into()),
                        "pss_kib": column(&|s| s.pss_kib.into()),
                        "private_kib": column(&|s| s.private_kib.into()),
                        "shared_kib": column(&|s| s.shared_kib.into()),
                        "locked_kib": column(&|s| s.locked_kib.into()),
                        "fds": column(&|s| s.fds.into()),
                        "cpu_percent": cpu_percent(series).into_iter().map(serde_json::Value::from).collect::<Vec<_>>(),
                    }),
                )
            })
            .collect();
        serde_json::json!({
            "duration_s": self.duration_s,
            "flown_s": self.flight.summary.wall_time_s,
            "missions_started": self.flight.missions_started,
            "warmup_s": self.warmup_s,
            "samples": self.stack.len(),
            "rss_growth_percent": rss.as_ref().map(Growth::percent),
            "rss_growth_process": rss.as_ref().map(|g| g.process.clone()),
            "rss_growth_series_percent": series_rss.as_ref().map(Growth::percent),
            "rss_growth_series_process": series_rss.as_ref().map(|g| g.process.clone()),
            "fd_growth": fds.as_ref().map(Growth::delta),
            "fd_growth_process": fds.as_ref().map(|g| g.process.clone()),
            "shm_files_growth": shm.map(|(a, b, _, _)| b as i64 - a as i64),
            "shm_bytes_growth": shm.map(|(_, _, a, b)| b as i64 - a as i64),
            "shm_files": last.shm_files,
            "max_consecutive_overruns": last.max_consecutive_overruns,
            "overruns": last.overruns,
            "missed_deadlines": last.missed_deadlines,
            "crashes": self.crashes.len(),
            "crash_details": self.crashes,
            "leaks": self.leaks.len(),
            "leak_details": self.leaks,
            "restarts": self.flight.restarts.iter().map(|(_, n)| u64::from(*n)).sum::<u64>(),
            "restarts_per_role": self.flight.restarts_json(),
            "planned_kills": kills.planned,
            "injected_kills": kills.injected,
            "effective_kills": kills.effective,
            "kill_output_gap_ms": self.flight.faults.iter().filter_map(|f| f.output_gap_ms()).collect::<Vec<_>>(),
            "e2e_p99_us_per_minute": self.minutes.iter().map(|m| m.p99_us).collect::<Vec<_>>(),
            "e2e_p50_us_per_minute": self.minutes.iter().map(|m| m.p50_us).collect::<Vec<_>>(),
            "e2e_samples_per_minute": self.minutes.iter().map(|m| m.samples).collect::<Vec<_>>(),
            "log_bytes": last.log_bytes,
            "failure": self.flight.failure,
            "processes": processes,
        })
    }

    /// The human summary.
    pub fn print(&self) {
        let flown = self.flight.summary.wall_time_s;
        println!(
            "soak: {flown:.0} s of {:.0} s flown, {} missions started, {} samples (growth from {:.0} s)",
            self.duration_s,
            self.flight.missions_started,
            self.stack.len(),
            self.warmup_s
        );
        if let Some(g) = self.rss_growth() {
            println!(
                "  RSS growth      {:+.2} % at most ({}: {:.0} → {:.0} KiB)",
                g.percent(),
                g.process,
                g.from,
                g.to
            );
        }
        if let Some(g) = self.rss_growth_of_series() {
            println!(
                "    of a series   {:+.2} % at most ({}, its instances in turn: {:.0} → {:.0} KiB)",
                g.percent(),
                g.process,
                g.from,
                g.to
            );
        }
        if let Some(g) = self.fd_growth() {
            println!(
                "  descriptors     {:+.0} at most ({}: {:.0} → {:.0})",
                g.delta(),
                g.process,
                g.from,
                g.to
            );
        }
        if let Some((a, b, ab, bb)) = self.shm_growth() {
            println!("  /dev/shm        {a} → {b} files, {ab} → {bb} bytes");
        }
        let last = self.last();
        println!(
            "  overruns        {} ({} in a row at most), {} missed deadlines",
            last.overruns, last.max_consecutive_overruns, last.missed_deadlines
        );
        if !self.minutes.is_empty() {
            let p99: Vec<f64> = self.minutes.iter().map(|m| m.p99_us).collect();
            let (lo, hi) = p99
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
            println!(
                "  e2e p99/minute  {lo:.1} – {hi:.1} µs over {} minutes",
                p99.len()
            );
        }
        let kills = self.kill_counts();
        println!(
            "  kills           {} injected ({} planned, {} effective), {} restarts, {} crashes, {} leaks",
            kills.injected,
            kills.planned,
            kills.effective,
            self.flight
                .restarts
                .iter()
                .map(|(_, n)| u64::from(*n))
                .sum::<u64>(),
            self.crashes.len(),
            self.leaks.len()
        );
        println!("  log             {} bytes", last.log_bytes);
        for c in &self.crashes {
            println!("  crash: {c}");
        }
        for l in &self.leaks {
            println!("  leak: {l}");
        }
        if let Some(f) = &self.flight.failure {
            println!("  failure: {f}");
        }
    }
}

/// CPU use of each interval of `series` [% of one core]; an interval across a restart
/// (another pid) counts the new instance's CPU alone.
pub fn cpu_percent(series: &[ProcessSample]) -> Vec<f64> {
    let mut out = Vec::with_capacity(series.len());
    let mut last: Option<&ProcessSample> = None;
    for s in series {
        out.push(match last {
            Some(p) if s.t_s > p.t_s => {
                let used = if p.pid == s.pid {
                    s.cpu_s - p.cpu_s
                } else {
                    s.cpu_s
                };
                used / (s.t_s - p.t_s) * 100.0
            }
            _ => 0.0,
        });
        last = Some(s);
    }
    out
}

/// Reads `/proc/<pid>/smaps_rollup`, `/proc/<pid>/fd` and `/proc/<pid>/stat`; `None` when the
/// process is gone.
pub fn read_process(pid: i32, t_s: f64, clock_ticks: f64) -> Option<ProcessSample> {
    let rollup = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).ok()?;
    let mut s = ProcessSample {
        t_s,
        pid,
        ..ProcessSample::default()
    };
    for line in rollup.lines() {
        let mut parts = line.split_whitespace();
        let (Some(key), Some(value)) = (parts.next(), parts.next()) else {
            continue;
        };
        let Ok(kib) = value.parse::<u64>() else {
            continue;
        };
        match key {
            "Rss:" => s.rss_kib = kib,
            "Pss:" => s.pss_kib = kib,
            "Private_Clean:" | "Private_Dirty:" => s.private_kib += kib,
            "Shared_Clean:" | "Shared_Dirty:" => s.shared_kib += kib,
            "Locked:" => s.locked_kib = kib,
            _ => {}
        }
    }
    s.fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces): state is field 3, utime 14,
    // stime 15.
    let after = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<u64>().ok());
    s.cpu_s = (ticks(11)? + ticks(12)?) as f64 / clock_ticks;
    Some(s)
}

/// The vehicle's files in `/dev/shm` (segments, and iceoryx2's metadata below its root) and
/// their bytes.
pub fn shm_usage(vehicle: &str) -> (u64, u64) {
    let prefix = msg::shm_prefix(vehicle);
    let mut files = 0;
    let mut bytes = 0;
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let Ok(meta) = e.metadata() else { continue };
            if meta.is_dir() {
                dirs.push(e.path());
            } else if e.file_name().to_string_lossy().starts_with(&prefix) {
                files += 1;
                bytes += meta.len();
            }
        }
    }
    (files, bytes)
}

/// Counters of one role carried across its restarts: a new instance starts from zero.
#[derive(Debug, Clone, Copy, Default)]
struct Carried {
    earlier: [u64; 2],
    last: [u64; 2],
    last_steps: u64,
}

impl Carried {
    /// Takes the instance's (overruns, missed deadlines) after `steps`; the totals so far.
    fn update(&mut self, steps: u64, counts: [u64; 2]) -> [u64; 2] {
        if steps < self.last_steps {
            for (e, l) in self.earlier.iter_mut().zip(self.last) {
                *e += l;
            }
        }
        self.last = counts;
        self.last_steps = steps;
        [self.earlier[0] + counts[0], self.earlier[1] + counts[1]]
    }
}

/// The end-to-end latency of an interval: `now` less the snapshot taken at its start (or
/// all of `now` when the actuator restarted between, its counts starting over).
fn interval(now: &Histogram<u64>, before: Option<&Histogram<u64>>) -> Histogram<u64> {
    let mut d = now.clone();
    if let Some(b) = before
        && b.len() <= now.len()
        && d.subtract(b).is_err()
    {
        d = now.clone();
    }
    d
}

/// Samples the processes from the supervision loop.
struct Sampler {
    every: Duration,
    next_sample: Duration,
    next_minute: Duration,
    vehicle: String,
    log: Option<PathBuf>,
    clock_ticks: f64,
    processes: Vec<(String, Vec<ProcessSample>)>,
    stack: Vec<StackSample>,
    minutes: Vec<MinuteFigures>,
    minute_start: Option<Histogram<u64>>,
    carried: [Carried; Role::ALL.len()],
    max_consecutive_overruns: u64,
}

impl Sampler {
    fn series(&mut self, name: &str) -> &mut Vec<ProcessSample> {
        let i = match self.processes.iter().position(|(n, _)| n == name) {
            Some(i) => i,
            None => {
                self.processes.push((name.to_owned(), Vec::new()));
                self.processes.len() - 1
            }
        };
        &mut self.processes[i].1
    }

    fn sample(&mut self, view: &FlightView) {
        let t_s = view.since_go.as_secs_f64();
        let mut pids: Vec<(String, i32)> = Vec::new();
        for slot in &view.supervisor.slots {
            pids.push((slot.role.name().to_owned(), slot.child.pid));
            if let Some(spare) = &slot.spare {
                pids.push((format!("{} spare", slot.role.name()), spare.pid));
            }
            if let Some(standby) = &slot.standby {
                pids.push((format!("{} standby", slot.role.name()), standby.pid));
            }
        }
        pids.extend(view.logger_pid.map(|p| ("logger".to_owned(), p)));
        pids.extend(view.gcs_pid.map(|p| ("gcs".to_owned(), p)));
        pids.push(("launcher".to_owned(), std::process::id() as i32));
        for (name, pid) in pids {
            if let Some(s) = read_process(pid, t_s, self.clock_ticks) {
                self.series(&name).push(s);
            }
        }
        let (shm_files, shm_bytes) = shm_usage(&self.vehicle);
        let (mut overruns, mut missed) = (0, 0);
        for role in Role::ALL {
            if let Some(t) = view.telemetry.of(role) {
                let [o, m] =
                    self.carried[role as usize].update(t.steps, [t.overruns, t.missed_deadlines]);
                overruns += o;
                missed += m;
                self.max_consecutive_overruns = self
                    .max_consecutive_overruns
                    .max(t.max_consecutive_overruns);
            }
        }
        self.stack.push(StackSample {
            t_s,
            shm_files,
            shm_bytes,
            log_bytes: self
                .log
                .as_ref()
                .and_then(|p| std::fs::metadata(p).ok())
                .map_or(0, |m| m.len()),
            overruns,
            missed_deadlines: missed,
            max_consecutive_overruns: self.max_consecutive_overruns,
            restarts: view
                .supervisor
                .slots
                .iter()
                .map(|s| u64::from(s.restarts))
                .sum(),
        });
    }

    fn close_minute(&mut self, view: &FlightView) {
        let Some(now) = view
            .telemetry
            .of(Role::Actuator)
            .and_then(|t| t.get(E2E_METRIC))
        else {
            return;
        };
        let d = interval(now, self.minute_start.as_ref());
        self.minutes.push(MinuteFigures {
            minute: self.minutes.len() as u32,
            samples: d.len(),
            p50_us: d.value_at_quantile(0.5) as f64 / 1e3,
            p99_us: d.value_at_quantile(0.99) as f64 / 1e3,
        });
        self.minute_start = Some(now.clone());
    }
}

impl FlightObserver for Sampler {
    fn tick(&mut self, view: &FlightView) {
        if view.since_go >= self.next_minute {
            if self.next_minute > Duration::ZERO {
                self.close_minute(view);
            } else {
                self.minute_start = view
                    .telemetry
                    .of(Role::Actuator)
                    .and_then(|t| t.get(E2E_METRIC))
                    .cloned();
            }
            self.next_minute += Duration::from_secs(60);
        }
        if view.since_go >= self.next_sample {
            self.sample(view);
            self.next_sample += self.every;
        }
    }
}

/// The kills of a soak: `per_minute` evenly spaced from one interval after the go to ten
/// seconds before the end, the control roles in causal order round robin.
pub fn kill_plan(duration_s: f64, per_minute: f64) -> Vec<(Duration, Role, FaultSignal)> {
    if per_minute <= 0.0 {
        return Vec::new();
    }
    let every = 60.0 / per_minute;
    let mut out = Vec::new();
    let mut t = every;
    while t < duration_s - 10.0 {
        let role = Role::CAUSAL_ORDER[out.len() % Role::CAUSAL_ORDER.len()];
        out.push((Duration::from_secs_f64(t), role, FaultSignal::Kill));
        t += every;
    }
    out
}

/// Runs `rtflight bench soak`.
pub fn soak(options: &SoakOptions) -> Result<SoakReport, SoakError> {
    if !(options.duration_s.is_finite() && options.duration_s > 0.0) {
        return Err(SoakError::BadDuration(options.duration_s));
    }
    if !(options.kills_per_minute.is_finite()
        && (0.0..=MAX_KILLS_PER_MINUTE).contains(&options.kills_per_minute))
    {
        return Err(SoakError::BadKillRate(options.kills_per_minute));
    }
    if !(options.sample_every_s.is_finite() && options.sample_every_s > 0.0) {
        return Err(SoakError::BadSampleInterval(options.sample_every_s));
    }
    let flight = options.fly.stack.load().map_err(LaunchError::from)?;
    let lands = flight
        .mission
        .mission
        .items()
        .iter()
        .rfind(|i| i.kind.is_navigation())
        .is_some_and(|i| matches!(i.kind, ItemKind::Land | ItemKind::ReturnToLaunch));
    if !lands {
        return Err(SoakError::MissionDoesNotLand(flight.mission.name.clone()));
    }
    let params = flight.stack_params().map_err(LaunchError::from)?;
    let mut fly = options.fly.clone();
    fly.stack.realtime = true;
    fly.stack.repeat_mission = true;
    fly.quiet = true;
    fly.duration = Some(options.duration_s);
    let kills = kill_plan(options.duration_s, options.kills_per_minute);
    let kills_planned = kills.len();
    fly.chaos = (!kills.is_empty()).then_some(Injection::Realtime(kills));
    // The ground truth, for crashes: the caller's file, or one of our own removed after.
    let (truth, own_truth) = take_truth_csv(&mut fly, "soak");
    let warmup_s = WARMUP_S.min(options.duration_s / 2.0);
    // SAFETY: sysconf has no preconditions.
    let clock_ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let mut sampler = Sampler {
        every: Duration::from_secs_f64(options.sample_every_s),
        next_sample: Duration::ZERO,
        next_minute: Duration::ZERO,
        vehicle: flight.config.vehicle.name.clone(),
        log: fly.log.clone(),
        clock_ticks,
        processes: Vec::new(),
        stack: Vec::new(),
        minutes: Vec::new(),
        minute_start: None,
        carried: [Carried::default(); Role::ALL.len()],
        max_consecutive_overruns: 0,
    };
    let report = fly_observed(&fly, &mut sampler);
    let rows = match &report {
        Ok(_) => Some(read_trajectory(&truth)),
        Err(_) => None,
    };
    if own_truth {
        let _ = std::fs::remove_file(&truth);
    }
    let report = report?;
    let rows = rows
        .transpose()
        .map_err(SoakError::Truth)?
        .unwrap_or_default();
    let land_target = mission_final_target(
        &flight.mission.mission,
        flight.config.plant.home_lat,
        flight.config.plant.home_lon,
    );
    let crashes = crashes(
        &rows,
        &land_target,
        f64::from(params.commander.navigator.acceptance_radius),
        f64::from(params.position.mission.land_speed),
    );
    let mut pids = report.instance_pids.clone();
    pids.extend(&report.gcs_pids);
    let leaks = leaks(&flight.config.vehicle.name, &pids);
    let soak = SoakReport {
        flight: report,
        duration_s: options.duration_s,
        warmup_s,
        kills_planned,
        processes: sampler.processes,
        stack: sampler.stack,
        minutes: sampler.minutes,
        crashes,
        leaks,
    };
    if let Some(dir) = &options.report {
        write_report(dir, &soak).map_err(SoakError::Output)?;
    }
    Ok(soak)
}

/// A plotted line: its label and points.
type Series = (String, Vec<(f64, f64)>);

/// `soak.json`, `processes.csv`, `stack.csv`, `minutes.csv` and one SVG per figure.
fn write_report(dir: &Path, r: &SoakReport) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(OutputError::create(dir))?;
    let write = |name: &str, text: String| -> Result<(), OutputError> {
        let path = dir.join(name);
        std::fs::File::create(&path)
            .map_err(OutputError::create(&path))?
            .write_all(text.as_bytes())
            .map_err(OutputError::io(&path))
    };
    write("soak.json", format!("{:#}\n", r.to_json()))?;
    let mut csv = String::from(
        "t_s,process,pid,rss_kib,pss_kib,private_kib,shared_kib,locked_kib,fds,cpu_percent\n",
    );
    for (name, series) in &r.processes {
        for (s, cpu) in series.iter().zip(cpu_percent(series)) {
            csv.push_str(&format!(
                "{:.1},{name},{},{},{},{},{},{},{},{cpu:.2}\n",
                s.t_s,
                s.pid,
                s.rss_kib,
                s.pss_kib,
                s.private_kib,
                s.shared_kib,
                s.locked_kib,
                s.fds
            ));
        }
    }
    write("processes.csv", csv)?;
    let mut csv = String::from(
        "t_s,shm_files,shm_bytes,log_bytes,overruns,missed_deadlines,max_consecutive_overruns,restarts\n",
    );
    for s in &r.stack {
        csv.push_str(&format!(
            "{:.1},{},{},{},{},{},{},{}\n",
            s.t_s,
            s.shm_files,
            s.shm_bytes,
            s.log_bytes,
            s.overruns,
            s.missed_deadlines,
            s.max_consecutive_overruns,
            s.restarts
        ));
    }
    write("stack.csv", csv)?;
    let mut csv = String::from("minute,samples,e2e_p50_us,e2e_p99_us\n");
    for m in &r.minutes {
        csv.push_str(&format!(
            "{},{},{:.2},{:.2}\n",
            m.minute, m.samples, m.p50_us, m.p99_us
        ));
    }
    write("minutes.csv", csv)?;
    let per_process = |figure: &dyn Fn(&ProcessSample) -> f64| -> Vec<Series> {
        r.processes
            .iter()
            .map(|(n, s)| (n.clone(), s.iter().map(|p| (p.t_s, figure(p))).collect()))
            .collect()
    };
    let stack = |label: &str, figure: &dyn Fn(&StackSample) -> f64| {
        vec![(
            label.to_owned(),
            r.stack.iter().map(|s| (s.t_s, figure(s))).collect(),
        )]
    };
    let charts: Vec<(&str, &str, &str, Vec<Series>)> = vec![
        (
            "rss.svg",
            "Resident set per process",
            "RSS [MiB]",
            per_process(&|s| s.rss_kib as f64 / 1024.0),
        ),
        (
            "private.svg",
            "Private memory per process",
            "private [MiB]",
            per_process(&|s| s.private_kib as f64 / 1024.0),
        ),
        (
            "fds.svg",
            "Open descriptors per process",
            "descriptors",
            per_process(&|s| s.fds as f64),
        ),
        (
            "cpu.svg",
            "CPU per process",
            "CPU [% of a core]",
            r.processes
                .iter()
                .map(|(n, s)| {
                    (
                        n.clone(),
                        s.iter().map(|p| p.t_s).zip(cpu_percent(s)).collect(),
                    )
                })
                .collect(),
        ),
        (
            "shm.svg",
            "Shared-memory files of the vehicle",
            "files",
            stack("/dev/shm files", &|s| s.shm_files as f64),
        ),
        (
            "log.svg",
            "Flight log",
            "log [MB]",
            stack("log", &|s| s.log_bytes as f64 / 1e6),
        ),
        (
            "overruns.svg",
            "Overruns and missed deadlines (every process)",
            "count",
            [
                stack("overruns", &|s| s.overruns as f64),
                stack("missed deadlines", &|s| s.missed_deadlines as f64),
                stack("longest run of overruns", &|s| {
                    s.max_consecutive_overruns as f64
                }),
            ]
            .concat(),
        ),
        (
            "e2e.svg",
            "End-to-end latency per minute (IMU → actuator)",
            "latency [µs]",
            vec![
                (
                    "p99".to_owned(),
                    r.minutes
                        .iter()
                        .map(|m| (f64::from(m.minute), m.p99_us))
                        .collect(),
                ),
                (
                    "p50".to_owned(),
                    r.minutes
                        .iter()
                        .map(|m| (f64::from(m.minute), m.p50_us))
                        .collect(),
                ),
            ],
        ),
    ];
    for (file, caption, y, series) in charts {
        let x = if file == "e2e.svg" {
            "minute"
        } else {
            "time [s]"
        };
        match line_chart(&dir.join(file), caption, x, y, series) {
            Ok(()) | Err(OutputError::NothingToPlot { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    fn sample(t_s: f64, pid: i32, rss_kib: u64, fds: u64, cpu_s: f64) -> ProcessSample {
        ProcessSample {
            t_s,
            pid,
            rss_kib,
            fds,
            cpu_s,
            ..ProcessSample::default()
        }
    }

    #[test]
    fn growth_is_taken_from_the_warmup_to_the_end_and_the_largest_process_is_named() {
        let processes = vec![
            (
                "mixer".to_owned(),
                vec![
                    sample(0.0, 1, 5000, 10, 0.0),
                    sample(300.0, 1, 10_000, 12, 1.0),
                    sample(3600.0, 1, 10_050, 12, 2.0),
                ],
            ),
            (
                "logger".to_owned(),
                vec![
                    sample(0.0, 2, 8000, 10, 0.0),
                    sample(310.0, 2, 8000, 10, 1.0),
                    sample(3600.0, 2, 8400, 13, 2.0),
                ],
            ),
        ];
        // The start-up's growth (mixer 5000 → 10 000) is not counted.
        let g = largest_growth(&processes, 300.0, |s| s.rss_kib as f64, Growth::percent).unwrap();
        assert_eq!(g.process, "logger");
        assert!((g.percent() - 5.0).abs() < 1e-9, "{g:?}");
        let f = largest_growth(&processes, 300.0, |s| s.fds as f64, Growth::delta).unwrap();
        assert_eq!((f.process.as_str(), f.delta()), ("logger", 3.0));
        // A series that ends before the warm-up has no growth to give.
        assert!(largest_growth(&processes, 4000.0, |s| s.fds as f64, Growth::delta).is_none());
    }

    #[test]
    fn rss_growth_is_each_instance_against_itself_after_it_settled() {
        let processes = vec![(
            "mixer".to_owned(),
            vec![
                sample(0.0, 1, 5000, 10, 0.0),
                sample(300.0, 1, 9000, 10, 1.0),
                sample(400.0, 1, 9000, 10, 1.0),
                // Killed; its successor touches more in its first seconds (start-up), then
                // is flat, then grows 1 %.
                sample(405.0, 7, 6000, 10, 0.0),
                sample(465.0, 7, 9900, 10, 0.5),
                sample(600.0, 7, 9900, 10, 0.5),
                sample(3600.0, 7, 9999, 10, 0.5),
                // A successor that did not live past its settling has no growth to give.
                sample(3605.0, 9, 4000, 10, 0.0),
                sample(3610.0, 9, 9000, 10, 0.0),
            ],
        )];
        let g = largest_instance_rss_growth(&processes, 300.0).unwrap();
        assert_eq!(g.process, "mixer (pid 7)");
        assert!((g.percent() - 1.0).abs() < 1e-9, "{g:?}");
        // The role's series counts the steps between instances: 9000 → 9000 end-to-end here,
        // though pid 9 started at 4000.
        let series =
            largest_growth(&processes, 300.0, |s| s.rss_kib as f64, Growth::percent).unwrap();
        assert_eq!((series.from, series.to), (9000.0, 9000.0));
        // Nothing lived long enough.
        assert!(largest_instance_rss_growth(&processes, 4000.0).is_none());
    }

    #[test]
    fn cpu_per_interval_counts_a_restarted_instance_from_zero() {
        let series = [
            sample(0.0, 7, 0, 0, 1.0),
            sample(10.0, 7, 0, 0, 3.0),
            // Killed and restarted: the new instance used 0.5 s.
            sample(20.0, 8, 0, 0, 0.5),
        ];
        let cpu = cpu_percent(&series);
        assert_eq!(cpu.len(), 3);
        assert!((cpu[1] - 20.0).abs() < 1e-9);
        assert!((cpu[2] - 5.0).abs() < 1e-9);
    }

    #[test]
    fn counters_of_a_restarted_role_are_carried_over() {
        let mut c = Carried::default();
        assert_eq!(c.update(1000, [2, 1]), [2, 1]);
        assert_eq!(c.update(2000, [3, 1]), [3, 1]);
        // A new instance: its steps start over, and so do its counters.
        assert_eq!(c.update(100, [1, 0]), [4, 1]);
        assert_eq!(c.update(900, [2, 2]), [5, 3]);
    }

    #[test]
    fn a_minute_is_the_histogram_less_the_one_at_its_start_unless_the_actuator_restarted() {
        let mut before = rtflight_runtime::telemetry::new_histogram();
        before.record(10_000).unwrap();
        let mut now = before.clone();
        for _ in 0..99 {
            now.record(50_000).unwrap();
        }
        let d = interval(&now, Some(&before));
        assert_eq!(d.len(), 99);
        assert!(d.equivalent(d.value_at_quantile(0.99), 50_000));
        // Restarted: fewer samples than at the minute's start; all of them are the minute's.
        let mut fresh = rtflight_runtime::telemetry::new_histogram();
        fresh.record(20_000).unwrap();
        assert_eq!(interval(&fresh, Some(&now)).len(), 1);
    }

    #[test]
    fn kills_are_spread_over_the_run_in_causal_order() {
        let plan = kill_plan(3600.0, 1.0);
        assert_eq!(plan.len(), 59);
        assert_eq!(plan[0].0, Duration::from_secs(60));
        assert_eq!(plan[0].1, Role::CAUSAL_ORDER[0]);
        assert_eq!(plan[6].1, Role::CAUSAL_ORDER[0]);
        assert!(plan.iter().all(|(_, _, s)| *s == FaultSignal::Kill));
        assert!(kill_plan(3600.0, 0.0).is_empty());
    }

    #[test]
    fn this_process_can_be_read() {
        let me = read_process(std::process::id() as i32, 1.0, 100.0).unwrap();
        assert!(me.rss_kib > 0 && me.fds >= 3, "{me:?}");
        assert!(me.private_kib + me.shared_kib >= me.rss_kib / 2);
        assert!(read_process(i32::MAX, 1.0, 100.0).is_none());
    }

    #[test]
    fn bad_options_are_refused_before_anything_starts() {
        let base = SoakOptions {
            fly: FlyOptions::default(),
            duration_s: 60.0,
            kills_per_minute: 1.0,
            sample_every_s: 5.0,
            report: None,
        };
        let e = soak(&SoakOptions {
            duration_s: -1.0,
            ..base.clone()
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "--duration -1 must be more than 0 s");
        let e = soak(&SoakOptions {
            kills_per_minute: 100.0,
            ..base.clone()
        })
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--kills-per-minute 100 must be between 0 and 30"),
            "{e}"
        );
        let e = soak(&SoakOptions {
            sample_every_s: 0.0,
            ..base
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "--sample-every 0 must be more than 0 s");
    }
}
