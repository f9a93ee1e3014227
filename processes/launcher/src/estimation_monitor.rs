//! `fly --json`'s `estimation`: the estimator's output judged against the simulator's truth
//! while the stack flies, as `rtflight sim` judges the in-process reference — each estimate
//! against the truth of the step it was published at (the header's step), and each report
//! of the filter with the local position of its step.
//!
//! The launcher reads the topics like any tool, without holding the flight: a sample that
//! overflowed its queue before the supervision loop took it is not compared (the counts in
//! the JSON say how many were).

use iceoryx2::node::Node;
use rtflight_laws::estimation::accuracy::{AccuracyReport, EstimationAccuracy};
use rtflight_laws::estimation::{LocalPosition, status::EstimatorStatus};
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

    fn truth_at(&self, step: u64) -> Option<&GroundTruth> {
        match &self.recent_truth[step as usize % TRUTH_RING] {
            Some((s, t)) if *s == step => Some(t),
            _ => None,
        }
    }

    /// Takes every waiting sample: truth first (an estimate of step k follows the truth of k).
    pub fn drain(&mut self) {
        let ring = &mut self.recent_truth;
        take(&self.truth, |step, t| {
            ring[step as usize % TRUTH_RING] = Some((step, t));
        });
        let mut locals = Vec::new();
        take(&self.local, |step, l| locals.push((step, l)));
        for (step, l) in locals {
            if let Some(truth) = self.truth_at(step).copied() {
                self.accuracy.observe_position(&truth, &l, self.home);
            }
            self.recent_local[self.next_local % LOCAL_RING] = Some((step, l));
            self.next_local += 1;
        }
        let mut attitudes = Vec::new();
        take(&self.attitude, |step, a| attitudes.push((step, a)));
        for (step, a) in attitudes {
            if let Some(truth) = self.truth_at(step).copied() {
                self.accuracy.observe_attitude(&truth, &a);
            }
        }
        let mut reports: Vec<(u64, EstimatorStatus)> = Vec::new();
        take(&self.status, |step, s| reports.push((step, s)));
        for (step, s) in reports {
            let Some((_, local)) = self.recent_local.iter().flatten().find(|(k, _)| *k == step)
            else {
                continue;
            };
            let local = *local;
            if let Some(truth) = self.truth_at(step).copied() {
                self.accuracy.observe_status(&truth, &local, &s, self.home);
            }
        }
    }

    /// The figures so far.
    pub fn report(&self) -> AccuracyReport {
        self.accuracy.report()
    }
}
