//! The flight logger's parts that need no IPC: the log's definitions, the merge of every
//! topic's received samples into step order, sequence-gap counting, and the bounded write
//! buffer between the receiving thread and the one that writes the file (PX4's logger has the
//! same split: `logger.cpp` fills a ring buffer, `log_writer_file.cpp` empties it).

use rtflight_config::{Config, ParamNumber};
use rtflight_laws::sim::TopicStore;
use rtflight_laws::stages::Sample;
use rtflight_ulog::flight_log::{Definitions, Param, StepLogger};
use rtflight_ulog::writer::TooLong;
use std::collections::VecDeque;
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};

/// The info key of the mission setpoint generation flown (`[position] trajectory`, or the
/// mission's own): a replay of the position law needs it, and it is no PX4 parameter.
pub const INFO_TRAJECTORY: &str = "rtflight_trajectory";
/// The info key of the thrust-vector → attitude conversion (`[position] attitude_setpoint`).
pub const INFO_ATTITUDE_SETPOINT: &str = "rtflight_attitude_setpoint";
/// The info key of the logging profile (`[logger] profile`): a replay needs every sample.
pub const INFO_LOG_PROFILE: &str = "rtflight_log_profile";

/// Parameters a log carries for its readers that are no setting of the stack: a replay
/// leaves them out.
pub const LOG_ONLY_PARAMS: &[&str] = &["MAV_TYPE"];

/// PX4's `MAV_TYPE` for a multicopter of `rotors` rotors (MAVLink's `MAV_TYPE`: quadrotor 2,
/// hexarotor 13, octorotor 14, tricopter 15, dodecarotor 29), which Flight Review names the
/// vehicle by.
pub const fn mav_type(rotors: usize) -> i32 {
    match rotors {
        3 => 15,
        6 => 13,
        8 => 14,
        12 => 29,
        _ => 2,
    }
}

/// PX4's `ver_sw_release` of this crate's version: `0xAABBCCTT`, major, minor, patch and the
/// type (255 a release).
pub fn ver_sw_release() -> u32 {
    let part = |s: &str| s.parse::<u32>().unwrap_or(0) & 0xFF;
    let mut v = env!("CARGO_PKG_VERSION").split('.');
    let (major, minor, patch) = (
        part(v.next().unwrap_or("0")),
        part(v.next().unwrap_or("0")),
        part(v.next().unwrap_or("0")),
    );
    (major << 24) | (minor << 16) | (patch << 8) | 0xFF
}

/// The definitions every rtflight log starts with: identity, the two position-law choices
/// that are not numbers, and the PX4-named parameters of `config` (the values in force).
/// `ver_data_format` 2 says the GPS fields are in degrees and metres (`latitude_deg`), which
/// is when Flight Review reads them; `sys_uuid` names the vehicle, which Flight Review groups
/// a vehicle's logs by.
pub fn definitions(config: &Config, start_us: u64) -> Definitions<'static> {
    let mut params: Vec<(&'static str, Param)> = config
        .px4_params()
        .into_iter()
        .map(|p| {
            let v = match p.value {
                ParamNumber::Real(x) => Param::F32(x),
                ParamNumber::Int(i) => Param::I32(i),
            };
            (p.name, v)
        })
        .collect();
    params.push(("MAV_TYPE", Param::I32(mav_type(config.mixer.rotors.len()))));
    Definitions {
        start_us,
        info_u32: vec![("ver_data_format", 2), ("ver_sw_release", ver_sw_release())],
        info: vec![
            ("sys_name", "rtflight".to_owned()),
            ("sys_uuid", format!("rtflight-{}", config.vehicle.name)),
            ("ver_sw", env!("CARGO_PKG_VERSION").to_owned()),
            ("ver_hw", "SITL".to_owned()),
            (
                INFO_TRAJECTORY,
                config.position.trajectory.name().to_owned(),
            ),
            (
                INFO_ATTITUDE_SETPOINT,
                config.position.attitude_setpoint.name().to_owned(),
            ),
            (INFO_LOG_PROFILE, config.logger.profile.name().to_owned()),
        ],
        params,
    }
}

