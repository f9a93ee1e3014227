//! Lockstep flow control for the flight logger: the plant holds the flight while a live
//! logger trails by more than [`LOG_LAG_STEPS`](msg::LOG_LAG_STEPS) steps, so the logger's
//! receive queues ([`LOG_QUEUE`](msg::LOG_QUEUE) samples) never overflow and a lockstep log
//! holds every sample. Only a logger the supervisor reports alive is waited for: killing it
//! costs the log and nothing else. One that stops keeping up for the lockstep timeout is let
//! go (said on stderr), so a hung logger cannot hang the flight either.

use crate::clock::monotonic_ns;
use crate::ports::{Input, InputPort, Ports};
use crate::signals;
use crate::supervision::SupervisionPorts;
use rtflight_msg as msg;
use std::time::Duration;

/// The plant looks at the logger's progress every this many steps (a drain costs about a
/// microsecond; this keeps it off most steps).
const CHECK_EVERY: u64 = 16;
// The most the logger can trail between two looks fits its queues.
const _: () = assert!(msg::LOG_LAG_STEPS + CHECK_EVERY < msg::LOG_QUEUE as u64);
/// How long the plant sleeps between looks while it waits (wall).
const WAIT: Duration = Duration::from_micros(100);

/// The plant's view of the logger.
pub struct LoggerGate {
    progress: Input<msg::Progress>,
    timeout_ns: u64,
    /// The logger stopped keeping up and is no longer waited for.
    released: bool,
    /// Times the plant waited.
    pub waits: u64,
    /// Wall time spent waiting [ns].
    pub waited_ns: u64,
}

impl LoggerGate {
    /// Opens the logger's progress topic.
    pub fn new(p: &Ports, timeout_ns: u64) -> Result<Self, msg::IpcError> {
        Ok(Self {
            progress: p.subscribe_on(msg::LOGGER_PROGRESS)?,
            timeout_ns,
            released: false,
            waits: 0,
            waited_ns: 0,
        })
    }

    /// Returns once the logger has received step `k - LOG_LAG_STEPS`, or once there is no
    /// live logger to wait for (or a stop was asked for). `beat` keeps the plant's heartbeat.
    pub fn hold(
        &mut self,
        p: &Ports,
        k: u64,
        supervision: &mut SupervisionPorts,
        mut beat: impl FnMut(&mut SupervisionPorts),
    ) {
        if self.released || !k.is_multiple_of(CHECK_EVERY) || k < msg::LOG_LAG_STEPS {
            return;
        }
        let behind = |gate: &Self| {
            gate.progress.drain();
            gate.progress
                .latest_step()
                .is_none_or(|s| s + msg::LOG_LAG_STEPS < k)
        };
        let alive = |s: &SupervisionPorts| s.supervisor_state().is_some_and(|s| s.logger_pid != 0);
        if !alive(supervision) || !behind(self) {
            return;
        }
        let since = monotonic_ns();
        self.waits += 1;
        while alive(supervision) && behind(self) && !signals::stop_requested() {
            if monotonic_ns() - since > self.timeout_ns {
                eprintln!(
                    "rtflight-plant: lockstep: the flight logger has not kept up for {} ms at step {k}; flying on without waiting for it",
                    self.timeout_ns / 1_000_000
                );
                self.released = true;
                break;
            }
            beat(supervision);
            std::thread::sleep(WAIT);
            supervision.drain(p);
        }
        self.waited_ns += monotonic_ns() - since;
    }

    /// What the waits cost, for the plant's last words (`None` if it never waited).
    pub fn summary(&self) -> Option<String> {
        (self.waits > 0).then(|| {
            format!(
                "lockstep: waited {} times ({:.1} ms in all) for the flight logger",
                self.waits,
                self.waited_ns as f64 * 1e-6
            )
        })
    }
}
