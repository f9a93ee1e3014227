//! Sensor faults in `rtflight chaos` (`--sensor-faults N`): a seeded plan of sensor failures
//! the plant injects (`[[faults.sensor]]`, the laws' `sensor_faults`), and each fault
//! measured: how soon the estimator declared the sensor unhealthy, how far the estimate
//! strayed from the truth, how far the vehicle strayed from the fault-free flight, and how the
//! flight went on. In lockstep the same seed gives the same bytes.

use crate::error::{ChaosError, LaunchError, OutputError};
use crate::supervisor::EventRecord;
use rtflight_config::faults::SensorFaultSpec;
use rtflight_laws::estimation::accuracy::position_error;
use rtflight_laws::math::Vec3d;
use rtflight_laws::model::Rng;
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::schedule::Role;
use rtflight_laws::sim::{ReferenceSim, StackParams};
use rtflight_msg::FailsafeKind;
use std::path::{Path, PathBuf};

/// What `--sensor-faults` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorChaos {
    /// Faults to inject.
    pub count: usize,
    /// Sensors to fail (round robin with the failures, in a seeded order).
    pub sensors: Vec<FaultySensor>,
    /// Failure types to use (`ok` is none).
    pub failures: Vec<Failure>,
    /// How long each lasts [s].
    pub duration_s: f64,
}

impl Default for SensorChaos {
    fn default() -> Self {
        Self {
            count: 0,
            sensors: FaultySensor::ALL.to_vec(),
            failures: Failure::ALL
                .into_iter()
                .filter(|f| *f != Failure::Ok)
                .collect(),
            duration_s: 5.0,
        }
    }
}

/// After a fault ends, its effects are measured this much longer [s].
pub const AFTER_FAULT_S: f64 = 2.0;
/// A fault the estimator flags later than this after its end was not detected [s].
const DETECTION_GRACE_S: f64 = 1.0;
/// Tilt beyond which the vehicle counts as crashed [deg] (the process chaos's).
const CRASH_TILT_DEG: f64 = 60.0;

rtflight_laws::named_enum! {
    /// How a flight went on after a sensor fault.
    #[derive(Debug)]
    pub enum Outcome: "outcome" {
        /// The mission went on.
        FlewOn => "flew_on",
        /// The commander's failsafe landed the vehicle.
        FailsafeLanded => "failsafe_landed",
        /// Tilt past 60°, or a touchdown too fast.
        Crash => "crash",
        /// The vehicle was on the ground when the fault began (after a landing or a crash):
        /// nothing to judge.
        NotFlying => "not_flying",
    }
}

/// One sensor fault, measured.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFaultRecord {
    /// What failed and how.
    pub spec: SensorFaultSpec,
    /// Fault → the estimator's "<sensor> unhealthy" [ms] (`None`: never flagged).
    pub detected_after_ms: Option<f64>,
    /// The largest error of a valid position estimate against the truth, from the fault to
    /// [`AFTER_FAULT_S`] after it [m] (from the in-process reference flying the same plan).
    pub max_estimate_error_m: Option<f64>,
    /// The largest distance of the vehicle from the fault-free flight over the same window [m].
    pub max_deviation_m: Option<f64>,
    /// How the flight went on.
    pub outcome: Outcome,
}

impl SensorFaultRecord {
    /// The JSON object of `rtflight chaos --json`'s `sensor_faults`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "sensor": self.spec.sensor.name(),
            "instance": self.spec.instance,
            "failure": self.spec.failure.name(),
            "sim_time_s": self.spec.start_s,
            "duration_s": self.spec.duration_s,
            "detected_after_ms": self.detected_after_ms,
            "max_estimate_error_m": self.max_estimate_error_m,
            "max_deviation_m": self.max_deviation_m,
            "outcome": self.outcome.name(),
        })
    }
}

/// The plan: `spec.count` faults at `times`, each (sensor, failure) pair in turn, in a
/// seeded order; on a vehicle with `imus` IMUs (more than one) each gyro or accelerometer
/// fault takes one instance, the instances in turn (a single-sensor fault: the goal is that
/// none crashes).
pub fn plan(spec: &SensorChaos, times: &[f64], imus: u8, rng: &mut Rng) -> Vec<SensorFaultSpec> {
    let mut pairs: Vec<(FaultySensor, Failure)> = spec
        .sensors
        .iter()
        .flat_map(|s| {
            spec.failures
                .iter()
                .filter(|f| **f != Failure::Ok)
                .map(move |f| (*s, *f))
        })
        .collect();
    for i in (1..pairs.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        pairs.swap(i, j);
    }
    if pairs.is_empty() {
        return Vec::new();
    }
    let mut imu_faults = [0u8; 2];
    times
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let (sensor, failure) = pairs[i % pairs.len()];
            let instance = match sensor {
                FaultySensor::Gyro | FaultySensor::Accel if imus > 1 => {
                    let n = &mut imu_faults[sensor as usize];
                    *n = n.wrapping_add(1);
                    1 + (*n - 1) % imus
                }
                _ => 0,
            };
            SensorFaultSpec {
                sensor,
                instance,
                failure,
                start_s: (t * 1000.0).round() / 1000.0,
                duration_s: spec.duration_s,
            }
        })
        .collect()
}

