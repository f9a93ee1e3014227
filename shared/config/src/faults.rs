//! `[[faults.sensor]]`: sensor faults the plant injects on a schedule (PX4's `failure`
//! taxonomy; `shared/laws/src/model/sensor_faults.rs` says what each does).
//!
//! ```toml
//! [[faults.sensor]]
//! sensor = "gps"          # gyro | accel | mag | baro | gps
//! failure = "off"         # ok | off | stuck | garbage | wrong | slow | delayed | intermittent
//! start = 30.0            # seconds of simulated time after the start
//! duration = 5.0          # seconds; 0 (or absent) lasts to the end
//! instance = 2            # which IMU (1 ..= [plant] SIM_IMU_COUNT); 0 (or absent) every one
//! ```

use crate::error::ConfigError;
use crate::params::edit_distance;
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::model::sensors::MAX_IMUS;

/// One planned sensor fault as the file gives it (times in seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFaultSpec {
    /// The sensor.
    pub sensor: FaultySensor,
    /// Its instance, from 1; 0 every one (only the IMU has more than one).
    pub instance: u8,
    /// How it fails.
    pub failure: Failure,
    /// When it starts [s of simulated time].
    pub start_s: f64,
    /// How long it lasts [s]; 0 to the end.
    pub duration_s: f64,
}

const KEYS: [&str; 5] = ["sensor", "failure", "start", "duration", "instance"];

/// `name` among `names`, or an error that lists them and suggests the closest.
fn one_of<T: Copy>(
    value: &str,
    names: impl Iterator<Item = (&'static str, T)> + Clone,
) -> Result<T, String> {
    if let Some((_, t)) = names.clone().find(|(n, _)| *n == value) {
        return Ok(t);
    }
    let all: Vec<&str> = names.clone().map(|(n, _)| n).collect();
    let closest = all
        .iter()
        .map(|n| (edit_distance(value, n), *n))
        .min_by_key(|(d, _)| *d)
        .filter(|(d, _)| *d <= 3)
        .map_or(String::new(), |(_, n)| format!(" (did you mean {n}?)"));
    Err(format!(
        "= \"{value}\" is not one of {}{closest}",
        all.join(", ")
    ))
}

/// Reads `[[faults.sensor]]` (absent: none). Every error names the fault (1-based) and key.
pub fn read_sensor_faults(
    root: &toml::Table,
    file: &str,
) -> Result<Vec<SensorFaultSpec>, ConfigError> {
    let Some(faults) = root.get("faults") else {
        return Ok(Vec::new());
    };
    let table = faults
        .as_table()
        .ok_or_else(|| ConfigError::new(file, "[faults]", "must be a table"))?;
    if let Some(key) = table.keys().find(|k| *k != "sensor") {
        return Err(ConfigError::new(
            file,
            format!("[faults] {key}"),
            "is not a known key (expected [[faults.sensor]])",
        ));
    }
    let Some(list) = table.get("sensor") else {
        return Ok(Vec::new());
    };
    let list = list.as_array().ok_or_else(|| {
        ConfigError::new(
            file,
            "[faults] sensor",
            "must be a list of [[faults.sensor]] tables",
        )
    })?;
    list.iter()
        .enumerate()
        .map(|(i, entry)| read_one(i + 1, entry, file))
        .collect()
}

fn read_one(n: usize, entry: &toml::Value, file: &str) -> Result<SensorFaultSpec, ConfigError> {
    let at = |key: &str| format!("[[faults.sensor]] {n} {key}");
    let t = entry.as_table().ok_or_else(|| {
        ConfigError::new(file, format!("[[faults.sensor]] {n}"), "must be a table")
    })?;
    if let Some(key) = t.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(ConfigError::new(
            file,
            at(key),
            format!("is not a known key (expected {})", KEYS.join(", ")),
        ));
    }
    let text = |key: &str| -> Result<&str, ConfigError> {
        t.get(key)
            .ok_or_else(|| ConfigError::new(file, at(key), "is missing"))?
            .as_str()
            .ok_or_else(|| ConfigError::new(file, at(key), "must be a string"))
    };
    let seconds = |key: &str, required: bool| -> Result<f64, ConfigError> {
        let Some(v) = t.get(key) else {
            return if required {
                Err(ConfigError::new(file, at(key), "is missing"))
            } else {
                Ok(0.0)
            };
        };
        let s = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .ok_or_else(|| ConfigError::new(file, at(key), "must be a number of seconds"))?;
        if !(s.is_finite() && (0.0..=86_400.0).contains(&s)) {
            return Err(ConfigError::new(
                file,
                at(key),
                format!("= {s} must be in [0, 86400] s"),
            ));
        }
        Ok(s)
    };
    let sensor = one_of(
        text("sensor")?,
        FaultySensor::ALL.into_iter().map(|s| (s.name(), s)),
    )
    .map_err(|e| ConfigError::new(file, at("sensor"), e))?;
    let failure = one_of(
        text("failure")?,
        Failure::ALL.into_iter().map(|f| (f.name(), f)),
    )
    .map_err(|e| ConfigError::new(file, at("failure"), e))?;
    let instances = match sensor {
        FaultySensor::Gyro | FaultySensor::Accel => MAX_IMUS as i64,
        FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => 1,
    };
    let instance = match t.get("instance") {
        None => 0,
        Some(v) => v
            .as_integer()
            .filter(|i| (0..=instances).contains(i))
            .ok_or_else(|| {
                ConfigError::new(
                    file,
                    at("instance"),
                    format!(
                        "= {v} must be an integer in 0 ..= {instances} (a vehicle has at most {instances} {sensor}; 0 = every one)"
                    ),
                )
            })? as u8,
    };
    Ok(SensorFaultSpec {
        sensor,
        instance,
        failure,
        start_s: seconds("start", true)?,
        duration_s: seconds("duration", false)?,
    })
}

