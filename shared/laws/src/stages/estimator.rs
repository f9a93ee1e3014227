//! The estimator stage: runs the estimator on every IMU sample and publishes angular velocity
//! every step, attitude and positions at their scheduled rates. Optionally — an explicit,
//! labelled debug mode — it republishes the simulator's ground truth instead.

use super::Stage;
use super::sample_interval::{DtWindow, SampleInterval};
use super::types::{GroundTruth, Sample};
use crate::estimation::status::EstimatorStatus;
use crate::estimation::{
    AngularVelocity, AttitudeEstimate, Estimator, EstimatorCounters, EstimatorInput,
    EstimatorParams, GlobalPosition, LocalPosition,
};
use crate::geo::MapProjection;
use crate::math::{Euler321, Quat, Vec3};
use crate::model::{BaroSample, GpsSample, ImuSet, MagSample};
use crate::schedule::{Schedule, Topic};
use serde::{Deserialize, Serialize};

/// Where the estimates come from.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum EstimateSource {
    /// Sensor fusion (the normal case).
    #[default]
    Sensors,
    /// DEBUG ONLY: copy the simulator's ground truth (origin at home). Never for flight.
    DebugGroundTruth {
        /// Home latitude [deg].
        home_lat: f64,
        /// Home longitude [deg].
        home_lon: f64,
        /// Home altitude [m AMSL].
        home_alt: f32,
    },
}

/// Estimator stage configuration.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EstimatorStageParams {
    /// Filter tuning.
    pub estimator: EstimatorParams,
    /// Estimates from sensors or (debug) ground truth.
    pub source: EstimateSource,
}

/// The sensor samples of one step (baro, mag, GPS only when published at this step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorInputs {
    /// The physics step.
    pub step: u64,
    /// IMU sample of this step.
    pub imu: Sample<ImuSet>,
    /// Barometer sample, if one is new.
    pub baro: Option<Sample<BaroSample>>,
    /// Magnetometer sample, if one is new.
    pub mag: Option<Sample<MagSample>>,
    /// GPS fix, if one is new.
    pub gps: Option<Sample<GpsSample>>,
    /// Ground truth (used only in [`EstimateSource::DebugGroundTruth`]).
    pub truth: Option<Sample<GroundTruth>>,
}

/// What the estimator publishes at one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorOutputs {
    /// Every step.
    pub angular_velocity: AngularVelocity,
    /// When the attitude topic is due.
    pub attitude: Option<AttitudeEstimate>,
    /// When the local position topic is due.
    pub local_position: Option<LocalPosition>,
    /// When the global position topic is due.
    pub global_position: Option<GlobalPosition>,
    /// Each sensor's health (`None`: healthy), in `FaultySensor::ALL` order.
    pub health: crate::estimation::sensor_health::HealthReport,
    /// The IMU vote, every step.
    pub imu_vote: crate::estimation::imu_voting::ImuVoteReport,
    /// The filter's report, beside each local position (none from the debug truth).
    pub status: Option<EstimatorStatus>,
}

/// Estimator stage state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EstimatorStage {
    schedule: Schedule,
    params: EstimatorStageParams,
    estimator: Estimator,
    /// `dt` of the filters, from the IMU samples' times.
    imu_interval: SampleInterval,
    /// Step of the last fused baro, mag and GPS sample.
    last_fused: [Option<u64>; 3],
    /// Step of the last published attitude, local and global position.
    last_published: [Option<u64>; 3],
}

fn newer<T: Copy>(sample: Option<Sample<T>>, last: &mut Option<u64>) -> Option<T> {
    let s = sample?;
    if last.is_some_and(|l| s.step <= l) {
        return None;
    }
    *last = Some(s.step);
    Some(s.value)
}

impl EstimatorStage {
    /// A stage following `schedule`.
    pub fn new(schedule: Schedule, params: EstimatorStageParams) -> Self {
        Self {
            schedule,
            params,
            estimator: Estimator::new(params.estimator),
            imu_interval: SampleInterval::new(DtWindow::imu(schedule.step_period_ns())),
            last_fused: [None; 3],
            last_published: [None; 3],
        }
    }

    /// Rejected-input counters.
    pub fn counters(&self) -> EstimatorCounters {
        self.estimator.counters()
    }
}

