//! Latency and jitter measurement in every loop (architecture.md §8): preallocated
//! HdrHistograms (1 ns resolution, 2 significant digits: every value within 1 %, nothing
//! allocated when recording) of
//! loop period jitter (late and early separately, so both are visible), compute time per step,
//! hop latency of each input (receive − publish), age of each input when used, and — at the
//! actuator — the end-to-end latency from the IMU sample to the actuator output with its
//! per-hop breakdown; plus counters of overruns, missed deadlines and stale inputs.
//!
//! Every recording function takes its timestamps as arguments, so the arithmetic is tested
//! with synthetic times (a fake clock) and the loops pass CLOCK_MONOTONIC.

use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use rtflight_laws::schedule::Role;

/// Highest value a histogram holds [ns] (60 s); larger values saturate.
pub const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant digits: 2, every value recorded within 1 % (a 4.1 µs hop to 32 ns). With 3, a
/// histogram to [`HIGHEST_NS`] is 27 648 counters (221 KiB, locked by `mlockall`; a
/// control process keeps 10 to 20 of them) and a snapshot after an hour outgrows its
/// shared-memory slot; with 2 it is 3 840 (30 KiB).
pub const SIGNIFICANT_DIGITS: u8 = 2;

/// The counter of a process's own histograms: 4 bytes (a 15 KiB histogram, locked in RAM;
/// u64 would double it), enough for 62 days of an 800 Hz loop in one bucket, after which
/// a bucket saturates (every record is saturating) while the total count stays exact.
/// Decoded snapshots are u64 (the V2 encoding does not carry the counter's width).
pub type LoopCount = u32;
/// A histogram of a process's own loop.
pub type LoopHistogram = Histogram<LoopCount>;

/// A fresh histogram with the project's bounds.
pub fn new_histogram<C: hdrhistogram::Counter>() -> Histogram<C> {
    // The bounds are constants that hdrhistogram accepts (1 ≤ low, high ≥ 2·low, sigfig ≤ 5).
    match Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_DIGITS) {
        Ok(h) => h,
        Err(_) => Histogram::new(SIGNIFICANT_DIGITS).unwrap_or_else(|_| unreachable_histogram()),
    }
}

#[allow(
    clippy::panic,
    reason = "only reachable if hdrhistogram rejects constant, valid bounds"
)]
fn unreachable_histogram<C: hdrhistogram::Counter>() -> Histogram<C> {
    panic!("hdrhistogram rejected constant bounds")
}

/// Names of the end-to-end metrics, in chain order.
pub const CHAIN_METRICS: [&str; 5] = [
    "e2e.imu_to_actuator",
    "e2e.imu_to_estimator",
    "e2e.estimator_to_attitude",
    "e2e.attitude_to_mixer",
    "e2e.mixer_to_actuator",
];

/// The histograms and counters of one process.
pub struct LoopMetrics {
    /// Loop period longer than nominal, by how much [ns].
    pub jitter_late: LoopHistogram,
    /// Loop period shorter than nominal, by how much [ns].
    pub jitter_early: LoopHistogram,
    /// Compute time of each step [ns].
    pub compute: LoopHistogram,
    /// Per input: hop latency (receive − publish) [ns].
    pub hops: Vec<(String, LoopHistogram)>,
    /// Per input: age when used (step start − publish) [ns].
    pub ages: Vec<(String, LoopHistogram)>,
    /// End to end (actuator only): total and per hop, in [`CHAIN_METRICS`] order [ns].
    pub chain: Vec<LoopHistogram>,
    /// A stage's own latencies ([`RunOptions::histograms`](crate::RunOptions)), e.g. the
    /// actuator's command → wire [ns].
    pub extra: Vec<(String, LoopHistogram)>,
    /// Steps whose compute exceeded the nominal period.
    pub overruns: u64,
    /// The longest run of overruns in a row: one overrun is a late output, several in a row
    /// are a stage that cannot keep its rate (`rtflight bench soak` holds it to 3).
    pub max_consecutive_overruns: u64,
    consecutive_overruns: u64,
    /// Timer deadlines missed by more than a period (plant).
    pub missed_deadlines: u64,
    /// Inputs that went stale.
    pub stale_inputs: u64,
    /// Samples the stage could not publish (no shared memory to loan).
    pub failed_sends: u64,
    /// Trajectory rows dropped because the writer fell behind (plant, real time).
    pub dropped_rows: u64,
    /// Steps measured.
    pub steps: u64,
    /// Revision of the ground station's gain changes the stage applied (reported at once in
    /// the process status, which confirms the change to the ground station).
    pub tuning_revision: u32,
    nominal_period_ns: u64,
    record_jitter: bool,
    last_start_ns: Option<u64>,
}

