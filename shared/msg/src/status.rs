//! Process status: each process publishes its own on `status/<role>` (history 1), the
//! launcher and `rtflight top` read them.

use super::{Header, Wire};
use iceoryx2::prelude::ZeroCopySend;
use rtflight_laws::schedule::Topic;

/// Lifecycle of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ProcessState {
    /// Setting up.
    Starting = 0,
    /// Every port is up; waiting for the first input (or, for the plant, for "go").
    Ready = 1,
    /// Running its loop.
    Running = 2,
    /// The plant finished the flight (mission completed or duration reached).
    Finished = 3,
    /// Shutting down.
    Stopping = 4,
}

impl ProcessState {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Ready,
            2 => Self::Running,
            3 => Self::Finished,
            4 => Self::Stopping,
            _ => Self::Starting,
        }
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
    /// Simulated time reached (plant) [ns].
    pub sim_time_ns: u64,
    /// Largest tilt seen (plant) [rad].
    pub max_tilt_rad: f64,
    /// Highest altitude above home (plant) [m].
    pub max_altitude_m: f64,
    /// Last true position, NED from home (plant) [m].
    pub position: [f64; 3],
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
            sim_time_ns: 0,
            max_tilt_rad: 0.0,
            max_altitude_m: 0.0,
            position: [0.0; 3],
            state: state as u8,
            rt_applied: 0,
            lockstep: true,
            on_ground: true,
        }
    }

    /// The lifecycle state.
    pub fn process_state(&self) -> ProcessState {
        ProcessState::from_u8(self.state)
    }
}

impl Wire for ProcessStatus {
    type Value = ProcessStatus;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "status";
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, value: &Self) -> Self {
        Self { header, ..*value }
    }
    fn decode(&self) -> Self {
        *self
    }
}

/// The launcher's "go" to the plant (lockstep: start stepping; the operator command is
/// already published by then, so the commander sees it at step 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.Go")]
pub struct Go {
    /// Header.
    pub header: Header,
    /// Stop after this many steps (0 = until the mission completes).
    pub max_steps: u64,
}

impl Wire for Go {
    type Value = u64;
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "go";
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, value: &u64) -> Self {
        Self {
            header,
            max_steps: *value,
        }
    }
    fn decode(&self) -> u64 {
        self.max_steps
    }
}
