//! Process status: each process publishes its own on `status/<role>` (history 1), the
//! launcher and `rtflight top` read them.

use super::{Header, UnknownByte, self_valued_wire};
use iceoryx2::prelude::ZeroCopySend;

rtflight_laws::named_enum! {
    /// Lifecycle of a process.
    #[derive(Debug)]
    pub enum ProcessState: "process state" as u8 {
        /// Setting up.
        Starting = 0 => "starting",
        /// Every port is up; waiting for the first input (or, for the plant, for "go").
        Ready = 1 => "ready",
        /// Running its loop.
        Running = 2 => "running",
        /// The plant finished the flight (mission completed or duration reached).
        Finished = 3 => "finished",
        /// Shutting down.
        Stopping = 4 => "stopping",
    }
}

/// Number of [`StartupPhase`]s.
pub const STARTUP_PHASES: usize = StartupPhase::COUNT;

rtflight_laws::named_enum! {
    /// The phases of a process start (faults.md §3), each stamped with CLOCK_MONOTONIC so the
    /// supervisor can tell where a restart spends its time.
    #[derive(Debug)]
    pub enum StartupPhase: "start-up phase" as u8 {
        /// `main` entered (the end of fork/exec and the dynamic loader).
        Main = 0 => "exec",
        /// Configuration and mission parsed.
        Config = 1 => "config",
        /// Pinning, priority and mlockall applied.
        Realtime = 2 => "realtime",
        /// iceoryx2 node created (dead nodes cleaned up).
        Node = 3 => "node",
        /// Checkpoint restored (or the cold start decided).
        Restored = 4 => "restore",
        /// Every port open: ready for the first trigger.
        Ready = 5 => "ready",
    }
}

/// Status of one process (telemetry; published at ~10 Hz wall time and on state changes).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.ProcessStatus")]
pub struct ProcessStatus {
    /// Header (`step` = last step run).
    pub header: Header,
    /// Steps run.
    pub steps_run: u64,
    /// CPU time used by the process [ns].
    pub cpu_time_ns: u64,
    /// Peak resident set size [KiB].
    pub max_rss_kib: u64,
    /// Inputs that went stale (real-time mode).
    pub stale_inputs: u64,
    /// Lockstep waits longer than the lockstep timeout.
    pub lockstep_stalls: u64,
    /// Steps whose compute took longer than the role's period.
    pub overruns: u64,
    /// Deadlines missed by the plant's timer loop (real-time mode).
    pub missed_deadlines: u64,
    /// Failsafe transitions (engaged or recovered) published so far.
    pub failsafe_events: u64,
    /// Simulated time reached (plant) [ns].
    pub sim_time_ns: u64,
    /// Largest tilt seen (plant) [rad].
    pub max_tilt_rad: f64,
    /// Highest altitude above home (plant) [m].
    pub max_altitude_m: f64,
    /// Last true position, NED from home (plant) [m].
    pub position: [f64; 3],
    /// When each start-up phase ended, CLOCK_MONOTONIC [ns] (0: not reached).
    pub phases_ns: [u64; STARTUP_PHASES],
    /// Samples its inputs received that did not decode (a byte naming no value of its
    /// enumeration): counted and dropped, never read as a default.
    pub rejected_samples: u64,
    /// Revision of the ground station's gain changes the stage applied (0: none).
    pub tuning_revision: u32,
    /// `ProcessState as u8`.
    pub state: u8,
    /// Real-time set-up achieved: bit 0 pinned, bit 1 SCHED_FIFO, bit 2 mlockall.
    pub rt_applied: u8,
    /// 1 in lockstep mode, 0 in real-time mode.
    pub lockstep: bool,
    /// Resting on the ground (plant).
    pub on_ground: bool,
}

impl ProcessStatus {
    /// A status with every counter zero.
    pub fn new(state: ProcessState) -> Self {
        Self {
            header: Header::default(),
            steps_run: 0,
            cpu_time_ns: 0,
            max_rss_kib: 0,
            stale_inputs: 0,
            lockstep_stalls: 0,
            overruns: 0,
            missed_deadlines: 0,
            failsafe_events: 0,
            sim_time_ns: 0,
            max_tilt_rad: 0.0,
            max_altitude_m: 0.0,
            position: [0.0; 3],
            phases_ns: [0; STARTUP_PHASES],
            rejected_samples: 0,
            tuning_revision: 0,
            state: state as u8,
            rt_applied: 0,
            lockstep: true,
            on_ground: true,
        }
    }

    /// The lifecycle state (a received status has been [checked](Self::check)).
    pub fn process_state(&self) -> Result<ProcessState, UnknownByte> {
        ProcessState::try_from(self.state)
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.process_state().map(|_| ())
    }
}

self_valued_wire!(ProcessStatus, "status", crate::Shape::LATEST_VALUE, checked);

/// The flight logger's figures (`logger/status`, history 1), every 100 ms and when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.LoggerStatus")]
pub struct LoggerStatus {
    /// Header; `step` is the last step received.
    pub header: Header,
    /// Bytes in the file so far.
    pub file_bytes: u64,
    /// Data messages logged (handed to the writer).
    pub messages: u64,
    /// Bytes dropped because the write buffer was full (real time).
    pub dropped_bytes: u64,
    /// Dropouts written (each a run of dropped data).
    pub dropouts: u64,
    /// Samples lost before the logger read them (a receive queue overflowed): per-publisher
    /// sequence gaps.
    pub samples_lost: u64,
    /// Most bytes the write buffer held.
    pub buffer_high_water: u64,
    /// [`ProcessState`] as a byte: Ready once its subscriptions are up, Running, Finished
    /// when the file is complete and closed.
    pub state: u8,
    /// The file could not be written (the error is on the logger's stderr).
    pub write_failed: bool,
    /// The disk fell below `[logger] min_free_mb`: logging stopped there.
    pub storage_full: bool,
    /// Reserved, zero.
    pub reserved: [u8; 5],
}

impl LoggerStatus {
    /// The logger's lifecycle state (a received status has been [checked](Self::check)).
    pub fn process_state(&self) -> Result<ProcessState, UnknownByte> {
        ProcessState::try_from(self.state)
    }

    /// Every enumeration byte names a value.
    pub fn check(&self) -> Result<(), UnknownByte> {
        self.process_state().map(|_| ())
    }
}

self_valued_wire!(
    LoggerStatus,
    "logger/status",
    crate::Shape::FEW_READERS,
    checked
);