/// Refuses a request that names nothing to fail.
pub fn check(spec: &SensorChaos) -> Result<(), ChaosError> {
    let failures = spec.failures.iter().filter(|f| **f != Failure::Ok).count();
    if spec.count > 0 && (spec.sensors.is_empty() || failures == 0) {
        return Err(ChaosError::NoSensorFaults);
    }
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(ChaosError::BadSensorFaultDuration(spec.duration_s));
    }
    Ok(())
}

/// Writes `text` (the flight's configuration with the plan) where the stack reads it.
pub fn write_config(text: &str) -> Result<PathBuf, ChaosError> {
    let path = std::env::temp_dir().join(format!(
        "rtflight-chaos-sensors-{}.toml",
        std::process::id()
    ));
    std::fs::write(&path, text)
        .map_err(OutputError::io(&path))
        .map_err(ChaosError::Output)?;
    Ok(path)
}

/// The error of the valid position estimate against the truth at every step of the
/// in-process reference flying `params` (the plan included), `None` where it is not valid.
pub fn estimate_errors(
    params: &StackParams,
    home: (f64, f64, f64),
    max_steps: u64,
) -> Result<Vec<Option<f64>>, LaunchError> {
    let mut sim = ReferenceSim::new(params).map_err(LaunchError::Geometry)?;
    let mut errors = Vec::new();
    let mut last = None;
    while (errors.len() as u64) < max_steps {
        let step = sim.next_step();
        let truth = sim.step();
        if let Some(l) = sim.store().local_position.filter(|l| l.step == step) {
            last = position_error(&truth, &l.value, home)
                .map(|e| e.iter().map(|x| x * x).sum::<f64>().sqrt());
        }
        errors.push(last);
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    Ok(errors)
}

/// What the run left to measure a fault against.
pub struct Evidence<'a> {
    /// Every failsafe transition of the flight.
    pub events: &'a [EventRecord],
    /// The flight's truth, one row per step: time [s], position, vertical speed, tilt [deg].
    pub rows: &'a [(f64, Vec3d, f64, f64)],
    /// The fault-free flight's positions, one per step (lockstep), or empty (real time).
    pub fault_free: &'a [Vec3d],
    /// The reference's estimate errors, one per step.
    pub estimate_errors: &'a [Option<f64>],
    /// Physics steps per second.
    pub hz: f64,
    /// The landing speed (MPC_LAND_SPEED) [m/s].
    pub land_speed: f64,
}

/// Measures each fault of `plan` (sorted by start) from `evidence`.
pub fn measure(plan: &[SensorFaultSpec], evidence: &Evidence) -> Vec<SensorFaultRecord> {
    plan.iter()
        .enumerate()
        .map(|(n, spec)| {
            // The plant starts a fault at the physics step nearest its time.
            let from = (spec.start_s * evidence.hz).round() / evidence.hz;
            let mut to = from + spec.duration_s + AFTER_FAULT_S;
            let next = plan.get(n + 1).map(|f| f.start_s);
            if let Some(next) = next {
                to = to.min(next);
            }
            let detected_after_ms = detected(spec, from, evidence.events).map(|t| (t - from) * 1e3);
            let steps = |a: f64, b: f64| {
                ((a * evidence.hz).round() as usize)..((b * evidence.hz).round() as usize)
            };
            let max_of = |values: &mut dyn Iterator<Item = f64>| {
                values.fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            };
            let max_estimate_error_m = max_of(
                &mut steps(from, to)
                    .filter_map(|i| evidence.estimate_errors.get(i).copied().flatten()),
            );
            let max_deviation_m = max_of(&mut steps(from, to).filter_map(|i| {
                let row = evidence.rows.get(i)?;
                let p = evidence.fault_free.get(i)?;
                Some((row.1 - p).norm())
            }));
            let until = next.unwrap_or(f64::INFINITY);
            SensorFaultRecord {
                spec: *spec,
                detected_after_ms,
                max_estimate_error_m,
                max_deviation_m,
                outcome: outcome(from, until, evidence),
            }
        })
        .collect()
}

