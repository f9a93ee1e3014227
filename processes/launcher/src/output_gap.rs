//! The output gap of a fault: the longest interval without the faulted role's output
//! ([`Role::primary_output`]) around it, from the last sample before the fault to the first
//! after its recovery, as a consumer saw it — whatever recovered it (a cold or warm restart, a
//! spare's hand-over). The launcher reads every restartable role's output headers at each
//! supervision tick and keeps a few seconds of them; a fault's gap is measured once its first
//! output plus a margin has passed.
//!
//! Beside it, like for like, the baseline: the longest interval of the same output in a window
//! of the same length just before, with no fault in it. In real time the output's ordinary
//! jitter alone makes intervals longer than a period; a gap equal to its baseline is a fault
//! that cost nothing.

use crate::supervisor::FaultRecord;
use rtflight_laws::schedule::{Role, Schedule, Topic};
use rtflight_msg as msg;
use std::collections::VecDeque;

/// Around a fault, the window looks this far before the signal and after the first output
/// (wall) [ns]: well past a slow output's period (the vehicle status, 50 ms).
const MARGIN_NS: u64 = 120_000_000;
/// Output headers kept per role: at 800 Hz twenty seconds, which covers a fault's window
/// (twice the margin and the gap, wall) in lockstep flights up to 60× real time.
const KEPT: usize = 16_000;

/// When a sample of the role's output was published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Publish time (CLOCK_MONOTONIC) [ns].
    pub wall_ns: u64,
    /// The step it was published for.
    pub step: u64,
    /// Who published it.
    pub pid: u32,
}

/// How far back a replica's copy of a step is looked for: more than the launcher's queue
/// per publisher holds between two drains.
const REPLICA_LOOKBACK: usize = 4 * msg::LOG_QUEUE;

/// Adds `stamp` to `stamps` as a consumer sees the output: an active standby's copy of a
/// step another instance already published (it arrives in its own publisher's queue, after
/// the other's) counts once, at the earlier publish time; anything else in arrival order.
pub fn add_stamp(stamps: &mut VecDeque<Stamp>, stamp: Stamp) {
    let copy = stamps
        .iter_mut()
        .rev()
        .take(REPLICA_LOOKBACK)
        .find(|s| s.step == stamp.step && s.pid != stamp.pid);
    match copy {
        Some(s) => s.wall_ns = s.wall_ns.min(stamp.wall_ns),
        None => {
            if stamps.len() == KEPT {
                stamps.pop_front();
            }
            stamps.push_back(stamp);
        }
    }
}

/// The longest interval without output in a window: in wall time (what real time
/// measures) and in physics steps (what lockstep measures: its wall time includes the
/// plant's waits, its steps do not).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// The longest wall time between two consecutive samples [ms].
    pub ms: f64,
    /// The most physics steps between two consecutive samples.
    pub steps: u64,
}

/// The largest intervals between consecutive `stamps` (in publish order) that overlap
/// `[from_ns, to_ns]`; `None` unless the stamps reach from before `from_ns` to after `to_ns`
/// (otherwise the window was not seen whole).
pub fn largest_gap(stamps: &[Stamp], from_ns: u64, to_ns: u64) -> Option<Gap> {
    let before = stamps.iter().rposition(|s| s.wall_ns <= from_ns)?;
    let after = stamps.iter().position(|s| s.wall_ns >= to_ns)?;
    stamps[before..=after].windows(2).fold(None, |gap, w| {
        let ms = w[1].wall_ns.saturating_sub(w[0].wall_ns) as f64 * 1e-6;
        let steps = w[1].step.saturating_sub(w[0].step);
        Some(gap.map_or(Gap { ms, steps }, |g: Gap| Gap {
            ms: g.ms.max(ms),
            steps: g.steps.max(steps),
        }))
    })
}

/// Output samples a consumer missed in a gap of `gap_steps`, at one sample every
/// `period_steps`.
pub fn missed_outputs(gap_steps: u64, period_steps: u64) -> u64 {
    (gap_steps / period_steps.max(1)).saturating_sub(1)
}

/// Drains the headers of one output topic.
trait HeaderQueue {
    fn drain(&self, each: &mut dyn FnMut(&msg::Header));
}

impl<T: msg::Wire> HeaderQueue for msg::Sub<T> {
    fn drain(&self, each: &mut dyn FnMut(&msg::Header)) {
        while let Ok(Some(sample)) = self.receive() {
            let payload: &T = &sample;
            each(payload.header());
        }
    }
}

/// One watched role.
struct Watched {
    role: Role,
    queue: Box<dyn HeaderQueue>,
    stamps: VecDeque<Stamp>,
    period_steps: u64,
}

