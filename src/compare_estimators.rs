//! `rtflight compare --estimators`: both filters fly the same missions on the same seed with
//! the plant's honest sensors, in the in-process reference (bit-identical to a lockstep
//! `fly`), and every figure of `estimation` is set side by side: which filter is the more
//! accurate, by how much (the EKF's figure over the complementary pair's), and which is the
//! more consistent (NEES nearer its dimension, more samples in the χ² band).

use rtflight_config::{Config, MissionFile};
use rtflight_laws::estimation::EstimatorFilter;
use rtflight_laws::estimation::accuracy::{AccuracyReport, EstimationAccuracy, position_error};
use rtflight_laws::estimation::status::EstimatorStatus;
use rtflight_laws::estimation::status::NEES_DIMENSION;
use rtflight_laws::estimation::{AttitudeEstimate, LocalPosition};
use rtflight_laws::math::Vec3d;
use rtflight_laws::sim::ReferenceSim;
use rtflight_laws::stages::estimator::{EstimatorInputs, EstimatorStage};
use rtflight_laws::stages::{GroundTruth, Sample, Stage};

/// One filter's flights of one mission (pooled over seeds).
struct Run {
    completed: bool,
    accuracy: EstimationAccuracy,
}

/// How a figure is judged.
#[derive(Clone, Copy)]
enum Better {
    /// The smaller is the better.
    Lower,
    /// The nearer the NEES dimension, the better.
    NearDimension,
    /// The larger is the better (share in the band).
    Higher,
}

/// A figure of a report.
type Figure = fn(&AccuracyReport) -> f64;

/// The figures compared: name in `estimation`, how judged, its value.
const FIGURES: [(&str, Better, Figure); 11] = [
    ("position_rmse_m", Better::Lower, |a| a.position_rmse_m),
    ("vertical_rmse_m", Better::Lower, |a| a.vertical_rmse_m),
    ("velocity_rmse_mps", Better::Lower, |a| a.velocity_rmse_mps),
    ("attitude_rmse_deg", Better::Lower, |a| a.attitude_rmse_deg),
    ("yaw_rmse_deg", Better::Lower, |a| a.yaw_rmse_deg),
    ("max_position_error_m", Better::Lower, |a| {
        a.max_position_error_m
    }),
    ("gyro_bias_rmse_radps", Better::Lower, |a| {
        a.gyro_bias_rmse_radps
    }),
    ("accel_bias_rmse_mps2", Better::Lower, |a| {
        a.accel_bias_rmse_mps2
    }),
    ("nees_mean", Better::NearDimension, |a| a.nees_mean),
    ("nees_in_band_fraction", Better::Higher, |a| {
        a.nees_in_band_fraction
    }),
    ("nees_above_band_fraction", Better::Lower, |a| {
        a.nees_above_band_fraction
    }),
];

/// Whether `ekf` is better than `complementary` on a figure judged by `how` (ties count as
/// not worse: `true`).
fn ekf_better(how: Better, ekf: f64, complementary: f64) -> bool {
    let dimension = NEES_DIMENSION as f64;
    match how {
        Better::Lower => ekf <= complementary,
        Better::Higher => ekf >= complementary,
        Better::NearDimension => (ekf - dimension).abs() <= (complementary - dimension).abs(),
    }
}

/// Both filters' accuracy over the same samples of one flight: `flown` in the loop, the other
/// alongside on the very same sensor samples (PX4 runs several EKF instances side by side the
/// same way), each judged only where both claim a valid estimate.
#[derive(Default)]
struct Paired {
    flown: EstimationAccuracy,
    alongside: EstimationAccuracy,
}

impl Paired {
    fn merge(&mut self, other: &Self) {
        self.flown.merge(&other.flown);
        self.alongside.merge(&other.alongside);
    }
}

impl Default for Run {
    fn default() -> Self {
        Self {
            completed: true,
            accuracy: EstimationAccuracy::default(),
        }
    }
}

impl Run {
    /// Pools `other`'s flight into these: complete only if every one was.
    fn merge(&mut self, other: &Self) {
        self.completed &= other.completed;
        self.accuracy.merge(&other.accuracy);
    }
}

