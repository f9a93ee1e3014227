//! What a flight reports, whichever way it was flown: `rtflight sim` prints this object, and
//! `rtflight fly` prints it plus the per-process figures.

/// The outcome of a mission.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightSummary {
    /// Mission name.
    pub mission: String,
    /// Mission items.
    pub waypoints_total: u32,
    /// Items completed.
    pub waypoints_reached: u32,
    /// Mission complete (landed and disarmed if it ends with a landing).
    pub completed: bool,
    /// On the ground and disarmed at the end.
    pub landed: bool,
    /// Distance from the final position to the mission's final target [m].
    pub final_position_error_m: f64,
    /// Largest tilt [deg].
    pub max_tilt_deg: f64,
    /// Simulated time [s].
    pub sim_time_s: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
}

impl FlightSummary {
    /// A summary of `mission` with nothing flown yet.
    pub fn new(mission: &str, waypoints_total: u32) -> Self {
        Self {
            mission: mission.to_owned(),
            waypoints_total,
            waypoints_reached: 0,
            completed: false,
            landed: false,
            final_position_error_m: f64::NAN,
            max_tilt_deg: 0.0,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
        }
    }

    /// Simulated seconds per wall second.
    pub fn real_time_factor(&self) -> f64 {
        self.sim_time_s / self.wall_time_s.max(1e-9)
    }

    /// The JSON fields.
    pub fn json_map(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = serde_json::Map::new();
        m.insert("mission".into(), self.mission.clone().into());
        m.insert("waypoints_total".into(), self.waypoints_total.into());
        m.insert("waypoints_reached".into(), self.waypoints_reached.into());
        m.insert("completed".into(), self.completed.into());
        m.insert("landed".into(), self.landed.into());
        m.insert(
            "final_position_error_m".into(),
            self.final_position_error_m.into(),
        );
        m.insert("max_tilt_deg".into(), self.max_tilt_deg.into());
        m.insert("sim_time_s".into(), self.sim_time_s.into());
        m.insert("wall_time_s".into(), self.wall_time_s.into());
        m.insert("real_time_factor".into(), self.real_time_factor().into());
        m
    }

    /// One line for people.
    pub fn text(&self) -> String {
        // Unknown (NaN) without ground truth (real sensors) or a mission of ours to judge by.
        let known = |v: f64, unit: &str, digits: usize| {
            if v.is_finite() {
                format!("{v:.digits$}{unit}")
            } else {
                "unknown".to_owned()
            }
        };
        let truth = format!(
            "final position error {}, max tilt {}",
            known(self.final_position_error_m, " m", 3),
            known(self.max_tilt_deg, "°", 1)
        );
        format!(
            "mission {}: {} of {} items reached, {}{}; {truth}",
            self.mission,
            self.waypoints_reached,
            self.waypoints_total,
            if self.completed {
                "completed"
            } else {
                "NOT completed"
            },
            if self.landed { ", landed" } else { "" },
        )
    }
}

/// The `estimation` object of `sim --json` and `fly --json`: `filter`'s accuracy against the
/// simulator's truth, its consistency and its test ratios (null where unmeasured).
pub fn estimation_json(
    filter: &str,
    a: &rtflight_laws::estimation::accuracy::AccuracyReport,
) -> serde_json::Value {
    let finite = |x: f64| serde_json::json!(if x.is_finite() { Some(x) } else { None });
    let ratios: serde_json::Map<String, serde_json::Value> = a
        .test_ratios
        .iter()
        .map(|r| {
            (
                r.name.to_owned(),
                serde_json::json!({
                    "mean": finite(r.mean),
                    "max": finite(r.max),
                    "over_gate_fraction": finite(r.over_gate_fraction),
                }),
            )
        })
        .collect();
    let (low, high) = rtflight_laws::estimation::status::NEES_BAND_95;
    serde_json::json!({
        "filter": filter,
        "position_rmse_m": finite(a.position_rmse_m),
        "vertical_rmse_m": finite(a.vertical_rmse_m),
        "velocity_rmse_mps": finite(a.velocity_rmse_mps),
        "attitude_rmse_deg": finite(a.attitude_rmse_deg),
        "yaw_rmse_deg": finite(a.yaw_rmse_deg),
        "max_position_error_m": finite(a.max_position_error_m),
        "position_samples": a.position_samples,
        "gyro_bias_rmse_radps": finite(a.gyro_bias_rmse_radps),
        "accel_bias_rmse_mps2": finite(a.accel_bias_rmse_mps2),
        "nees_mean": finite(a.nees_mean),
        "nees_dimension": rtflight_laws::estimation::status::NEES_DIMENSION,
        "nees_band_95": [low, high],
        "nees_in_band_fraction": finite(a.nees_in_band_fraction),
        "nees_above_band_fraction": finite(a.nees_above_band_fraction),
        "nees_samples": a.nees_samples,
        "test_ratios": ratios,
    })
}

/// The estimation figures in one line for people (`sim` and `fly`).
pub fn estimation_text(
    filter: &str,
    a: &rtflight_laws::estimation::accuracy::AccuracyReport,
) -> String {
    format!(
        "estimation ({filter}): position {:.3} m ({:.3} m vertical), velocity {:.3} m/s, attitude {:.2}°, yaw {:.2}° RMS; worst position {:.3} m; NEES {:.1} (6 if consistent), {:.0} % in its 95 % band",
        a.position_rmse_m,
        a.vertical_rmse_m,
        a.velocity_rmse_mps,
        a.attitude_rmse_deg,
        a.yaw_rmse_deg,
        a.max_position_error_m,
        a.nees_mean,
        a.nees_in_band_fraction * 100.0
    )
}
