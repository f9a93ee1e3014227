//! `rtflight compare --estimators`: both filters fly the same missions on the same seed with
//! the plant's honest sensors, in the in-process reference (bit-identical to a lockstep
//! `fly`), and every figure of `estimation` is set side by side: which filter is the more
//! accurate, by how much (the EKF's figure over the complementary pair's), and which is the
//! more consistent (NEES nearer its dimension, more samples in the χ² band).

use rtflight_config::{Config, MissionFile};
use rtflight_laws::estimation::EstimatorFilter;
use rtflight_laws::estimation::accuracy::{AccuracyReport, EstimationAccuracy};
use rtflight_laws::estimation::status::NEES_DIMENSION;
use rtflight_laws::sim::ReferenceSim;

/// One filter's flight of one mission.
struct Run {
    completed: bool,
    report: AccuracyReport,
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
const FIGURES: [(&str, Better, Figure); 10] = [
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

fn fly(
    config: &Config,
    mission: &MissionFile,
    filter: EstimatorFilter,
    duration_s: f64,
) -> Result<Run, String> {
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
    let home = (plant.home_lat, plant.home_lon, plant.home_alt);
    let mut sim =
        ReferenceSim::new(&params).map_err(|e| format!("{}: [mixer] {e}", flight.config.file))?;
    let max_steps = (duration_s * 1e9 / params.schedule.step_period_ns() as f64).ceil() as u64;
    let mut accuracy = EstimationAccuracy::default();
    let mut completed = false;
    while sim.next_step() < max_steps {
        let step = sim.next_step();
        let truth = sim.step();
        crate::sim::observe_estimation(&mut accuracy, &mut sim, step, &truth, home);
        if sim.status().is_some_and(|s| s.mission_completed) {
            completed = true;
            break;
        }
    }
    Ok(Run {
        completed,
        report: accuracy.report(),
    })
}

/// Flies `missions` with both filters; prints the table (or JSON). Exit 1 if a flight did
/// not complete.
pub fn run(
    config: &Config,
    missions: &[MissionFile],
    duration_s: f64,
    json: bool,
) -> Result<std::process::ExitCode, String> {
    let mut all_complete = true;
    let mut everywhere = true;
    let mut out = Vec::new();
    let mut text = String::new();
    for mission in missions {
        let complementary = fly(config, mission, EstimatorFilter::Complementary, duration_s)?;
        let ekf = fly(config, mission, EstimatorFilter::Ekf, duration_s)?;
        all_complete &= complementary.completed && ekf.completed;
        let mut better = serde_json::Map::new();
        let mut ratio = serde_json::Map::new();
        text.push_str(&format!(
            "{}\n  {:<24} {:>14} {:>10} {:>9}  better\n",
            mission.name, "figure", "complementary", "ekf", "ekf/comp"
        ));
        for (name, how, value) in FIGURES {
            let (c, e) = (value(&complementary.report), value(&ekf.report));
            let measured = c.is_finite() && e.is_finite();
            let wins = measured && ekf_better(how, e, c);
            everywhere &= wins || !measured;
            better.insert(
                name.into(),
                if measured {
                    wins.into()
                } else {
                    serde_json::Value::Null
                },
            );
            let r = e / c;
            ratio.insert(
                name.into(),
                if r.is_finite() {
                    r.into()
                } else {
                    serde_json::Value::Null
                },
            );
            let verdict = match (measured, wins) {
                (false, _) => "-",
                (true, true) => "ekf",
                (true, false) => "complementary",
            };
            text.push_str(&format!(
                "  {name:<24} {c:>14.4} {e:>10.4} {r:>9.2}  {verdict}\n"
            ));
        }
        out.push(serde_json::json!({
            "mission": mission.name,
            "completed": { "complementary": complementary.completed, "ekf": ekf.completed },
            "complementary": rtflight_launcher::summary::estimation_json("complementary", &complementary.report),
            "ekf": rtflight_launcher::summary::estimation_json("ekf", &ekf.report),
            "ekf_better": better,
            "ekf_over_complementary": ratio,
        }));
    }
    if json {
        println!(
            "{}",
            serde_json::json!({
                "config": config.file,
                "missions": out,
                "ekf_better_on_every_figure": everywhere,
            })
        );
    } else {
        print!("{text}");
        println!(
            "the EKF is {} on every figure of every mission",
            if everywhere {
                "better or equal"
            } else {
                "not better"
            }
        );
    }
    Ok(if all_complete {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}
