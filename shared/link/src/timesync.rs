//! The board's clock on ours: MAVLink's TIMESYNC protocol (v1, the mavlink devguide's
//! `services/timesync_v1`; the filter after PX4 `src/lib/timesync/Timesync.cpp`).
//!
//! We send TIMESYNC {tc1 = 0, ts1 = our time}; the board answers {tc1 = its time, ts1 = ours
//! echoed}. With the round trip `rtt = now − ts1`, the observed offset (ours − the board's)
//! is `(ts1 + now)/2 − tc1`: exact when both legs take as long. A double exponential
//! smoothing follows offset and skew, its gains scheduled from `ALPHA_INITIAL` to
//! `ALPHA_FINAL` over the first [`CONVERGENCE_SAMPLES`] answers. Answers that took longer
//! than [`MAX_RTT_NS`] are not used; [`MAX_HIGH_DEVIATIONS`] answers in a row more than
//! [`MAX_DEVIATION_NS`] off the estimate mean the board's clock jumped (it rebooted): the
//! filter starts again. A board's own request (tc1 = 0) is answered.
//!
//! PX4 converges over 500 answers; at our 10 Hz request rate that is 50 s before a vehicle
//! could arm, so we converge over 50 (5 s), with PX4's gains and thresholds otherwise.

use mavlink::dialects::common::{MavMessage, TIMESYNC_DATA};

/// Answers slower than this are not used [ns] (PX4 MAX_RTT_SAMPLE).
pub const MAX_RTT_NS: u64 = 10_000_000;
/// An answer this far off the estimate is a deviation [ns] (PX4 MAX_DEVIATION_SAMPLE).
pub const MAX_DEVIATION_NS: f64 = 100e6;
/// Deviations in a row that reset the filter (PX4 MAX_CONSECUTIVE_HIGH_DEVIATION).
pub const MAX_HIGH_DEVIATIONS: u32 = 10;
/// Answers until the estimate counts as converged.
pub const CONVERGENCE_SAMPLES: u32 = 50;
const ALPHA_INITIAL: f64 = 0.05;
const ALPHA_FINAL: f64 = 0.003;
const BETA_INITIAL: f64 = 0.05;
const BETA_FINAL: f64 = 0.003;

/// What one TIMESYNC did.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "the answer is sent at once; boxing it would allocate on the receive path"
)]
pub enum TimesyncEvent {
    /// The board asked: send this answer.
    Answer(MavMessage),
    /// An answer was used: its round trip and how far it was off the estimate before [ns].
    Sample {
        /// Round trip [ns].
        rtt_ns: u64,
        /// |observed − estimated| offset before the update [ns].
        deviation_ns: u64,
    },
    /// An answer was too slow to use.
    SlowAnswer(u64),
    /// An answer deviated (not used); the filter keeps its estimate.
    Deviation(u64),
    /// The board's clock jumped: the filter started again.
    Reset,
    /// An answer to a request that is not ours (or from the future).
    Foreign,
}

/// The offset filter.
#[derive(Debug, Clone, Default)]
pub struct TimeSync {
    samples: u32,
    offset_ns: f64,
    skew_ns: f64,
    high_deviations: u32,
    /// Filter resets (the board's clock jumped).
    pub resets: u32,
    /// Answers not used because they were too slow.
    pub slow_answers: u64,
}

