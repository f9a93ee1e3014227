//! `[mixer]`: MC_AIRMODE and the rotor geometry in PX4's CA_ROTOR_COUNT / CA_ROTOR{i}_{PX,
//! PY, PZ, KM, CT, AX, AY, AZ} parameters (control_allocator `module.yaml`).

use crate::error::ConfigError;
use rtflight_laws::control::allocation::{Airmode, Geometry, MAX_ROTORS, RotorGeometry};
use rtflight_laws::math::Vec3;

/// The parsed `[mixer]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct MixerSection {
    /// MC_AIRMODE (0, 1, 2).
    pub airmode: Airmode,
    /// The rotor layout.
    pub rotors: Vec<RotorGeometry>,
}

impl Default for MixerSection {
    fn default() -> Self {
        // The x500 airframe's CA parameters (PX4 4001_gz_x500).
        let rotors = Geometry::px4_x500()
            .map(|g| g.rotors().to_vec())
            .unwrap_or_default();
        Self {
            airmode: Airmode::Disabled,
            rotors,
        }
    }
}

impl MixerSection {
    /// Reads `[mixer]`; without CA_ROTOR_COUNT the x500 geometry is used.
    pub fn read(table: Option<&toml::Table>, file: &str) -> Result<Self, ConfigError> {
        let mut out = Self::default();
        let Some(table) = table else { return Ok(out) };
        let err =
            |key: &str, reason: String| ConfigError::new(file, format!("[mixer] {key}"), reason);
        let int = |key: &str, v: &toml::Value, min: i64, max: i64| -> Result<i64, ConfigError> {
            match v {
                toml::Value::Integer(i) if (min..=max).contains(i) => Ok(*i),
                toml::Value::Integer(i) => {
                    Err(err(key, format!("= {i} is outside [{min}, {max}]")))
                }
                other => Err(err(
                    key,
                    format!("must be an integer, not {}", other.type_str()),
                )),
            }
        };
        if let Some(v) = table.get("MC_AIRMODE") {
            out.airmode = Airmode::from_mc_airmode(int("MC_AIRMODE", v, 0, 2)? as i32);
        }
        let count = match table.get("CA_ROTOR_COUNT") {
            Some(v) => Some(int("CA_ROTOR_COUNT", v, 1, MAX_ROTORS as i64)? as usize),
            None => None,
        };
        let mut rotors = vec![RotorGeometry::default(); count.unwrap_or(0)];
        for (key, value) in table {
            if key == "MC_AIRMODE" || key == "CA_ROTOR_COUNT" {
                continue;
            }
            let Some((index, field)) = parse_rotor_key(key) else {
                return Err(err(key, "is not a known key (expected MC_AIRMODE, CA_ROTOR_COUNT or CA_ROTOR<i>_<PX|PY|PZ|KM|CT|AX|AY|AZ>)".to_owned()));
            };
            let Some(count) = count else {
                return Err(err(
                    key,
                    "needs CA_ROTOR_COUNT in the same section".to_owned(),
                ));
            };
            if index >= count {
                return Err(err(
                    key,
                    format!("refers to rotor {index}, but CA_ROTOR_COUNT = {count}"),
                ));
            }
            let x = match value {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(err(
                        key,
                        format!("must be a number, not {}", other.type_str()),
                    ));
                }
            };
            if !x.is_finite() || x.abs() > 100.0 {
                return Err(err(key, format!("= {x} is outside [-100, 100]")));
            }
            let r = &mut rotors[index];
            let x = x as f32;
            match field {
                "PX" => r.position.x = x,
                "PY" => r.position.y = x,
                "PZ" => r.position.z = x,
                "KM" => r.moment_ratio = x,
                "CT" => r.thrust_coef = x,
                "AX" => r.axis.x = x,
                "AY" => r.axis.y = x,
                _ => r.axis.z = x,
            }
        }
        if count.is_some() {
            for r in &mut rotors {
                if r.axis.norm() > 0.0 {
                    r.axis = r.axis.normalize();
                } else {
                    r.axis = Vec3::new(0.0, 0.0, -1.0);
                }
            }
            out.rotors = rotors;
        }
        // Let the allocator judge controllability; report its verdict against this section.
        Geometry::from_rotors(&out.rotors)
            .and_then(|g| {
                rtflight_laws::control::allocation::ControlAllocator::new(&g, &Default::default())
                    .map(|_| ())
            })
            .map_err(|e| ConfigError::new(file, "[mixer]", e.to_string()))?;
        Ok(out)
    }

    /// The geometry.
    pub fn geometry(&self) -> Result<Geometry, ConfigError> {
        Geometry::from_rotors(&self.rotors)
            .map_err(|e| ConfigError::new("", "[mixer]", e.to_string()))
    }
}

fn parse_rotor_key(key: &str) -> Option<(usize, &'static str)> {
    let rest = key.strip_prefix("CA_ROTOR")?;
    let (index, field) = rest.split_once('_')?;
    let index: usize = index.parse().ok()?;
    let field = ["PX", "PY", "PZ", "KM", "CT", "AX", "AY", "AZ"]
        .into_iter()
        .find(|f| *f == field)?;
    Some((index, field))
}