fn ground_truth_estimate(
    t: &GroundTruth,
    home_lat: f64,
    home_lon: f64,
    home_alt: f32,
) -> crate::estimation::EstimatorOutput {
    let f = |v: &crate::math::Vec3d| Vec3::new(v.x as f32, v.y as f32, v.z as f32);
    let q = Quat::new(
        t.attitude.w as f32,
        t.attitude.i as f32,
        t.attitude.j as f32,
        t.attitude.k as f32,
    );
    let position = f(&t.position);
    let projection = MapProjection::new(home_lat, home_lon);
    let (lat, lon) = projection.reproject(t.position.x, t.position.y);
    crate::estimation::EstimatorOutput {
        angular_velocity: AngularVelocity {
            xyz: f(&t.angular_velocity),
            xyz_derivative: Vec3::zeros(),
        },
        attitude: AttitudeEstimate { q },
        local_position: LocalPosition {
            position,
            velocity: f(&t.velocity),
            acceleration: f(&t.acceleration),
            heading: Euler321::from_quat(&q).yaw,
            xy_valid: true,
            z_valid: true,
            v_xy_valid: true,
            v_z_valid: true,
            ref_lat: home_lat,
            ref_lon: home_lon,
            ref_alt: home_alt,
            resets: Default::default(),
        },
        global_position: GlobalPosition {
            lat,
            lon,
            alt: home_alt - position.z,
            valid: true,
        },
        health: Default::default(),
        imu_vote: Default::default(),
    }
}

impl Stage for EstimatorStage {
    type Inputs = EstimatorInputs;
    type Outputs = EstimatorOutputs;

    /// One IMU step.
    fn step(&mut self, inputs: &EstimatorInputs) -> EstimatorOutputs {
        let step = inputs.step;
        let t = inputs.imu.timestamp_ns;
        let dt = self.imu_interval.next(t);
        // A sample is fused once: only those newer than the last fused one are passed on.
        let input = EstimatorInput {
            time_ns: t,
            imu: inputs.imu.value,
            baro: newer(inputs.baro, &mut self.last_fused[0]),
            mag: newer(inputs.mag, &mut self.last_fused[1]),
            gps: newer(inputs.gps, &mut self.last_fused[2]),
        };
        let debug_truth = matches!(
            (self.params.source, inputs.truth),
            (EstimateSource::DebugGroundTruth { .. }, Some(_))
        );
        let out = match (self.params.source, inputs.truth) {
            (
                EstimateSource::DebugGroundTruth {
                    home_lat,
                    home_lon,
                    home_alt,
                },
                Some(truth),
            ) => ground_truth_estimate(&truth.value, home_lat, home_lon, home_alt),
            _ => self.estimator.update(&input, dt),
        };
        // Decimate by sample time: publish when the step crosses into a new period of the
        // topic. With every step seen (lockstep, the reference) that is exactly the schedule's
        // multiples; when real time skips a step, the topic still goes out once per period.
        let mut due = |topic: Topic, slot: usize| {
            let p = self.schedule.topic_period(topic);
            let due = self.last_published[slot].is_none_or(|last| step / p > last / p);
            if due {
                self.last_published[slot] = Some(step);
            }
            due
        };
        let attitude = due(Topic::Attitude, 0).then_some(out.attitude);
        let local_position = due(Topic::LocalPosition, 1).then_some(out.local_position);
        let global_position = due(Topic::GlobalPosition, 2).then_some(out.global_position);
        EstimatorOutputs {
            angular_velocity: out.angular_velocity,
            attitude,
            local_position,
            global_position,
            health: out.health,
            imu_vote: out.imu_vote,
            status: (local_position.is_some() && !debug_truth).then(|| self.estimator.status()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::Rates;

    fn imu(step: u64) -> EstimatorInputs {
        let accel = Vec3::new(0.0, 0.0, -crate::math::ONE_G);
        EstimatorInputs {
            step,
            imu: Sample::new(
                step,
                step * 1_250_000,
                ImuSet::single(crate::model::ImuSample {
                    gyro: Vec3::zeros(),
                    accel,
                }),
            ),
            baro: None,
            mag: None,
            gps: None,
            truth: None,
        }
    }

    #[test]
    fn topics_go_out_once_per_period_even_when_a_step_is_skipped() {
        let schedule = Schedule::new(Rates::default()).unwrap();
        let mut stage = EstimatorStage::new(schedule, EstimatorStageParams::default());
        let mut local = Vec::new();
        // Every step up to 15, then 16 is lost (real time woke late), then 17…24.
        for k in (0..16).chain(17..25) {
            if stage.step(&imu(k)).local_position.is_some() {
                local.push(k);
            }
        }
        // Period 8: the exact multiples when seen, the first step after a lost one otherwise.
        assert_eq!(local, vec![0, 8, 17, 24]);
    }
}
