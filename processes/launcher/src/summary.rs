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
