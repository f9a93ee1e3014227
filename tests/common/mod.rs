//! Shared helpers of the integration tests.
#![allow(dead_code)]
// each test binary uses a different subset
// Test helpers: a failed expect is a failed test, with the reason in the message.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use rtflight_config::Config;
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::math::Vec3d;
use rtflight_laws::mission::Mission;
use rtflight_laws::sim::{FlightRecorder, ReferenceSim, mission_final_target};
use rtflight_laws::stages::{GroundTruth, VehicleStatus};

/// Path of a file in the repository.
pub fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The embedded default configuration.
pub fn default_config() -> Config {
    Config::embedded_default().expect("embedded default config")
}

/// A mission file from `config/missions/`.
pub fn mission(name: &str) -> Mission {
    rtflight_config::load_mission(&repo(&format!("config/missions/{name}.toml")))
        .expect("mission")
        .mission
}

/// Result of a reference run.
pub struct Run {
    pub truth: Vec<GroundTruth>,
    pub status: VehicleStatus,
    pub recorder: FlightRecorder,
    pub target: Vec3d,
}

impl Run {
    /// Final ground truth.
    pub fn last(&self) -> &GroundTruth {
        self.truth.last().expect("at least one step")
    }
    /// Yaw of the final attitude [deg].
    pub fn final_yaw_deg(&self) -> f64 {
        let q = self.last().attitude;
        (2.0 * (q.w * q.k + q.i * q.j))
            .atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
            .to_degrees()
    }
    /// Distance of the final position from the mission's final target [m].
    pub fn final_error(&self) -> f64 {
        self.recorder.final_error(&self.target)
    }
}

/// Flies `mission` in the in-process reference until it completes (or `max_s` elapse).
pub fn fly(
    config: &Config,
    mission: &Mission,
    conversion: AttitudeSetpointConversion,
    max_s: f64,
) -> Run {
    let mut params = config.stack_params(mission).expect("stack params");
    params.position.control.attitude_setpoint_conversion = conversion;
    let mut sim = ReferenceSim::new(&params).expect("sim");
    let steps = (max_s * f64::from(params.schedule.rates().physics_hz)) as u64;
    let mut truth = Vec::with_capacity(steps as usize);
    let mut recorder = FlightRecorder::default();
    for _ in 0..steps {
        let t = sim.step();
        recorder.observe(&t);
        truth.push(t);
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    Run {
        truth,
        status: sim.status().unwrap_or_default(),
        recorder,
        target: mission_final_target(mission, config.plant.home_lat, config.plant.home_lon),
    }
}

/// A fresh directory for one test (removed by the test when it passes).
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rtflight-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