impl LoopMetrics {
    /// Metrics for a loop of `nominal_period_ns` reading `inputs` (names); the chain metrics
    /// exist when `with_chain`. `record_jitter` is off in lockstep, where the wall-clock period
    /// means nothing. Everything is allocated here.
    pub fn new(
        nominal_period_ns: u64,
        inputs: &[&str],
        with_chain: bool,
        record_jitter: bool,
    ) -> Self {
        Self {
            jitter_late: new_histogram(),
            jitter_early: new_histogram(),
            compute: new_histogram(),
            hops: inputs
                .iter()
                .map(|n| (format!("hop.{n}"), new_histogram()))
                .collect(),
            ages: inputs
                .iter()
                .map(|n| (format!("age.{n}"), new_histogram()))
                .collect(),
            chain: if with_chain {
                CHAIN_METRICS.iter().map(|_| new_histogram()).collect()
            } else {
                Vec::new()
            },
            extra: Vec::new(),
            overruns: 0,
            max_consecutive_overruns: 0,
            consecutive_overruns: 0,
            missed_deadlines: 0,
            stale_inputs: 0,
            failed_sends: 0,
            dropped_rows: 0,
            steps: 0,
            tuning_revision: 0,
            nominal_period_ns,
            record_jitter,
            last_start_ns: None,
        }
    }

    /// Adds the stage's own histograms, named `names` (recorded with
    /// [`record_extra`](Self::record_extra) by index).
    pub fn with_extra(mut self, names: &[&str]) -> Self {
        self.extra = names
            .iter()
            .map(|n| ((*n).to_owned(), new_histogram()))
            .collect();
        self
    }

    /// Records `value` in the stage's own histogram `index`.
    pub fn record_extra(&mut self, index: usize, value: u64) {
        if let Some((_, h)) = self.extra.get_mut(index) {
            h.saturating_record(value);
        }
    }

    /// A step that started at `start_ns` and ended at `end_ns`: period jitter against the
    /// previous start, compute time, overrun. Returns `true` for an overrun.
    pub fn record_step(&mut self, start_ns: u64, end_ns: u64) -> bool {
        if self.record_jitter
            && let Some(last) = self.last_start_ns
        {
            self.record_period(start_ns.saturating_sub(last));
        }
        self.last_start_ns = Some(start_ns);
        self.record_compute(start_ns, end_ns)
    }

    /// Compute time of a step from `start_ns` to `end_ns` (no period jitter: timer loops
    /// record theirs with [`record_wake`](Self::record_wake)); `true` for an overrun.
    pub fn record_compute(&mut self, start_ns: u64, end_ns: u64) -> bool {
        self.steps += 1;
        let compute = end_ns.saturating_sub(start_ns);
        self.compute.saturating_record(compute);
        let overrun = compute > self.nominal_period_ns;
        if overrun {
            self.overruns += 1;
            self.consecutive_overruns += 1;
            self.max_consecutive_overruns =
                self.max_consecutive_overruns.max(self.consecutive_overruns);
        } else {
            self.consecutive_overruns = 0;
        }
        overrun
    }

    /// A timer loop woke at `woke_ns` for `deadline_ns` (the plant): the lateness is its jitter
    /// (cyclictest's latency); each whole period of lateness is a missed deadline (the loop
    /// skips those cycles).
    pub fn record_wake(&mut self, deadline_ns: u64, woke_ns: u64) {
        if woke_ns >= deadline_ns {
            let late = woke_ns - deadline_ns;
            self.jitter_late.saturating_record(late);
            self.missed_deadlines += late / self.nominal_period_ns.max(1);
        } else {
            self.jitter_early.saturating_record(deadline_ns - woke_ns);
        }
    }

    fn record_period(&mut self, period_ns: u64) {
        if period_ns >= self.nominal_period_ns {
            self.jitter_late
                .saturating_record(period_ns - self.nominal_period_ns);
        } else {
            self.jitter_early
                .saturating_record(self.nominal_period_ns - period_ns);
        }
    }