/// Declares [`Pending`] over the [`TopicStore`] fields the log is made of (every topic of
/// [`rtflight_msg::with_logged_topics!`]).
macro_rules! pending {
    ($($field:ident: $wire:ty),* $(,)?) => {
        /// Samples received and not yet logged, per topic in arrival order (which is step
        /// order for each publisher), and the latest logged value of each.
        #[derive(Debug, Default)]
        pub struct Pending {
            $(
                #[doc = concat!("`", stringify!($field), "` samples waiting.")]
                pub $field: VecDeque<Sample<<$wire as rtflight_msg::Wire>::Value>>,
            )*
            store: TopicStore,
        }

        impl Pending {
            /// The lowest step waiting, if any.
            pub fn first_step(&self) -> Option<u64> {
                [$(self.$field.front().map(|s| s.step)),*].into_iter().flatten().min()
            }

            /// Samples waiting, all topics.
            pub fn len(&self) -> usize {
                0 $(+ self.$field.len())*
            }

            /// Nothing waiting.
            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Moves the samples of step `k` at the queue fronts into the store.
            fn take_step(&mut self, k: u64) {
                $(
                    while self.$field.front().is_some_and(|s| s.step <= k) {
                        self.store.$field = self.$field.pop_front();
                    }
                )*
            }
        }
    };
}

rtflight_msg::with_logged_topics!(pending);

impl Pending {
    /// Logs, in step order, every waiting sample of a step up to `last` into `out`; returns
    /// the number of steps logged. A sample that arrives after its step was logged (real
    /// time: a slow producer) is logged with the next batch at its own timestamp.
    pub fn log_until(
        &mut self,
        last: u64,
        logger: &mut StepLogger,
        out: &mut Vec<u8>,
    ) -> Result<u64, TooLong> {
        let mut steps = 0;
        while let Some(k) = self.first_step().filter(|k| *k <= last) {
            self.take_step(k);
            logger.step(out, k, &self.store)?;
            steps += 1;
        }
        Ok(steps)
    }
}

/// Counts samples lost before they were read: a publisher numbers its samples, so a jump in
/// the sequence of the same publisher is that many samples the receive queue dropped. A new
/// publisher (a restarted process) starts its own count.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceGaps {
    last: Option<(u32, u64)>,
    /// Samples lost so far.
    pub lost: u64,
    /// Samples received that did not decode (a byte naming no value), dropped.
    pub rejected: u64,
}

impl SequenceGaps {
    /// Notes a sample `sequence` of publisher `pid`.
    pub fn observe(&mut self, pid: u32, sequence: u64) {
        if let Some((last_pid, last_seq)) = self.last
            && last_pid == pid
            && sequence > last_seq + 1
        {
            self.lost += sequence - last_seq - 1;
        }
        self.last = Some((pid, sequence));
    }
}

/// Appends the logged strings (ULog 'L' and 'C' messages) of `chunk`, a run of whole
/// messages, to `into`: when a chunk is dropped its data goes, but the arming, mode and
/// failsafe messages in it are kept for the next one (a few bytes against kilobytes of data).
pub fn keep_logged_strings(chunk: &[u8], into: &mut Vec<u8>) {
    use rtflight_ulog::kind;
    let mut at = 0;
    while let Some(head) = chunk.get(at..at + 3) {
        let end = at + 3 + usize::from(u16::from_le_bytes([head[0], head[1]]));
        let Some(message) = chunk.get(at..end) else {
            return;
        };
        if matches!(head[2], kind::LOGGING | kind::LOGGING_TAGGED) {
            into.extend_from_slice(message);
        }
        at = end;
    }
}

/// What became of a chunk handed to the [`WriteBuffer`].
#[derive(Debug, PartialEq, Eq)]
pub enum Push {
    /// Queued for the writer.
    Queued,
    /// Dropped: the buffer was full (its bytes are counted).
    Dropped,
}