/// `mission` flown with `flown` in the loop, the other filter run alongside on the same
/// sensor samples: the flight's own figures (every valid estimate of the flown filter) and the
/// paired ones.
fn fly(
    config: &Config,
    mission: &MissionFile,
    flown: EstimatorFilter,
    duration_s: f64,
) -> Result<(Run, Paired), String> {
    let stack = |filter: EstimatorFilter| -> Result<_, String> {
        let mut config = config.clone();
        config.estimator.filter = filter;
        let flight = rtflight_config::Flight::new(
            config,
            mission.clone(),
            &rtflight_config::Overrides::default(),
        )
        .map_err(|e| e.to_string())?;
        let params = flight.stack_params().map_err(|e| e.to_string())?;
        let plant = &flight.config.plant;
        Ok((params, (plant.home_lat, plant.home_lon, plant.home_alt)))
    };
    let (params, home) = stack(flown)?;
    let (other, _) = stack(other_filter(flown))?;
    let mut sim =
        ReferenceSim::new(&params).map_err(|e| format!("{}: [mixer] {e}", config.file))?;
    let mut alongside = EstimatorStage::new(other.schedule, other.estimator);
    let max_steps = (duration_s * 1e9 / params.schedule.step_period_ns() as f64).ceil() as u64;
    let mut accuracy = EstimationAccuracy::default();
    let mut paired = Paired {
        flown: EstimationAccuracy::default(),
        alongside: EstimationAccuracy::default(),
    };
    let mut completed = false;
    while sim.next_step() < max_steps {
        let step = sim.next_step();
        let truth = sim.step();
        crate::sim::observe_estimation(&mut accuracy, &mut sim, step, &truth, home);
        let store = sim.store();
        let Some(imu) = store.imu else { continue };
        let out = alongside.step(&EstimatorInputs {
            step,
            imu,
            baro: store.baro,
            mag: store.mag,
            gps: store.gps,
            truth: None,
        });
        let biases = sim.stages_mut().plant.sensors().biases();
        let store = sim.store();
        let own = Estimates {
            local: at_step(step, store.local_position),
            attitude: at_step(step, store.attitude),
            status: at_step(step, store.estimator_status),
        };
        let theirs = Estimates {
            local: out.local_position,
            attitude: out.attitude,
            status: out.status,
        };
        observe_pair(&mut paired, &own, &theirs, &truth, home, biases);
        if sim.status().is_some_and(|s| s.mission_completed) {
            completed = true;
            break;
        }
    }
    Ok((
        Run {
            completed,
            accuracy,
        },
        paired,
    ))
}

/// A sample's value if it was published at `step`.
fn at_step<T: Copy>(step: u64, sample: Option<Sample<T>>) -> Option<T> {
    sample.filter(|s| s.step == step).map(|s| s.value)
}

fn other_filter(filter: EstimatorFilter) -> EstimatorFilter {
    match filter {
        EstimatorFilter::Complementary => EstimatorFilter::Ekf,
        EstimatorFilter::Ekf => EstimatorFilter::Complementary,
    }
}

/// What one filter published at a step.
struct Estimates {
    local: Option<LocalPosition>,
    attitude: Option<AttitudeEstimate>,
    status: Option<EstimatorStatus>,
}

/// Judges both filters' estimates of one step, each figure only when both have it.
fn observe_pair(
    paired: &mut Paired,
    own: &Estimates,
    theirs: &Estimates,
    truth: &GroundTruth,
    home: (f64, f64, f64),
    (gyro, accel): (Vec3d, Vec3d),
) {
    let valid = |l: &Option<LocalPosition>| l.filter(|l| position_error(truth, l, home).is_some());
    let pairs = [(&mut paired.flown, own), (&mut paired.alongside, theirs)];
    let both_positions = valid(&own.local).is_some() && valid(&theirs.local).is_some();
    let both_attitudes = own.attitude.is_some() && theirs.attitude.is_some();
    let both_status = both_positions && own.status.is_some() && theirs.status.is_some();
    for (accuracy, e) in pairs {
        if let (true, Some(l)) = (both_positions, &e.local) {
            accuracy.observe_position(truth, l, home);
        }
        if let (true, Some(a)) = (both_attitudes, &e.attitude) {
            accuracy.observe_attitude(truth, a);
        }
        if let (true, Some(l), Some(s)) = (both_status, &e.local, &e.status) {
            accuracy.observe_status(truth, l, s, home);
            accuracy.observe_biases(s, &gyro, &accel);
        }
    }
}