    /// Input `index` delivered a sample published at `publish_ns`, received at `receive_ns`.
    pub fn record_hop(&mut self, index: usize, publish_ns: u64, receive_ns: u64) {
        if let Some((_, h)) = self.hops.get_mut(index) {
            h.saturating_record(receive_ns.saturating_sub(publish_ns));
        }
    }

    /// Input `index`'s latest sample (published at `publish_ns`) is used at `now_ns`.
    pub fn record_age(&mut self, index: usize, publish_ns: u64, now_ns: u64) {
        if let Some((_, h)) = self.ages.get_mut(index) {
            h.saturating_record(now_ns.saturating_sub(publish_ns));
        }
    }

    /// The chain of an actuator output: publish offsets from the IMU sample [ns] of the
    /// estimator, attitude, mixer and actuator (header `chain_ns`).
    pub fn record_chain(&mut self, chain_ns: &[u32; 4]) {
        if self.chain.len() != CHAIN_METRICS.len() || chain_ns.contains(&0) {
            return;
        }
        let c = chain_ns.map(u64::from);
        let values = [
            c[3],
            c[0],
            c[1].saturating_sub(c[0]),
            c[2].saturating_sub(c[1]),
            c[3].saturating_sub(c[2]),
        ];
        for (h, v) in self.chain.iter_mut().zip(values) {
            h.saturating_record(v);
        }
    }

    /// Number of histograms in a snapshot.
    pub fn histogram_count(&self) -> usize {
        3 + self.hops.len() + self.ages.len() + self.chain.len() + self.extra.len()
    }

    /// Every histogram with its name.
    pub fn named(&self) -> Vec<(&str, &LoopHistogram)> {
        let mut v: Vec<(&str, &LoopHistogram)> = vec![
            ("jitter.late", &self.jitter_late),
            ("jitter.early", &self.jitter_early),
            ("compute", &self.compute),
        ];
        v.extend(self.hops.iter().map(|(n, h)| (n.as_str(), h)));
        v.extend(self.ages.iter().map(|(n, h)| (n.as_str(), h)));
        v.extend(CHAIN_METRICS.iter().copied().zip(self.chain.iter()));
        v.extend(self.extra.iter().map(|(n, h)| (n.as_str(), h)));
        v
    }

    /// The histogram at `index` of a snapshot (the order of [`named`](Self::named)), with its
    /// name; allocation-free.
    pub fn histogram_at(&self, index: usize) -> Option<(&str, &LoopHistogram)> {
        let fixed = [
            ("jitter.late", &self.jitter_late),
            ("jitter.early", &self.jitter_early),
            ("compute", &self.compute),
        ];
        if let Some(f) = fixed.get(index) {
            return Some(*f);
        }
        let mut i = index - fixed.len();
        for list in [&self.hops, &self.ages] {
            if let Some((n, h)) = list.get(i) {
                return Some((n.as_str(), h));
            }
            i -= list.len();
        }
        if let Some(h) = self.chain.get(i) {
            return Some((CHAIN_METRICS[i], h));
        }
        i -= self.chain.len();
        self.extra.get(i).map(|(n, h)| (n.as_str(), h))
    }

    /// Writes a snapshot's head into `out` (cleared first): role, counters, histogram count.
    pub fn encode_head(&self, role: Role, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(MAGIC);
        out.push(role as u8);
        for c in [
            self.overruns,
            self.missed_deadlines,
            self.stale_inputs,
            self.steps,
            self.failed_sends,
            self.dropped_rows,
            self.max_consecutive_overruns,
        ] {
            out.extend_from_slice(&c.to_le_bytes());
        }
        out.extend_from_slice(&(self.histogram_count() as u32).to_le_bytes());
    }

