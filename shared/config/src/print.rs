//! The effective configuration as TOML (`rtflight check-config --print`): every key of every
//! section, defaults included, so a user sees what a flight really runs with, and a file that
//! sets less can be compared with one that sets more.

use crate::Config;
use crate::params::ParamValue;
use rtflight_laws::schedule::Role;

impl Config {
    /// Every key of every section as TOML, in the order of `config/default.toml`; it reads
    /// back as the same configuration.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        let section = |out: &mut String, write: &dyn Fn(&mut String)| {
            if !out.is_empty() {
                out.push('\n');
            }
            write(out);
        };
        for s in self.sections() {
            let name = s.name();
            if name == "actuator" {
                section(&mut out, &|o| self.write_mixer(o));
            }
            section(&mut out, &|o| s.write_toml(name, o));
            if name == "logger" {
                section(&mut out, &|o| {
                    o.push_str("[logger.interval_ms]\n");
                    for (topic, ms) in &self.log_intervals_ms {
                        o.push_str(&format!("{topic} = {ms}\n"));
                    }
                });
            }
        }
        for role in Role::ALL {
            section(&mut out, &|o| {
                self.roles[role as usize].write_toml(&format!("runtime.{role}"), o)
            });
        }
        if !self.sensor_faults.is_empty() {
            section(&mut out, &|o| {
                crate::faults::write_sensor_faults(&self.sensor_faults, o)
            });
        }
        out
    }

    /// `[mixer]`: MC_AIRMODE and every CA_ROTOR parameter of every rotor.
    fn write_mixer(&self, out: &mut String) {
        let f = |x: f32| x.toml_text();
        out.push_str("[mixer]\n");
        out.push_str(&format!(
            "MC_AIRMODE = {}\n",
            crate::mc_airmode(self.mixer.airmode)
        ));
        out.push_str(&format!("CA_ROTOR_COUNT = {}\n", self.mixer.rotors.len()));
        for (i, r) in self.mixer.rotors.iter().enumerate() {
            for (field, value) in [
                ("PX", r.position.x),
                ("PY", r.position.y),
                ("PZ", r.position.z),
                ("KM", r.moment_ratio),
                ("CT", r.thrust_coef),
                ("AX", r.axis.x),
                ("AY", r.axis.y),
                ("AZ", r.axis.z),
            ] {
                out.push_str(&format!("CA_ROTOR{i}_{field} = {}\n", f(value)));
            }
        }
    }
}