/// Every figure of `complementary` and `ekf` side by side: the JSON (`complementary`, `ekf`,
/// `ekf_better`, `ekf_over_complementary`), the table's rows, and whether the EKF is better
/// or equal on every figure measured.
fn side_by_side(
    complementary: &AccuracyReport,
    ekf: &AccuracyReport,
) -> (serde_json::Map<String, serde_json::Value>, String, bool) {
    let mut everywhere = true;
    let mut better = serde_json::Map::new();
    let mut ratio = serde_json::Map::new();
    let mut text = format!(
        "  {:<24} {:>14} {:>10} {:>9}  better\n",
        "figure", "complementary", "ekf", "ekf/comp"
    );
    for (name, how, value) in FIGURES {
        let (c, e) = (value(complementary), value(ekf));
        let measured = c.is_finite() && e.is_finite();
        let wins = measured && ekf_better(how, e, c);
        everywhere &= wins || !measured;
        let null_unless = |ok: bool, v: serde_json::Value| {
            if ok { v } else { serde_json::Value::Null }
        };
        better.insert(name.into(), null_unless(measured, wins.into()));
        let r = e / c;
        ratio.insert(name.into(), null_unless(r.is_finite(), r.into()));
        let verdict = match (measured, wins) {
            (false, _) => "-",
            (true, true) => "ekf",
            (true, false) => "complementary",
        };
        text.push_str(&format!(
            "  {name:<24} {c:>14.4} {e:>10.4} {r:>9.2}  {verdict}\n"
        ));
    }
    let mut json = serde_json::Map::new();
    json.insert(
        "complementary".into(),
        rtflight_launcher::summary::estimation_json("complementary", complementary),
    );
    json.insert(
        "ekf".into(),
        rtflight_launcher::summary::estimation_json("ekf", ekf),
    );
    json.insert("ekf_better".into(), better.into());
    json.insert("ekf_over_complementary".into(), ratio.into());
    (json, text, everywhere)
}

/// Flies `missions` twice, once with each filter in the loop and the other alongside; prints
/// the tables (or JSON). The verdict is the like-for-like one: the same samples of the same
/// flights. Exit 1 if a flight did not complete.
pub fn run(
    config: &Config,
    missions: &[MissionFile],
    duration_s: f64,
    seeds: u32,
    json: bool,
) -> Result<std::process::ExitCode, String> {
    let mut all_complete = true;
    let mut same_samples_everywhere = true;
    let mut own_flights_everywhere = true;
    let mut out = Vec::new();
    let mut text = String::new();
    for mission in missions {
        let mut complementary = Run::default();
        let mut ekf = Run::default();
        let mut by_complementary = Paired::default();
        let mut by_ekf = Paired::default();
        for k in 0..u64::from(seeds) {
            let mut config = config.clone();
            config.plant.seed = config.plant.seed.wrapping_add(k);
            let (c, c_paired) = fly(&config, mission, EstimatorFilter::Complementary, duration_s)?;
            let (e, e_paired) = fly(&config, mission, EstimatorFilter::Ekf, duration_s)?;
            all_complete &= c.completed && e.completed;
            complementary.merge(&c);
            ekf.merge(&e);
            by_complementary.merge(&c_paired);
            by_ekf.merge(&e_paired);
        }
        let (mut entry, table, wins) =
            side_by_side(&complementary.accuracy.report(), &ekf.accuracy.report());
        own_flights_everywhere &= wins;
        let mut same_samples = serde_json::Map::new();
        let mut tables = String::new();
        for (key, title, comp, ekf) in [
            (
                "flown_by_complementary",
                "flown by the complementary pair, the EKF alongside",
                &by_complementary.flown,
                &by_complementary.alongside,
            ),
            (
                "flown_by_ekf",
                "flown by the EKF, the complementary pair alongside",
                &by_ekf.alongside,
                &by_ekf.flown,
            ),
        ] {
            let (json, table, wins) = side_by_side(&comp.report(), &ekf.report());
            same_samples_everywhere &= wins;
            same_samples.insert(key.into(), json.into());
            tables.push_str(&format!(
                "{} {title}, on the same samples\n{table}",
                mission.name
            ));
        }
        text.push_str(&tables);
        text.push_str(&format!(
            "{} each filter in its own flight (not like for like: the EKF's position counts only once it fuses GPS)\n{table}",
            mission.name
        ));
        entry.insert("mission".into(), mission.name.clone().into());
        entry.insert(
            "completed".into(),
            serde_json::json!({ "complementary": complementary.completed, "ekf": ekf.completed }),
        );
        entry.insert(
            "seeds".into(),
            serde_json::json!({ "first": config.plant.seed, "count": seeds }),
        );
        entry.insert("same_samples".into(), same_samples.into());
        out.push(serde_json::Value::Object(entry));
    }
    if json {
        println!(
            "{}",
            serde_json::json!({
                "config": config.file,
                "missions": out,
                "ekf_better_on_every_figure": same_samples_everywhere,
                "ekf_better_in_own_flights": own_flights_everywhere,
            })
        );
    } else {
        print!("{text}");
        let verdict = |wins: bool| {
            if wins {
                "better or equal"
            } else {
                "not better"
            }
        };
        println!(
            "on the same samples the EKF is {} on every figure of every mission; in their own flights {}",
            verdict(same_samples_everywhere),
            verdict(own_flights_everywhere)
        );
    }
    Ok(if all_complete {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}