    /// Appends histogram `index` (HdrHistogram V2 encoding, with its name) to `out`.
    pub fn encode_histogram(
        &self,
        index: usize,
        serializer: &mut V2Serializer,
        out: &mut Vec<u8>,
    ) -> Result<(), TelemetryError> {
        let (name, h) = self
            .histogram_at(index)
            .ok_or(TelemetryError::NoHistogram(index))?;
        out.extend_from_slice(&(name.len() as u16).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        let len_at = out.len();
        out.extend_from_slice(&0u32.to_le_bytes());
        let n = serializer
            .serialize(h, out)
            .map_err(|e| TelemetryError::Histogram(format!("{name}: {e:?}")))?;
        out[len_at..len_at + 4].copy_from_slice(&(n as u32).to_le_bytes());
        Ok(())
    }

    /// Serialises role, counters and every histogram into `out` (cleared first; its capacity
    /// is reused).
    pub fn encode(
        &self,
        role: Role,
        serializer: &mut V2Serializer,
        out: &mut Vec<u8>,
    ) -> Result<(), TelemetryError> {
        self.encode_head(role, out);
        for index in 0..self.histogram_count() {
            self.encode_histogram(index, serializer, out)?;
        }
        Ok(())
    }
}

const MAGIC: &[u8; 4] = b"RTFT";

/// A decoded telemetry snapshot of one process.
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// The process's role.
    pub role: Role,
    /// Overruns.
    pub overruns: u64,
    /// Missed deadlines.
    pub missed_deadlines: u64,
    /// Stale inputs.
    pub stale_inputs: u64,
    /// Samples that could not be published.
    pub failed_sends: u64,
    /// Trajectory rows dropped.
    pub dropped_rows: u64,
    /// The longest run of overruns in a row.
    pub max_consecutive_overruns: u64,
    /// Steps measured.
    pub steps: u64,
    /// Named histograms.
    pub histograms: Vec<(String, Histogram<u64>)>,
}

impl Telemetry {
    /// The histogram called `name`.
    pub fn get(&self, name: &str) -> Option<&Histogram<u64>> {
        self.histograms
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, h)| h)
    }
}

/// Why a telemetry snapshot could not be encoded or decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TelemetryError {
    /// The snapshot ends before byte `at` of what it says it holds.
    Truncated {
        /// Where it ends.
        at: usize,
    },
    /// The bytes do not start like a snapshot.
    NotASnapshot,
    /// The role byte names no role.
    Role(rtflight_msg::UnknownByte),
    /// A histogram's name is not UTF-8.
    Name,
    /// There is no histogram of this index.
    NoHistogram(usize),
    /// HdrHistogram refused a histogram (its name and reason).
    Histogram(String),
}

impl std::fmt::Display for TelemetryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Truncated { at } => write!(f, "telemetry truncated at byte {at}"),
            Self::NotASnapshot => f.write_str("not a telemetry snapshot"),
            Self::Role(e) => write!(f, "{e}"),
            Self::Name => f.write_str("a histogram name is not UTF-8"),
            Self::NoHistogram(i) => write!(f, "no histogram {i}"),
            Self::Histogram(e) => f.write_str(e),
        }
    }
}

impl std::error::Error for TelemetryError {}

/// Decodes what [`LoopMetrics::encode`] wrote.
pub fn decode(bytes: &[u8]) -> Result<Telemetry, TelemetryError> {
    let mut at = 0usize;
    let mut take = |n: usize| -> Result<&[u8], TelemetryError> {
        let s = bytes
            .get(at..at + n)
            .ok_or(TelemetryError::Truncated { at })?;
        at += n;
        Ok(s)
    };
    fn array<const N: usize>(bytes: &[u8]) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&bytes[..N]);
        a
    }
    if take(4)? != MAGIC {
        return Err(TelemetryError::NotASnapshot);
    }
    let role = Role::try_from(take(1)?[0]).map_err(TelemetryError::Role)?;
    let mut u64s = [0u64; 7];
    for v in &mut u64s {
        *v = u64::from_le_bytes(array(take(8)?));
    }
    let count = u32::from_le_bytes(array(take(4)?));
    let mut histograms = Vec::with_capacity(count.min(1024) as usize);
    let mut deserializer = Deserializer::new();
    for _ in 0..count {
        let name_len = u16::from_le_bytes(array(take(2)?)) as usize;
        let name = String::from_utf8(take(name_len)?.to_vec()).map_err(|_| TelemetryError::Name)?;
        let len = u32::from_le_bytes(array(take(4)?)) as usize;
        let mut slice = take(len)?;
        let h: Histogram<u64> = deserializer
            .deserialize(&mut slice)
            .map_err(|e| TelemetryError::Histogram(format!("{name}: {e:?}")))?;
        histograms.push((name, h));
    }
    Ok(Telemetry {
        role,
        overruns: u64s[0],
        missed_deadlines: u64s[1],
        stale_inputs: u64s[2],
        steps: u64s[3],
        failed_sends: u64s[4],
        dropped_rows: u64s[5],
        max_consecutive_overruns: u64s[6],
        histograms,
    })
}

#[cfg(test)]
mod tests;

/// Period of telemetry snapshots (wall) [ns].
pub const TELEMETRY_PERIOD_NS: u64 = 1_000_000_000;