impl TimeSync {
    /// A filter that has heard nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// The request to send at `now_ns` (our CLOCK_MONOTONIC).
    pub fn request(now_ns: u64, target_system: u8, target_component: u8) -> MavMessage {
        MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            ts1: now_ns as i64,
            target_system,
            target_component,
        })
    }

    /// Takes a TIMESYNC that arrived at `now_ns`.
    pub fn accept(&mut self, m: &TIMESYNC_DATA, now_ns: u64) -> TimesyncEvent {
        if m.tc1 == 0 {
            return TimesyncEvent::Answer(MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: now_ns as i64,
                ts1: m.ts1,
                target_system: 0,
                target_component: 0,
            }));
        }
        let Ok(sent) = u64::try_from(m.ts1) else {
            return TimesyncEvent::Foreign;
        };
        if sent == 0 || sent > now_ns {
            return TimesyncEvent::Foreign;
        }
        let rtt = now_ns - sent;
        if rtt > MAX_RTT_NS {
            self.slow_answers += 1;
            return TimesyncEvent::SlowAnswer(rtt);
        }
        let observed = (sent as f64 + now_ns as f64) / 2.0 - m.tc1 as f64;
        let deviation = (observed - self.offset_ns).abs();
        if self.converged() && deviation > MAX_DEVIATION_NS {
            self.high_deviations += 1;
            if self.high_deviations > MAX_HIGH_DEVIATIONS {
                self.restart();
                return TimesyncEvent::Reset;
            }
            return TimesyncEvent::Deviation(deviation as u64);
        }
        self.high_deviations = 0;
        self.add(observed);
        TimesyncEvent::Sample {
            rtt_ns: rtt,
            deviation_ns: if self.samples == 1 {
                0
            } else {
                deviation as u64
            },
        }
    }

    fn add(&mut self, observed: f64) {
        if self.samples == 0 {
            self.offset_ns = observed;
            self.skew_ns = 0.0;
        } else {
            let p = (f64::from(self.samples) / f64::from(CONVERGENCE_SAMPLES)).min(1.0);
            let alpha = ALPHA_INITIAL + p * (ALPHA_FINAL - ALPHA_INITIAL);
            let beta = BETA_INITIAL + p * (BETA_FINAL - BETA_INITIAL);
            let previous = self.offset_ns;
            self.offset_ns = alpha * observed + (1.0 - alpha) * (self.offset_ns + self.skew_ns);
            self.skew_ns = beta * (self.offset_ns - previous) + (1.0 - beta) * self.skew_ns;
        }
        self.samples = self.samples.saturating_add(1);
    }

    /// Starts again (the board rebooted), counting it as a reset.
    pub fn restart(&mut self) {
        *self = Self {
            resets: self.resets + 1,
            slow_answers: self.slow_answers,
            ..Self::default()
        };
    }

    /// `true` once [`CONVERGENCE_SAMPLES`] answers were used since the last reset.
    pub fn converged(&self) -> bool {
        self.samples >= CONVERGENCE_SAMPLES
    }

    /// Answers used since the last reset.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Our time minus the board's [ns] (`None` before the first answer).
    pub fn offset_ns(&self) -> Option<f64> {
        (self.samples > 0).then_some(self.offset_ns)
    }

    /// A board time [ns] on our CLOCK_MONOTONIC (`None` before the first answer, or if it
    /// would fall before our clock's zero).
    pub fn to_local(&self, board_ns: u64) -> Option<u64> {
        let local = board_ns as f64 + self.offset_ns()?;
        (local >= 0.0 && local.is_finite()).then_some(local as u64)
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::panic,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]

    use super::*;

    fn answer(sync: &mut TimeSync, sent: u64, board_at_middle: i64, rtt: u64) -> TimesyncEvent {
        sync.accept(
            &TIMESYNC_DATA {
                tc1: board_at_middle,
                ts1: sent as i64,
                target_system: 0,
                target_component: 0,
            },
            sent + rtt,
        )
    }

    /// Our clock runs `offset` ahead of the board's; answers every 100 ms with `rtt`.
    fn exchange(sync: &mut TimeSync, from: u64, n: u32, offset: i64, rtt: u64) {
        for i in 0..u64::from(n) {
            let sent = from + i * 100_000_000;
            let board = (sent + rtt / 2) as i64 - offset;
            answer(sync, sent, board, rtt);
        }
    }

    #[test]
    fn a_constant_offset_is_recovered_exactly_with_symmetric_legs() {
        let mut sync = TimeSync::new();
        assert_eq!(
            sync.to_local(5),
            None,
            "nothing to map with before an answer"
        );
        exchange(
            &mut sync,
            10_000_000_000,
            CONVERGENCE_SAMPLES,
            3_000_000_000,
            2_000_000,
        );
        assert!(sync.converged());
        assert!((sync.offset_ns().unwrap() - 3e9).abs() < 1.0);
        assert_eq!(sync.to_local(1_000), Some(3_000_001_000));
    }

    #[test]
    fn jittered_round_trips_average_out_and_slow_answers_are_not_used() {
        let mut sync = TimeSync::new();
        let mut seed = 0x9e37_79b9u32;
        for i in 0..400u64 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            // An asymmetric leg: the answer's way back takes up to 2 ms longer.
            let extra = u64::from(seed % 2_000_000);
            let sent = 1_000_000_000 + i * 100_000_000;
            let board = (sent + 500_000) as i64 - 7_000_000;
            answer(&mut sync, sent, board, 1_000_000 + extra);
        }
        // Half the mean asymmetry (0.5 ms) is what no two-way protocol can see.
        let error = (sync.offset_ns().unwrap() - 7e6).abs();
        assert!(error < 1.0e6, "{error}");
        let before = sync.offset_ns();
        assert_eq!(
            answer(&mut sync, 90_000_000_000, 5, MAX_RTT_NS + 1),
            TimesyncEvent::SlowAnswer(MAX_RTT_NS + 1)
        );
        assert_eq!(sync.offset_ns(), before);
        assert_eq!(sync.slow_answers, 1);
    }

    #[test]
    fn a_board_that_rebooted_resets_the_filter_after_ten_deviations() {
        let mut sync = TimeSync::new();
        exchange(&mut sync, 1_000_000_000, 60, 2_000_000_000, 1_000_000);
        let converged = sync.offset_ns().unwrap();
        // The board's clock restarts at 0: the offset jumps by seconds.
        for k in 0..MAX_HIGH_DEVIATIONS {
            let sent = 20_000_000_000 + u64::from(k) * 100_000_000;
            let event = answer(&mut sync, sent, i64::from(k + 1) * 100_000_000, 1_000_000);
            assert!(matches!(event, TimesyncEvent::Deviation(_)), "{event:?}");
            assert_eq!(sync.offset_ns(), Some(converged), "a deviation is not used");
        }
        let event = answer(&mut sync, 22_000_000_000, 1_000_000_000, 1_000_000);
        assert_eq!(event, TimesyncEvent::Reset);
        assert_eq!((sync.resets, sync.samples()), (1, 0));
        assert!(!sync.converged());
        exchange(
            &mut sync,
            23_000_000_000,
            CONVERGENCE_SAMPLES,
            21_000_000_000,
            1_000_000,
        );
        assert!((sync.offset_ns().unwrap() - 21e9).abs() < 1.0);
    }

    #[test]
    fn the_boards_request_is_answered_and_foreign_answers_are_ignored() {
        let mut sync = TimeSync::new();
        let request = TIMESYNC_DATA {
            tc1: 0,
            ts1: 42,
            target_system: 1,
            target_component: 1,
        };
        let TimesyncEvent::Answer(MavMessage::TIMESYNC(a)) = sync.accept(&request, 9_000) else {
            panic!("no answer");
        };
        assert_eq!((a.tc1, a.ts1), (9_000, 42));
        // From the future, negative, or zero: not an answer to us.
        for ts1 in [10_000, -5, 0] {
            let m = TIMESYNC_DATA {
                tc1: 7,
                ts1,
                target_system: 0,
                target_component: 0,
            };
            assert_eq!(sync.accept(&m, 9_000), TimesyncEvent::Foreign);
        }
        assert_eq!(sync.samples(), 0);
    }

    #[test]
    fn random_fields_never_panic_and_never_make_the_offset_non_finite() {
        let mut sync = TimeSync::new();
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for _ in 0..20_000 {
            let m = TIMESYNC_DATA {
                tc1: next() as i64,
                ts1: next() as i64,
                target_system: 0,
                target_component: 0,
            };
            let now = next();
            sync.accept(&m, now);
            assert!(sync.offset_ns().is_none_or(f64::is_finite));
            let _ = sync.to_local(next());
        }
    }
}
