//! rtflight-logger: the flight logger (PX4's `logger` module). It reads every topic of the
//! stack through its own receive queues, puts the samples in step order, and writes one ULog
//! file per flight under PX4's topic and field names: the definitions and parameters first,
//! then data and logged messages (mode changes, failsafes, restarts). Writing goes through a
//! bounded buffer and its own thread; in real time a full buffer drops data (counted, and
//! marked in the log as a dropout), so a slow disk never holds up a control loop. It is a
//! process like the others: killing it costs the rest of the log and nothing else.

use clap::Parser;
use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Sample;
use rtflight_logger::{
    CpuTimes, Pending, Push, SequenceGaps, WriteBuffer, WriterState, definitions,
    keep_logged_strings, ram_usage, write_out,
};
use rtflight_msg as msg;
use rtflight_msg::{ProcessState, Supervised, Wire};
use rtflight_runtime::InputPort;
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::signals;
use rtflight_runtime::{Auxiliary, AuxiliaryArgs, ProcessError, RunError, StackArgs, StartError};
use rtflight_ulog::flight_log::{self, StepLogger};
use rtflight_ulog::topics::Topic;
use rtflight_ulog::writer::{Level, Writer};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Between two drains in real time: 8 steps at 800 Hz, far inside the receive queue.
const REALTIME_PERIOD: Duration = Duration::from_millis(10);
/// Between two drains in lockstep, where the stack runs 20–30× real time.
const LOCKSTEP_PERIOD: Duration = Duration::from_millis(1);
/// Real time: a step is logged once the IMU is this far past it, so the slowest producer's
/// sample of the step (the 100 Hz position loop, a few ms after the IMU) is there.
const REALTIME_SETTLE_NS: u64 = 20_000_000;
/// Status to the launcher.
const STATUS_PERIOD_NS: u64 = 100_000_000;
/// Between two `cpuload` samples in real time: PX4's `load_mon` publishes at 2 Hz.
const CPULOAD_PERIOD_NS: u64 = 500_000_000;

#[derive(Parser, Debug)]
#[command(name = "rtflight-logger", about = "rtflight's flight logger (ULog)")]
struct Args {
    /// What is flown (the configuration gives the parameters and decimation).
    #[command(flatten)]
    stack: StackArgs,
    /// The ULog file to write.
    #[arg(long)]
    log: PathBuf,
}

impl AuxiliaryArgs for Args {
    fn stack(&mut self) -> &mut StackArgs {
        &mut self.stack
    }
}

/// Declares the logger's subscriptions, one queue per topic.
macro_rules! bus {
    ($($field:ident: $wire:ty),* $(,)?) => {
        struct Bus {
            $($field: (msg::Sub<$wire>, SequenceGaps),)*
        }

        impl Bus {
            fn open(node: &Node<rtflight_msg::Ipc>, vehicle: &str) -> Result<Self, msg::IpcError> {
                Ok(Self {
                    $($field: (
                        msg::queue_subscriber::<$wire>(node, vehicle, <$wire>::NAME, msg::LOG_QUEUE)?,
                        SequenceGaps::default(),
                    ),)*
                })
            }

            /// Moves every received sample into `pending`; the latest IMU step, if any came.
            fn drain(&mut self, pending: &mut Pending) -> Option<u64> {
                let mut imu = None;
                $(
                    let latest = receive(&self.$field.0, &mut pending.$field, &mut self.$field.1);
                    if stringify!($field) == "imu" {
                        imu = latest;
                    }
                )*
                imu
            }

            fn samples_lost(&self) -> u64 {
                0 $(+ self.$field.1.lost)*
            }

            fn samples_rejected(&self) -> u64 {
                0 $(+ self.$field.1.rejected)*
            }
        }
    };
}

rtflight_msg::with_logged_topics!(bus);

/// Takes every queued sample of `sub`; the step of the newest.
fn receive<T: Wire>(
    sub: &msg::Sub<T>,
    queue: &mut VecDeque<Sample<T::Value>>,
    gaps: &mut SequenceGaps,
) -> Option<u64> {
    let mut latest = None;
    while let Ok(Some(sample)) = sub.receive() {
        let payload: &T = &sample;
        let h = *payload.header();
        gaps.observe(h.publisher_pid, h.sequence);
        match payload.decode() {
            Ok(value) => {
                queue.push_back(Sample::new(h.step, h.origin_timestamp_ns, value));
                latest = Some(h.step);
            }
            Err(_) => gaps.rejected += 1,
        }
    }
    latest
}

/// Turns the supervisor's view into logged messages: restarts and given-up roles.
#[derive(Default)]
struct SupervisorEvents {
    last: Option<msg::SupervisorState>,
}