/// Every restartable role's output, as the launcher sees it.
pub struct OutputWatch {
    roles: Vec<Watched>,
    /// Faults (by index) whose window has passed: measured once, gap or not.
    measured: Vec<bool>,
}

fn queue<T: msg::Wire + 'static>(
    node: &iceoryx2::prelude::Node<msg::Ipc>,
    vehicle: &str,
) -> Result<Box<dyn HeaderQueue>, msg::IpcError> {
    Ok(Box::new(msg::queue_subscriber::<T>(
        node,
        vehicle,
        T::NAME,
        msg::LOG_QUEUE,
    )?))
}

impl OutputWatch {
    /// Subscribes to the primary output of every restartable role of `vehicle`.
    pub fn new(
        node: &iceoryx2::prelude::Node<msg::Ipc>,
        vehicle: &str,
        schedule: &Schedule,
    ) -> Result<Self, msg::IpcError> {
        let mut roles = Vec::new();
        for role in Role::ALL.into_iter().filter(|r| r.restartable()) {
            let topic = role.primary_output();
            let queue = match topic {
                Topic::AngularVelocity => queue::<msg::AngularVelocity>(node, vehicle)?,
                Topic::VehicleStatus => queue::<msg::VehicleStatus>(node, vehicle)?,
                Topic::AttitudeSetpoint => queue::<msg::AttitudeSetpoint>(node, vehicle)?,
                Topic::TorqueThrustSetpoint => queue::<msg::TorqueThrustSetpoint>(node, vehicle)?,
                Topic::MotorCommands => queue::<msg::MotorCommands>(node, vehicle)?,
                Topic::ActuatorOutputs => queue::<msg::ActuatorOutputs>(node, vehicle)?,
                _ => continue,
            };
            roles.push(Watched {
                role,
                queue,
                stamps: VecDeque::with_capacity(KEPT),
                period_steps: schedule.topic_period(topic),
            });
        }
        Ok(Self {
            roles,
            measured: Vec::new(),
        })
    }

    /// Takes what was published since the last call.
    pub fn drain(&mut self) {
        for w in &mut self.roles {
            let stamps = &mut w.stamps;
            w.queue.drain(&mut |h| {
                add_stamp(
                    stamps,
                    Stamp {
                        wall_ns: h.publish_wall_ns,
                        step: h.step,
                        pid: h.publisher_pid,
                    },
                );
            });
        }
    }

    /// Measures, once, every fault whose window has passed by `now_ns` (a window the kept
    /// headers do not cover whole leaves the fault without a gap).
    pub fn measure(&mut self, faults: &mut [FaultRecord], now_ns: u64) {
        self.measured.resize(faults.len(), false);
        let signals: Vec<u64> = faults.iter().map(|f| f.signal_ns).collect();
        for (f, measured) in faults.iter_mut().zip(&mut self.measured) {
            let (false, Some(first)) = (*measured, f.first_output_ns) else {
                continue;
            };
            let Some(w) = self.roles.iter_mut().find(|w| w.role == f.role) else {
                *measured = true;
                continue;
            };
            let (from, to) = (f.signal_ns.saturating_sub(MARGIN_NS), first + MARGIN_NS);
            let reached = w.stamps.back().is_some_and(|s| s.wall_ns >= to);
            let lost = w.stamps.front().is_some_and(|s| s.wall_ns > from);
            // Until a sample after the window has come in, unless its start is gone already.
            if now_ns < to || !(reached || lost) {
                continue;
            }
            *measured = true;
            let stamps = w.stamps.make_contiguous();
            f.output_gap =
                largest_gap(stamps, from, to).map(|g| (g, missed_outputs(g.steps, w.period_steps)));
            f.output_gap_baseline = baseline_window(from, to, &signals)
                .and_then(|(base_from, base_to)| largest_gap(stamps, base_from, base_to));
        }
    }
}

/// How long after its signal an earlier fault may still disturb an output (a restart with
/// no spare is tens of milliseconds; this is generous) [ns].
const DISTURBED_NS: u64 = 1_000_000_000;