#[derive(Debug, Default)]
struct BufferState {
    chunks: VecDeque<Vec<u8>>,
    bytes: usize,
    high_water: usize,
    dropped_bytes: u64,
    closed: bool,
    spare: Vec<Vec<u8>>,
}

/// The bounded buffer between receiving and writing: chunks of whole ULog messages, at most
/// `capacity` bytes queued. In real time a chunk that does not fit is dropped, so a slow disk
/// never holds up the receiving side (and so never a control loop); in lockstep the pusher
/// waits for room, and the plant waits for the logger.
#[derive(Debug)]
pub struct WriteBuffer {
    state: Mutex<BufferState>,
    changed: Condvar,
    capacity: usize,
}

impl WriteBuffer {
    /// A buffer of `capacity` bytes.
    pub fn new(capacity: usize) -> Self {
        Self {
            state: Mutex::new(BufferState::default()),
            changed: Condvar::new(),
            capacity,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BufferState> {
        // A panicking writer thread leaves the queue as it was: keep using it.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// An empty chunk to fill (a recycled one when there is one).
    pub fn chunk(&self) -> Vec<u8> {
        let mut chunk = self.lock().spare.pop().unwrap_or_default();
        chunk.clear();
        chunk
    }

    /// Queues `chunk`, waiting for room if `wait`, dropping it otherwise when it does not fit.
    /// A chunk larger than the whole buffer is queued once the buffer is empty.
    pub fn push(&self, chunk: Vec<u8>, wait: bool) -> Push {
        if chunk.is_empty() {
            self.recycle(chunk);
            return Push::Queued;
        }
        let mut s = self.lock();
        let fits = |s: &BufferState| s.bytes == 0 || s.bytes + chunk.len() <= self.capacity;
        while wait && !fits(&s) && !s.closed {
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        if !fits(&s) || s.closed {
            s.dropped_bytes += chunk.len() as u64;
            s.spare.push(chunk);
            return Push::Dropped;
        }
        s.bytes += chunk.len();
        s.high_water = s.high_water.max(s.bytes);
        s.chunks.push_back(chunk);
        drop(s);
        self.changed.notify_all();
        Push::Queued
    }

    /// The next chunk to write, waiting for one; `None` once closed and empty.
    pub fn pop(&self) -> Option<Vec<u8>> {
        let mut s = self.lock();
        loop {
            if let Some(chunk) = s.chunks.pop_front() {
                s.bytes -= chunk.len();
                drop(s);
                self.changed.notify_all();
                return Some(chunk);
            }
            if s.closed {
                return None;
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Gives a written chunk back for reuse.
    pub fn recycle(&self, chunk: Vec<u8>) {
        let mut s = self.lock();
        if s.spare.len() < 8 {
            s.spare.push(chunk);
        }
    }

    /// No more chunks: the writer finishes what is queued, then `pop` returns `None`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.changed.notify_all();
    }

    /// Most bytes queued at once so far.
    pub fn high_water(&self) -> usize {
        self.lock().high_water
    }

    /// Bytes dropped so far.
    pub fn dropped_bytes(&self) -> u64 {
        self.lock().dropped_bytes
    }
}

/// Every CPU's time from `/proc/stat`'s first line [clock ticks]: all of it, and the idle
/// part (idle and iowait).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CpuTimes {
    /// Every state summed.
    pub total: u64,
    /// Idle and waiting for I/O.
    pub idle: u64,
}

impl CpuTimes {
    /// The `cpu` line of `/proc/stat` (user nice system idle iowait irq softirq steal …);
    /// `None` if it is not there.
    pub fn parse(proc_stat: &str) -> Option<Self> {
        let line = proc_stat.lines().find(|l| l.starts_with("cpu "))?;
        let ticks: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .map(str::parse)
            .collect::<Result<_, _>>()
            .ok()?;
        // guest and guest_nice (9th, 10th) are already counted in user and nice.
        let total = ticks.iter().take(8).sum();
        let idle = ticks.get(3)? + ticks.get(4).unwrap_or(&0);
        Some(Self { total, idle })
    }

    /// The busy fraction between `before` and `self` (PX4's `cpuload.load`), in [0, 1].
    pub fn load_since(self, before: Self) -> f32 {
        let total = self.total.saturating_sub(before.total);
        let idle = self.idle.saturating_sub(before.idle);
        if total == 0 {
            return 0.0;
        }
        (1.0 - idle as f64 / total as f64).clamp(0.0, 1.0) as f32
    }
}

/// The fraction of memory in use from `/proc/meminfo`: 1 − MemAvailable / MemTotal (PX4's
/// `cpuload.ram_usage`); `None` if either is missing.
pub fn ram_usage(meminfo: &str) -> Option<f32> {
    let kib = |key: &str| -> Option<f64> {
        let line = meminfo.lines().find(|l| l.starts_with(key))?;
        line[key.len()..].split_whitespace().next()?.parse().ok()
    };
    let (total, available) = (kib("MemTotal:")?, kib("MemAvailable:")?);
    (total > 0.0).then(|| (1.0 - available / total).clamp(0.0, 1.0) as f32)
}

/// Free space is read again after this many bytes written: at the default profile's rate a
/// few times a minute, and never more than a chunk's worth past the floor.
pub const FREE_SPACE_CHECK_BYTES: u64 = 1 << 20;

/// What the writer thread reports to the receiving one.
#[derive(Debug, Default)]
pub struct WriterState {
    /// Bytes in the file so far.
    pub file_bytes: AtomicU64,
    /// A write failed (the error is on stderr): nothing more is written.
    pub write_failed: AtomicBool,
    /// The disk's free space fell below `[logger] min_free_mb`: nothing more is written.
    pub storage_full: AtomicBool,
}

impl WriterState {
    /// Nothing more goes to the file.
    pub fn stopped(&self) -> bool {
        self.write_failed.load(Ordering::Relaxed) || self.storage_full.load(Ordering::Relaxed)
    }
}

/// Empties `buffer` into `file` until the buffer is closed; returns the bytes it did not
/// write. Before the first chunk and after each [`FREE_SPACE_CHECK_BYTES`] written it asks
/// `free_bytes` how much room the disk has left, and stops writing — for good, with a
/// warning — once a chunk would take it below `floor_bytes` (PX4's logger refuses to log on
/// a full card, `logger/util.cpp`): a log never fills the disk that the rest of the system
/// lives on. On a write error or a full disk it goes on emptying the buffer, so the receiving
/// side never waits on a dead disk, and counts what it could not write.
pub fn write_out(
    buffer: &WriteBuffer,
    file: &mut impl Write,
    mut free_bytes: impl FnMut() -> std::io::Result<u64>,
    floor_bytes: u64,
    state: &WriterState,
    mut warn: impl FnMut(&str),
) -> u64 {
    let mut lost = 0u64;
    // Bytes the disk may still take before free space is read again.
    let mut room = 0u64;
    let mut since_check = u64::MAX;
    while let Some(chunk) = buffer.pop() {
        let len = chunk.len() as u64;
        if !state.stopped() && (since_check >= FREE_SPACE_CHECK_BYTES || len > room) {
            // Free space that cannot be read is not a reason to stop a flight's log.
            let free = free_bytes().unwrap_or(u64::MAX);
            room = free.saturating_sub(floor_bytes);
            since_check = 0;
            if len > room {
                state.storage_full.store(true, Ordering::Relaxed);
                warn(&format!(
                    "the disk has {} MiB free, the floor is {} MiB ([logger] min_free_mb): \
                     logging stopped",
                    free >> 20,
                    floor_bytes >> 20
                ));
            }
        }
        if state.stopped() {
            lost += len;
        } else if let Err(e) = file.write_all(&chunk) {
            warn(&format!("cannot write: {e}"));
            state.write_failed.store(true, Ordering::Relaxed);
            lost += len;
        } else {
            state.file_bytes.fetch_add(len, Ordering::Relaxed);
            room -= len;
            since_check = since_check.saturating_add(len);
        }
        buffer.recycle(chunk);
    }
    lost
}

#[cfg(test)]
mod tests;