/// When the estimator first flagged the fault's sensor unhealthy (or, of several IMUs, failed
/// one over), from its start (`from`, on the physics step) to a second after its end [s].
fn detected(spec: &SensorFaultSpec, from: f64, events: &[EventRecord]) -> Option<f64> {
    let unhealthy = FailsafeKind::sensor_unhealthy(spec.sensor);
    let failover = FailsafeKind::sensor_failover(spec.sensor);
    let to = from + spec.duration_s + DETECTION_GRACE_S;
    events
        .iter()
        .filter(|e| {
            e.role == Role::Estimator
                && (e.kind == unhealthy || Some(e.kind) == failover)
                && e.engaged
        })
        .map(|e| e.time_ns as f64 * 1e-9)
        .find(|t| *t >= from - 1e-9 && *t <= to)
}

/// A crash (tilt past 60°, a touchdown faster than 2.5 landing speeds) between `from` and
/// `until`, else a failsafe landing begun in that time, else the flight went on.
fn outcome(from: f64, until: f64, evidence: &Evidence) -> Outcome {
    let at_start = evidence.rows.iter().find(|r| r.0 >= from);
    if at_start.is_none_or(|r| -r.1.z < 0.5) {
        return Outcome::NotFlying;
    }
    let window = || {
        evidence
            .rows
            .iter()
            .filter(move |r| r.0 >= from && r.0 < until)
    };
    let mut airborne = false;
    for r in window() {
        let height = -r.1.z;
        if r.3 > CRASH_TILT_DEG {
            return Outcome::Crash;
        }
        if height > 0.5 {
            airborne = true;
        } else if airborne && height < 0.05 {
            airborne = false;
            if r.2 > 2.5 * evidence.land_speed.max(0.5) {
                return Outcome::Crash;
            }
        }
    }
    let failsafe = evidence.events.iter().any(|e| {
        let t = e.time_ns as f64 * 1e-9;
        e.role == Role::Commander
            && e.kind == FailsafeKind::FailsafeMode
            && e.engaged
            && t >= from
            && t < until
    });
    if failsafe {
        Outcome::FailsafeLanded
    } else {
        Outcome::FlewOn
    }
}

/// Counts and percentiles over every sensor fault: how many were detected, their detection
/// time, the worst estimate error and deviation, and the outcomes.
pub fn summary(records: &[SensorFaultRecord]) -> serde_json::Value {
    let detected: Vec<f64> = records.iter().filter_map(|r| r.detected_after_ms).collect();
    let max = |v: &mut dyn Iterator<Item = f64>| {
        v.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
    };
    let count = |o: Outcome| records.iter().filter(|r| r.outcome == o).count();
    serde_json::json!({
        "count": records.len(),
        "detected": detected.len(),
        "detected_after_ms_max": max(&mut detected.iter().copied()),
        "max_estimate_error_m": max(&mut records.iter().filter_map(|r| r.max_estimate_error_m)),
        "max_deviation_m": max(&mut records.iter().filter_map(|r| r.max_deviation_m)),
        "flew_on": count(Outcome::FlewOn),
        "failsafe_landed": count(Outcome::FailsafeLanded),
        "crash": count(Outcome::Crash),
        "not_flying": count(Outcome::NotFlying),
    })
}

/// The human table of the sensor faults.
pub fn print(records: &[SensorFaultRecord]) {
    if records.is_empty() {
        return;
    }
    println!(
        "{:>8} {:<7} {:<13} {:>14} {:>18} {:>14} outcome",
        "at [s]", "sensor", "failure", "detected [ms]", "estimate err [m]", "deviation [m]"
    );
    let opt = |v: Option<f64>, digits: usize| v.map_or("-".to_owned(), |x| format!("{x:.digits$}"));
    for r in records {
        println!(
            "{:>8.2} {:<7} {:<13} {:>14} {:>18} {:>14} {}",
            r.spec.start_s,
            r.spec.sensor.name(),
            r.spec.failure.name(),
            opt(r.detected_after_ms, 0),
            opt(r.max_estimate_error_m, 2),
            opt(r.max_deviation_m, 2),
            r.outcome.name()
        );
    }
}