impl SupervisorEvents {
    fn observe(&mut self, out: &mut Vec<u8>, t_us: u64, s: &msg::SupervisorState) {
        if let Some(last) = self.last.replace(*s) {
            for role in Role::ALL {
                let (was, now) = (last.role(role), s.role(role));
                let text = if now.restarts > was.restarts {
                    format!(
                        "rtflight-{} restarted (restart {})",
                        role.name(),
                        now.restarts
                    )
                } else if now.supervised() == Ok(Supervised::GivenUp)
                    && was.supervised() != Ok(Supervised::GivenUp)
                {
                    format!("gave up on rtflight-{}", role.name())
                } else {
                    continue;
                };
                let level = if now.supervised() == Ok(Supervised::GivenUp) {
                    Level::Error
                } else {
                    Level::Warning
                };
                let _ = flight_log::write_text(out, level, t_us, &text);
            }
        }
    }
}

/// Every process's failsafe transitions (`events/<role>`: a sensor unhealthy or failed over,
/// an input stale, a failsafe mode), as logged messages at the stack time they happened, as
/// PX4 logs its sensor failovers and failsafes.
struct FailsafeEvents {
    queues: Vec<(Role, msg::Sub<msg::FailsafeEvent>)>,
}

impl FailsafeEvents {
    fn open(node: &Node<rtflight_msg::Ipc>, vehicle: &str) -> Result<Self, msg::IpcError> {
        let mut queues = Vec::with_capacity(Role::ALL.len());
        for role in Role::ALL {
            let queue =
                msg::subscriber::<msg::FailsafeEvent>(node, vehicle, &msg::events_suffix(role))?;
            queues.push((role, queue));
        }
        Ok(Self { queues })
    }

    /// Writes every event received since the last call; one with an unknown byte is said
    /// as such, not dropped.
    fn drain(&self, out: &mut Vec<u8>) {
        for (role, queue) in &self.queues {
            while let Ok(Some(sample)) = queue.receive() {
                let event: &msg::FailsafeEvent = &sample;
                let what = match (event.failsafe_kind(), event.stale_topic()) {
                    (Ok(kind), Ok(Some(topic))) => format!("{} ({})", kind.name(), topic.name()),
                    (Ok(kind), _) => kind.name().to_owned(),
                    (Err(e), _) => e.to_string(),
                };
                let (level, text) = if event.engaged {
                    (Level::Warning, format!("{}: {what}", role.name()))
                } else {
                    (Level::Info, format!("{}: {what} cleared", role.name()))
                };
                let _ = flight_log::write_text(out, level, event.time_ns / 1000, &text);
            }
        }
    }
}

/// `cpuload` from `/proc/stat` and `/proc/meminfo`, every `period_ns`.
struct HostLoad {
    period_ns: u64,
    last_ns: u64,
    before: Option<CpuTimes>,
    payload: rtflight_ulog::writer::Payload,
}

impl HostLoad {
    fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            last_ns: 0,
            before: None,
            payload: rtflight_ulog::writer::Payload::with_capacity(16),
        }
    }

    /// Appends a `cpuload` message stamped `timestamp_us` once a period has passed since the
    /// last read (the first read only starts the count). A file that cannot be read skips
    /// the sample: the host's load is no reason to stop a log.
    fn sample(&mut self, now_ns: u64, timestamp_us: u64, out: &mut Vec<u8>) {
        if now_ns.saturating_sub(self.last_ns) < self.period_ns {
            return;
        }
        self.last_ns = now_ns;
        let Some(times) = std::fs::read_to_string("/proc/stat")
            .ok()
            .and_then(|s| CpuTimes::parse(&s))
        else {
            return;
        };
        let ram = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|m| ram_usage(&m))
            .unwrap_or(0.0);
        if let Some(before) = self.before.replace(times) {
            rtflight_ulog::topics::cpuload(
                &mut self.payload,
                timestamp_us,
                times.load_since(before),
                ram,
            );
            let _ = Writer::new(out).data(Topic::Cpuload.msg_id(), self.payload.bytes());
        }
    }
}

/// What the writer thread shares with the receiving one.
struct Shared {
    buffer: WriteBuffer,
    writer: WriterState,
}

/// The writer thread: the buffer into `file`, above the free-space floor, then to the disk.
fn write_loop(shared: &Shared, mut file: std::fs::File, path: &std::path::Path, floor: u64) -> u64 {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."))
        .to_path_buf();
    let warn = |m: &str| eprintln!("rtflight-logger: {}: {m}", path.display());
    let lost = write_out(
        &shared.buffer,
        &mut file,
        || rtflight_runtime::free_space_bytes(&dir),
        floor,
        &shared.writer,
        warn,
    );
    // A pipe or a character device has nothing to sync (EINVAL).
    if !shared.writer.stopped()
        && let Err(e) = file.sync_all()
        && e.kind() != std::io::ErrorKind::InvalidInput
    {
        warn(&format!("cannot write: {e}"));
        shared.writer.write_failed.store(true, Ordering::Relaxed);
    }
    lost
}

