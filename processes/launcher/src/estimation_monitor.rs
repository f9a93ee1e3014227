//! `fly --json`'s `estimation`: the estimator's output judged against the simulator's truth
//! while the stack flies, as `rtflight sim` judges the in-process reference — each estimate
//! against the truth of the step it was published at (the header's step), and each report
//! of the filter with the local position of its step.
//!
//! The launcher reads the topics like any tool, without holding the flight: a sample that
//! overflowed its queue before the supervision loop took it is not compared (the counts in
//! the JSON say how many were).

use iceoryx2::node::Node;
use rtflight_laws::estimation::LocalPosition;
use rtflight_laws::estimation::accuracy::{AccuracyReport, EstimationAccuracy};
use rtflight_laws::stages::GroundTruth;
use rtflight_msg::{self as msg, IpcError, Sub, Wire};

/// Truth samples kept to pair estimates with (steps; an estimate is published within the
/// step of its truth, so a few suffice; as many as a topic's queue).
const TRUTH_RING: usize = msg::LOG_QUEUE;
/// Local positions kept to pair the filter's reports with.
const LOCAL_RING: usize = 8;

/// The comparison, fed from the stack's topics.
pub struct EstimationMonitor {
    truth: Sub<msg::GroundTruth>,
    local: Sub<msg::LocalPosition>,
    attitude: Sub<msg::Attitude>,
    status: Sub<msg::EstimatorStatus>,
    recent_truth: Vec<Option<(u64, GroundTruth)>>,
    /// The last local positions, the newest at `next_local - 1` (modulo the ring).
    recent_local: [Option<(u64, LocalPosition)>; LOCAL_RING],
    next_local: usize,
    accuracy: EstimationAccuracy,
    home: (f64, f64, f64),
}

fn queue<T: Wire>(node: &Node<msg::Ipc>, vehicle: &str) -> Result<Sub<T>, IpcError> {
    msg::queue_subscriber::<T>(node, vehicle, T::NAME, msg::LOG_QUEUE)
}

/// The truth of `step`, if it is still in the ring.
fn truth_at(ring: &[Option<(u64, GroundTruth)>], step: u64) -> Option<&GroundTruth> {
    match &ring[step as usize % TRUTH_RING] {
        Some((s, t)) if *s == step => Some(t),
        _ => None,
    }
}

/// Every decodable sample waiting on `sub`, with its step.
fn take<T: Wire>(sub: &Sub<T>, mut each: impl FnMut(u64, T::Value)) {
    while let Ok(Some(sample)) = sub.receive() {
        let payload: &T = &sample;
        if let Ok(value) = payload.decode() {
            each(payload.header().step, value);
        }
    }
}

impl EstimationMonitor {
    /// Subscribes to `vehicle`'s truth and estimates; `home` is the truth's origin.
    pub fn new(
        node: &Node<msg::Ipc>,
        vehicle: &str,
        home: (f64, f64, f64),
    ) -> Result<Self, IpcError> {
        Ok(Self {
            truth: queue(node, vehicle)?,
            local: queue(node, vehicle)?,
            attitude: queue(node, vehicle)?,
            status: queue(node, vehicle)?,
            recent_truth: vec![None; TRUTH_RING],
            recent_local: [None; LOCAL_RING],
            next_local: 0,
            accuracy: EstimationAccuracy::default(),
            home,
        })
    }

    /// Takes every waiting sample: truth first (an estimate of step k follows the truth of k).
    pub fn drain(&mut self) {
        let Self {
            truth,
            local,
            attitude,
            status,
            recent_truth,
            recent_local,
            next_local,
            accuracy,
            home,
        } = self;
        let home = *home;
        take(truth, |step, t| {
            recent_truth[step as usize % TRUTH_RING] = Some((step, t));
        });
        take(local, |step, l| {
            if let Some(truth) = truth_at(recent_truth, step) {
                accuracy.observe_position(truth, &l, home);
            }
            recent_local[*next_local % LOCAL_RING] = Some((step, l));
            *next_local += 1;
        });
        take(attitude, |step, a| {
            if let Some(truth) = truth_at(recent_truth, step) {
                accuracy.observe_attitude(truth, &a);
            }
        });
        take(status, |step, s| {
            let local = recent_local.iter().flatten().find(|(k, _)| *k == step);
            if let (Some((_, local)), Some(truth)) = (local, truth_at(recent_truth, step)) {
                accuracy.observe_status(truth, local, &s, home);
            }
        });
    }

    /// The figures so far.
    pub fn report(&self) -> AccuracyReport {
        self.accuracy.report()
    }
}