/// Removes the plan's configuration file.
pub fn remove_config(path: &Path) {
    let _ = std::fs::remove_file(path);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_takes_every_pair_in_turn_in_a_seeded_order() {
        let spec = SensorChaos {
            count: 35,
            ..SensorChaos::default()
        };
        let times: Vec<f64> = (0..35).map(|i| 10.0 + f64::from(i) * 8.0).collect();
        let a = plan(&spec, &times, 1, &mut Rng::new(3));
        assert_eq!(a, plan(&spec, &times, 1, &mut Rng::new(3)));
        assert_ne!(a, plan(&spec, &times, 1, &mut Rng::new(4)));
        assert!(
            a.iter().all(|f| f.instance == 0),
            "one IMU: the instance is all"
        );
        // Three IMUs: the same pairs, each IMU fault on one instance, the instances in turn.
        let three = plan(&spec, &times, 3, &mut Rng::new(3));
        for (one, each) in a.iter().zip(&three) {
            assert_eq!((one.sensor, one.failure), (each.sensor, each.failure));
        }
        let gyro: Vec<u8> = three
            .iter()
            .filter(|f| f.sensor == FaultySensor::Gyro)
            .map(|f| f.instance)
            .collect();
        assert_eq!(gyro, [1, 2, 3, 1, 2, 3, 1]);
        assert!(
            three
                .iter()
                .filter(|f| !matches!(f.sensor, FaultySensor::Gyro | FaultySensor::Accel))
                .all(|f| f.instance == 0)
        );
        let mut pairs: Vec<(FaultySensor, u8)> =
            a.iter().map(|f| (f.sensor, f.failure as u8)).collect();
        pairs.sort();
        pairs.dedup();
        assert_eq!(pairs.len(), 35, "5 sensors × 7 failures, each once");
        assert!(
            a.iter()
                .all(|f| f.failure != Failure::Ok && (f.duration_s - 5.0).abs() < 1e-12)
        );
    }

    #[test]
    fn a_request_with_nothing_to_fail_is_refused() {
        let none = SensorChaos {
            count: 3,
            sensors: Vec::new(),
            ..SensorChaos::default()
        };
        assert!(matches!(check(&none), Err(ChaosError::NoSensorFaults)));
        let only_ok = SensorChaos {
            count: 3,
            failures: vec![Failure::Ok],
            ..SensorChaos::default()
        };
        assert!(matches!(check(&only_ok), Err(ChaosError::NoSensorFaults)));
        let forever = SensorChaos {
            duration_s: 0.0,
            ..SensorChaos::default()
        };
        assert!(check(&forever).is_err());
        assert!(check(&SensorChaos::default()).is_ok());
    }

    fn event(role: Role, kind: FailsafeKind, t: f64) -> EventRecord {
        EventRecord {
            role,
            kind,
            topic: None,
            engaged: true,
            time_ns: (t * 1e9) as u64,
            wall_ns: 0,
        }
    }

    #[test]
    fn a_fault_is_measured_from_the_events_and_the_truth() {
        let spec = SensorFaultSpec {
            sensor: FaultySensor::Gps,
            instance: 0,
            failure: Failure::Off,
            start_s: 1.0,
            duration_s: 1.0,
        };
        let hz = 10.0;
        let rows: Vec<(f64, Vec3d, f64, f64)> = (0..50)
            .map(|i| {
                let t = f64::from(i) / hz;
                (t, Vec3d::new(t, 0.0, -10.0), 0.0, 5.0)
            })
            .collect();
        let fault_free: Vec<Vec3d> = rows
            .iter()
            .map(|r| Vec3d::new(r.0 * 0.9, 0.0, -10.0))
            .collect();
        let errors: Vec<Option<f64>> = (0..50).map(|i| Some(f64::from(i) * 0.01)).collect();
        let events = [
            event(Role::Estimator, FailsafeKind::GpsUnhealthy, 1.5),
            event(Role::Commander, FailsafeKind::FailsafeMode, 2.5),
        ];
        let evidence = Evidence {
            events: &events,
            rows: &rows,
            fault_free: &fault_free,
            estimate_errors: &errors,
            hz,
            land_speed: 0.7,
        };
        let r = &measure(&[spec], &evidence)[0];
        assert!((r.detected_after_ms.unwrap() - 500.0).abs() < 1e-6);
        // The window: 1.0 s to 4.0 s (the end plus two seconds), steps 10 to 39.
        assert!((r.max_estimate_error_m.unwrap() - 0.39).abs() < 1e-9);
        assert!((r.max_deviation_m.unwrap() - 0.39).abs() < 1e-9);
        assert_eq!(r.outcome, Outcome::FailsafeLanded);
        // The magnetometer was never flagged; a tilt past 60° is a crash.
        let mag = SensorFaultSpec {
            sensor: FaultySensor::Mag,
            ..spec
        };
        let mut tilted = rows.clone();
        tilted[20].3 = 75.0;
        let evidence = Evidence {
            rows: &tilted,
            ..evidence
        };
        let r = &measure(&[mag], &evidence)[0];
        assert_eq!(r.detected_after_ms, None);
        assert_eq!(r.outcome, Outcome::Crash);
        // A fault that begins on the ground is not judged.
        let grounded: Vec<(f64, Vec3d, f64, f64)> = rows
            .iter()
            .map(|r| (r.0, Vec3d::zeros(), 0.0, 0.0))
            .collect();
        let evidence = Evidence {
            rows: &grounded,
            ..evidence
        };
        assert_eq!(measure(&[mag], &evidence)[0].outcome, Outcome::NotFlying);
    }
}