fn main() -> ExitCode {
    rtflight_runtime::auxiliary_main::<Args>("rtflight-logger", run)
}

fn run(aux: Auxiliary<Args>) -> Result<(), ProcessError> {
    let Auxiliary {
        args, flight, node, ..
    } = aux;
    let config = flight.config;
    let lockstep = !args.stack.realtime;
    let step_ns = config.schedule()?.step_period_ns();
    let intervals = rtflight_ulog::topics::log_intervals_us(&config)?;
    let vehicle = config.vehicle.name.clone();
    let mut bus = Bus::open(&node, &vehicle)?;
    let failsafe_events = FailsafeEvents::open(&node, &vehicle)?;
    let supervisor = rtflight_runtime::ports::subscribe_standalone::<msg::SupervisorState>(
        &node,
        &vehicle,
        msg::SupervisorState::NAME,
    )?;
    let progress = msg::publisher::<msg::Progress>(&node, &vehicle, msg::LOGGER_PROGRESS)?;
    let status_out = msg::publisher::<msg::LoggerStatus>(&node, &vehicle, msg::LoggerStatus::NAME)?;

    let file = std::fs::File::create(&args.log).map_err(|error| StartError::File {
        what: format!("cannot create the log {}", args.log.display()),
        error,
    })?;
    let shared = Arc::new(Shared {
        buffer: WriteBuffer::new(config.logger.buffer_kib as usize * 1024),
        writer: WriterState::default(),
    });
    let floor = u64::from(config.logger.min_free_mb) << 20;
    // The header's timestamp is the clock the samples carry: simulated time from 0 in
    // lockstep, CLOCK_MONOTONIC in real time.
    let start_us = if lockstep { 0 } else { monotonic_ns() / 1000 };
    let mut chunk = shared.buffer.chunk();
    flight_log::write_definitions(&mut chunk, &definitions(&config, start_us)).map_err(|e| {
        StartError::Format {
            what: "the log's definitions",
            reason: e.to_string(),
        }
    })?;
    shared.buffer.push(chunk, true);
    let writer = {
        let shared = Arc::clone(&shared);
        let path = args.log.clone();
        std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || write_loop(&shared, file, &path, floor))
            .map_err(|error| StartError::File {
                what: "cannot start the writer thread".to_owned(),
                error,
            })?
    };

    let mut pending = Pending::default();
    let mut logger = StepLogger::new(intervals);
    // The host's load, real time only: in lockstep it would measure nothing of the flight,
    // and the log would no longer be `sim`'s to the byte.
    let mut load = (!lockstep)
        .then(|| HostLoad::new(CPULOAD_PERIOD_NS.max(intervals[Topic::Cpuload as usize] * 1000)));
    let mut events = SupervisorEvents::default();
    let settle_steps = if lockstep {
        1
    } else {
        REALTIME_SETTLE_NS.div_ceil(step_ns)
    };
    let mut latest_imu: Option<u64> = None;
    let mut last_time_us = start_us;
    // The sample time data was first dropped at, until a chunk goes through again.
    let mut dropping_since_us: Option<u64> = None;
    let mut dropouts = 0u64;
    // The logged strings of dropped chunks, written with the next chunk that goes through.
    let mut kept_strings: Vec<u8> = Vec::new();
    let mut last_status_ns = 0u64;
    let publish_status =
        |state: ProcessState, step: u64, messages: u64, lost: u64, dropouts: u64| {
            let s = msg::LoggerStatus {
                file_bytes: shared.writer.file_bytes.load(Ordering::Relaxed),
                messages,
                dropped_bytes: shared.buffer.dropped_bytes(),
                dropouts,
                samples_lost: lost,
                buffer_high_water: shared.buffer.high_water() as u64,
                state: state as u8,
                write_failed: shared.writer.write_failed.load(Ordering::Relaxed),
                storage_full: shared.writer.storage_full.load(Ordering::Relaxed),
                ..msg::LoggerStatus::default()
            };
            let header = msg::Header {
                step,
                publish_wall_ns: monotonic_ns(),
                publisher_pid: std::process::id(),
                ..msg::Header::default()
            };
            let _ = msg::send(&status_out, header, &s);
        };
    publish_status(ProcessState::Ready, 0, 0, 0, 0);
    eprintln!("rtflight-logger: writing {}", args.log.display());

    loop {
        let stopping = signals::stop_requested() || signals::orphaned();
        let mut chunk = shared.buffer.chunk();
        if let Some(k) = bus.drain(&mut pending) {
            latest_imu = Some(k);
            if let Some(s) = pending.imu.back() {
                last_time_us = s.timestamp_ns / 1000;
            }
        }
        if supervisor.drain().is_some()
            && let Some(s) = supervisor.latest_received()
        {
            events.observe(&mut chunk, last_time_us, &s.value);
        }
        failsafe_events.drain(&mut chunk);
        if let Some(load) = &mut load {
            load.sample(monotonic_ns(), last_time_us, &mut chunk);
        }
        // Lockstep: the IMU of step k goes out once every role has finished k − 1.
        // (A step-0 sample can come twice: before the go, and at the step.)
        let last = if stopping {
            Some(u64::MAX)
        } else {
            latest_imu.and_then(|k| k.checked_sub(settle_steps))
        };
        if let Some(last) = last {
            pending
                .log_until(last, &mut logger, &mut chunk)
                .map_err(|e| RunError::Format {
                    what: "a logged sample",
                    reason: e.to_string(),
                })?;
        }
        if let Some(since) = dropping_since_us
            && !chunk.is_empty()
        {
            // Say how long the gap is before the data after it (ULog 'O'), then the logged
            // strings the dropped chunks held.
            let mut marked = shared.buffer.chunk();
            let ms = last_time_us
                .saturating_sub(since)
                .div_ceil(1000)
                .min(u64::from(u16::MAX));
            let _ = Writer::new(&mut marked).dropout(ms as u16);
            marked.append(&mut kept_strings);
            marked.extend_from_slice(&chunk);
            shared.buffer.recycle(std::mem::replace(&mut chunk, marked));
        }
        let had_data = !chunk.is_empty();
        // If the buffer refuses the chunk, its logged strings go with the next one.
        let strings_before = kept_strings.len();
        if !lockstep {
            keep_logged_strings(&chunk, &mut kept_strings);
        }
        match shared.buffer.push(chunk, lockstep || stopping) {
            Push::Queued => {
                kept_strings.truncate(strings_before);
                if had_data && dropping_since_us.take().is_some() {
                    dropouts += 1;
                }
            }
            Push::Dropped => {
                dropping_since_us.get_or_insert(last_time_us);
            }
        }
        // Only the lockstep plant reads the progress (LoggerGate).
        if lockstep && let Some(k) = latest_imu {
            // Everything published before this drain is out of the receive queues.
            let _ = msg::send(
                &progress,
                msg::Header {
                    step: k,
                    ..msg::Header::default()
                },
                &(),
            );
        }
        let now = monotonic_ns();
        if stopping {
            break;
        }
        if now - last_status_ns >= STATUS_PERIOD_NS {
            last_status_ns = now;
            publish_status(
                ProcessState::Running,
                latest_imu.unwrap_or(0),
                logger.messages,
                bus.samples_lost(),
                dropouts,
            );
        }
        std::thread::sleep(if lockstep {
            LOCKSTEP_PERIOD
        } else {
            REALTIME_PERIOD
        });
    }
    shared.buffer.close();
    let unwritten = writer.join().unwrap_or(0);
    let lost = bus.samples_lost();
    publish_status(
        ProcessState::Finished,
        latest_imu.unwrap_or(0),
        logger.messages,
        lost,
        dropouts,
    );
    let bytes = shared.writer.file_bytes.load(Ordering::Relaxed);
    // A log the floor refused from its start holds nothing: no empty file is left behind.
    if bytes == 0 && shared.writer.storage_full.load(Ordering::Relaxed) {
        let _ = std::fs::remove_file(&args.log);
    }
    eprintln!(
        "rtflight-logger: {}: {:.1} MB, {} messages; dropped {} bytes in {} dropouts, {} samples lost before reading, {} rejected{}",
        args.log.display(),
        bytes as f64 * 1e-6,
        logger.messages,
        shared.buffer.dropped_bytes(),
        dropouts,
        lost,
        bus.samples_rejected(),
        if unwritten > 0 {
            format!(
                "; {unwritten} bytes could not be written{}",
                if shared.writer.storage_full.load(Ordering::Relaxed) {
                    " (the disk's free-space floor)"
                } else {
                    ""
                }
            )
        } else {
            String::new()
        }
    );
    // Let the launcher read the final status before the node goes.
    signals::linger_for_supervisor(Duration::from_millis(200));
    drop(node);
    if shared.writer.write_failed.load(Ordering::Relaxed) {
        return Err(RunError::Incomplete(format!("the log {}", args.log.display())).into());
    }
    Ok(())
}