/// The baseline of the fault window `[from, to]`: the window of the same length that ends
/// where it begins, unless an earlier fault (in `signals`, every fault's signal time) may
/// still have disturbed it — then there is no fault-free baseline.
pub fn baseline_window(from: u64, to: u64, signals: &[u64]) -> Option<(u64, u64)> {
    let base_from = from.checked_sub(to.saturating_sub(from))?;
    // This fault's own signal is a margin after `from`; later ones are not before it.
    let disturbed = signals
        .iter()
        .any(|&s| s < from + MARGIN_NS && s + DISTURBED_NS + MARGIN_NS > base_from);
    (!disturbed).then_some((base_from, from))
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    const MS: u64 = 1_000_000;

    /// An 800 Hz output that stops at 100 ms and comes back at 112.5 ms.
    fn with_hole() -> Vec<Stamp> {
        (0..400u64)
            .map(|k| Stamp {
                wall_ns: k * 1_250_000,
                step: k,
                pid: 1,
            })
            .filter(|s| !(81..90).contains(&s.step))
            .collect()
    }

    #[test]
    fn the_gap_is_the_longest_interval_without_output_around_the_fault() {
        let g = largest_gap(&with_hole(), 95 * MS, 130 * MS).unwrap();
        assert_eq!(g.steps, 10);
        assert!((g.ms - 12.5).abs() < 1e-9, "{g:?}");
        assert_eq!(missed_outputs(g.steps, 1), 9);
        // An output every other step (the actuator's 400 Hz) missing none: period 2, gap 2.
        assert_eq!(missed_outputs(2, 2), 0);
    }

    #[test]
    fn wall_time_and_steps_are_each_the_largest_of_the_window() {
        // Lockstep: the plant waited 30 ms (wall) for a respawn between two steps, and the
        // role was down for 16 steps that went by quickly.
        let s = [(0, 0), (1, 1), (31, 2), (32, 18), (33, 19)].map(|(ms, step)| Stamp {
            wall_ns: ms * MS,
            step,
            pid: 1,
        });
        let g = largest_gap(&s, 0, 33 * MS).unwrap();
        assert_eq!(g.steps, 16);
        assert!((g.ms - 30.0).abs() < 1e-9, "{g:?}");
    }

    #[test]
    fn a_window_not_seen_whole_has_no_gap() {
        let s = with_hole();
        // Nothing before the window: the launcher's memory does not reach back.
        assert!(largest_gap(&s[10..], 5 * MS, 130 * MS).is_none());
        // Nothing after it yet.
        assert!(largest_gap(&s, 95 * MS, 600 * MS).is_none());
    }

    #[test]
    fn the_baseline_is_the_window_before_and_only_when_no_fault_is_in_it() {
        let (from, to) = (3_000 * MS, 3_300 * MS);
        let own = from + MARGIN_NS;
        // The fault's own signal (and a later fault's) is not in the baseline.
        assert_eq!(
            baseline_window(from, to, &[own, 5_000 * MS]),
            Some((2_700 * MS, 3_000 * MS))
        );
        // Another fault half a second earlier may still disturb it; one 2 s earlier not.
        assert_eq!(baseline_window(from, to, &[2_500 * MS, own]), None);
        assert!(baseline_window(from, to, &[1_000 * MS, own]).is_some());
        // A window too early in the flight has none.
        assert_eq!(baseline_window(100 * MS, 400 * MS, &[]), None);
        // The baseline of an 800 Hz output with a hole later on is one period.
        let g = largest_gap(&with_hole(), 20 * MS, 90 * MS).unwrap();
        assert_eq!(g.steps, 1);
    }

    #[test]
    fn no_fault_no_hole() {
        let all: Vec<Stamp> = (0..100u64)
            .map(|k| Stamp {
                wall_ns: k * 1_250_000,
                step: k,
                pid: 1,
            })
            .collect();
        let g = largest_gap(&all, 10 * MS, 50 * MS).unwrap();
        assert_eq!(g.steps, 1);
        assert_eq!(missed_outputs(g.steps, 1), 0);
    }

    #[test]
    fn an_active_standby_fills_the_current_instances_hole() {
        // Two replicas publish every step (pid 2 a little later); pid 1 dies after step 80.
        // Drained one publisher's queue after the other, as iceoryx2 hands them out.
        let mut stamps = VecDeque::new();
        for batch in 0..4u64 {
            for pid in [1u32, 2] {
                for k in batch * 50..(batch + 1) * 50 {
                    if pid == 1 && k > 80 {
                        continue;
                    }
                    let late = if pid == 2 { 200_000 } else { 0 };
                    add_stamp(
                        &mut stamps,
                        Stamp {
                            wall_ns: k * 1_250_000 + late,
                            step: k,
                            pid,
                        },
                    );
                }
            }
        }
        // One stamp per step, the earlier copy's time.
        assert_eq!(stamps.len(), 200);
        assert_eq!(stamps[10].wall_ns, 10 * 1_250_000);
        let g = largest_gap(stamps.make_contiguous(), 90 * MS, 120 * MS).unwrap();
        assert_eq!(g.steps, 1, "{g:?}");
        assert!(g.ms < 1.5, "{g:?}");
        // Without the standby, the hole.
        let alone: Vec<Stamp> = stamps.iter().copied().filter(|s| s.step <= 80).collect();
        assert!(largest_gap(&alone, 90 * MS, 120 * MS).is_none());
    }
}