/// The faults as `[[faults.sensor]]` tables (what [`read_sensor_faults`] reads back).
pub fn write_sensor_faults(faults: &[SensorFaultSpec], out: &mut String) {
    for (i, f) in faults.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        out.push_str(&format!(
            "[[faults.sensor]]\nsensor = \"{}\"\nfailure = \"{}\"\nstart = {:?}\nduration = {:?}\n",
            f.sensor.name(),
            f.failure.name(),
            f.start_s,
            f.duration_s
        ));
        if f.instance != 0 {
            out.push_str(&format!("instance = {}\n", f.instance));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]
    use super::*;
    use crate::Config;

    fn with_faults(faults: &str) -> Result<Config, ConfigError> {
        Config::parse(&format!("{}\n{faults}", crate::DEFAULT_CONFIG), "t.toml")
    }

    #[test]
    fn planned_faults_are_read_in_order_and_print_back_as_they_were() {
        let c = with_faults(
            "[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\nstart = 30\nduration = 5.0\n\
             [[faults.sensor]]\nsensor = \"mag\"\nfailure = \"stuck\"\nstart = 12.5\n\
             [[faults.sensor]]\nsensor = \"gyro\"\nfailure = \"garbage\"\nstart = 14\ninstance = 2\n",
        )
        .unwrap();
        assert_eq!(
            c.sensor_faults,
            [
                SensorFaultSpec {
                    sensor: FaultySensor::Gps,
                    instance: 0,
                    failure: Failure::Off,
                    start_s: 30.0,
                    duration_s: 5.0,
                },
                SensorFaultSpec {
                    sensor: FaultySensor::Mag,
                    instance: 0,
                    failure: Failure::Stuck,
                    start_s: 12.5,
                    duration_s: 0.0,
                },
                SensorFaultSpec {
                    sensor: FaultySensor::Gyro,
                    instance: 2,
                    failure: Failure::Garbage,
                    start_s: 14.0,
                    duration_s: 0.0,
                },
            ]
        );
        let again = Config::parse(&c.to_toml(), "t.toml").unwrap();
        assert_eq!(again.sensor_faults, c.sensor_faults);
        assert!(Config::embedded_default().unwrap().sensor_faults.is_empty());
    }

    #[test]
    fn a_bad_fault_names_the_fault_and_the_key_and_suggests_the_spelling() {
        let err = |faults: &str| with_faults(faults).unwrap_err().to_string();
        assert_eq!(
            err("[[faults.sensor]]\nsensor = \"gpss\"\nfailure = \"off\"\nstart = 1\n"),
            "t.toml: [[faults.sensor]] 1 sensor = \"gpss\" is not one of gyro, accel, mag, baro, gps (did you mean gps?)"
        );
        assert!(
            err("[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"stuckk\"\nstart = 1\n")
                .contains("[[faults.sensor]] 1 failure = \"stuckk\" is not one of ok, off, stuck")
        );
        assert_eq!(
            err("[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\n"),
            "t.toml: [[faults.sensor]] 1 start is missing"
        );
        assert_eq!(
            err("[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\nstart = -1\n"),
            "t.toml: [[faults.sensor]] 1 start = -1 must be in [0, 86400] s"
        );
        assert!(
            err("[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\nstart = 1\nwhen = 2\n")
                .contains("[[faults.sensor]] 1 when is not a known key")
        );
        assert!(err("[faults]\nkill = 1\n").contains("[faults] kill is not a known key"));
        assert_eq!(
            err(
                "[[faults.sensor]]\nsensor = \"gyro\"\nfailure = \"off\"\nstart = 1\ninstance = 4\n"
            ),
            "t.toml: [[faults.sensor]] 1 instance = 4 must be an integer in 0 ..= 3 (a vehicle has at most 3 gyro; 0 = every one)"
        );
        assert!(
            err(
                "[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\nstart = 1\ninstance = 2\n"
            )
            .contains("instance = 2 must be an integer in 0 ..= 1")
        );
        assert!(
            err("[[faults.sensor]]\nsensor = \"accel\"\nfailure = \"off\"\nstart = 1\ninstance = \"2\"\n")
                .contains("instance = \"2\" must be an integer")
        );
    }

    #[test]
    fn a_fault_on_an_imu_the_vehicle_lacks_is_refused_against_sim_imu_count() {
        let fault =
            "[[faults.sensor]]\nsensor = \"accel\"\nfailure = \"stuck\"\nstart = 1\ninstance = 3\n";
        let mission = crate::default_mission().unwrap();
        // The embedded vehicle has three: instance 3 is planned as written.
        let c = with_faults(fault).unwrap();
        assert_eq!(c.plant.SIM_IMU_COUNT, 3);
        let plan = c.stack_params(&mission).unwrap().plant.faults;
        assert_eq!(plan.faults()[0].instance, 3);
        // One IMU: refused, by name.
        let one = crate::DEFAULT_CONFIG.replace("SIM_IMU_COUNT = 3 ", "SIM_IMU_COUNT = 1 ");
        let c = Config::parse(&format!("{one}\n{fault}"), "t.toml").unwrap();
        let e = c.stack_params(&mission).unwrap_err().to_string();
        assert_eq!(
            e,
            "t.toml: [[faults.sensor]] 1 instance = 3: the vehicle has 1 IMU(s) ([plant] SIM_IMU_COUNT)"
        );
    }

    #[test]
    fn the_plan_is_built_in_physics_steps_and_a_plan_too_long_is_refused() {
        let c = with_faults("[[faults.sensor]]\nsensor = \"baro\"\nfailure = \"wrong\"\nstart = 2.5\nduration = 1\n")
            .unwrap();
        let params = c.stack_params(&crate::default_mission().unwrap()).unwrap();
        let f = params.plant.faults.faults()[0];
        assert_eq!((f.start_step, f.duration_steps), (2000, 800));
        let many: String = (0..=rtflight_laws::model::sensor_faults::MAX_PLANNED_FAULTS)
            .map(|i| {
                format!("[[faults.sensor]]\nsensor = \"gps\"\nfailure = \"off\"\nstart = {i}\n")
            })
            .collect();
        let c = with_faults(&many).unwrap();
        let e = c
            .stack_params(&crate::default_mission().unwrap())
            .unwrap_err();
        assert!(
            e.to_string().contains("more than the 128 a flight plans"),
            "{e}"
        );
    }
}