/// Encodes a telemetry snapshot once a period, one histogram per call: a whole one takes
/// ~64 µs for an actuator (`benches/telemetry.rs`), which would delay a step once a second.
/// Buffer and serializer are reused, so it does not allocate once the buffer has grown.
pub struct SnapshotEncoder {
    role: Role,
    buffer: Vec<u8>,
    serializer: V2Serializer,
    last_ns: u64,
    /// The next histogram of the snapshot being encoded, if one is.
    next: Option<usize>,
}

impl SnapshotEncoder {
    /// An encoder for `role`'s snapshots; the first is due at once.
    pub fn new(role: Role) -> Self {
        Self {
            role,
            buffer: Vec::with_capacity(rtflight_msg::MAX_TELEMETRY_BYTES),
            serializer: V2Serializer::new(),
            last_ns: 0,
            next: None,
        }
    }

    /// Call between steps: once a period has passed it starts a snapshot, then encodes one
    /// histogram per call; returns the snapshot with its last histogram.
    pub fn advance(&mut self, metrics: &LoopMetrics, now_ns: u64) -> Option<&[u8]> {
        let index = match self.next {
            Some(i) => i,
            None if now_ns.saturating_sub(self.last_ns) >= TELEMETRY_PERIOD_NS => {
                self.last_ns = now_ns;
                metrics.encode_head(self.role, &mut self.buffer);
                0
            }
            None => return None,
        };
        let count = metrics.histogram_count();
        if index < count
            && metrics
                .encode_histogram(index, &mut self.serializer, &mut self.buffer)
                .is_err()
        {
            // Dropped: a snapshot without one of its histograms would hide it.
            self.next = None;
            return None;
        }
        if index + 1 >= count {
            self.next = None;
            Some(&self.buffer)
        } else {
            self.next = Some(index + 1);
            None
        }
    }

    /// A whole snapshot now (at shutdown), abandoning one in progress.
    pub fn encode_now(&mut self, metrics: &LoopMetrics) -> Option<&[u8]> {
        self.next = None;
        metrics
            .encode(self.role, &mut self.serializer, &mut self.buffer)
            .ok()
            .map(|()| self.buffer.as_slice())
    }
}

/// Publishes a process's telemetry snapshot once a second, between steps and a bounded piece
/// at a time ([`SnapshotEncoder`]), and whole at shutdown.
pub struct TelemetryOutput {
    publisher: rtflight_msg::BytesPub,
    encoder: SnapshotEncoder,
    /// An oversized snapshot was said (once).
    said_oversized: bool,
}

impl TelemetryOutput {
    /// The telemetry publisher of `role` of `vehicle`.
    pub fn new(
        node: &iceoryx2::prelude::Node<rtflight_msg::Ipc>,
        vehicle: &str,
        role: Role,
    ) -> Result<Self, rtflight_msg::IpcError> {
        Ok(Self {
            publisher: rtflight_msg::telemetry_publisher(node, vehicle, role)?,
            encoder: SnapshotEncoder::new(role),
            said_oversized: false,
        })
    }

    /// Call between steps (see [`SnapshotEncoder::advance`]); sends a completed snapshot.
    pub fn advance(&mut self, metrics: &LoopMetrics, now_ns: u64) {
        if let Some(bytes) = self.encoder.advance(metrics, now_ns) {
            send(&self.publisher, bytes, &mut self.said_oversized);
        }
    }

    /// Publishes a whole snapshot now.
    pub fn publish(&mut self, metrics: &LoopMetrics) {
        if let Some(bytes) = self.encoder.encode_now(metrics) {
            send(&self.publisher, bytes, &mut self.said_oversized);
        }
    }
}

/// Sends a snapshot that fits its slot; one that does not is said once (between steps) and
/// not sent: the launcher's figures then stop at the last one that fitted.
fn send(publisher: &rtflight_msg::BytesPub, bytes: &[u8], said_oversized: &mut bool) {
    if bytes.len() <= rtflight_msg::MAX_TELEMETRY_BYTES {
        let _ = rtflight_msg::send_bytes(publisher, bytes);
    } else if !std::mem::replace(said_oversized, true) {
        eprintln!(
            "telemetry: a snapshot of {} bytes exceeds its {} bytes of shared memory and is not sent",
            bytes.len(),
            rtflight_msg::MAX_TELEMETRY_BYTES
        );
    }
}
