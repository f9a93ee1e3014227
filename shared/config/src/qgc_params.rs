//! QGroundControl `.params` files: the configuration's PX4-named parameters as QGC saves a
//! vehicle's parameters, and importing such a file back onto a configuration.
//!
//! ```text
//! # Onboard parameters for Vehicle 1
//! #
//! # Stack: rtflight
//! # Vehicle: Multi-Rotor
//! # Version: 0.1.0
//! #
//! # Vehicle-Id Component-Id Name Value Type
//! 1   1   MPC_XY_P    0.95    9
//! 1   1   MPC_USE_HTE 1   6
//! ```
//!
//! One parameter a line, tab-separated (shown as spaces above): system id, component id, name, value, and the
//! MAV_PARAM_TYPE (9 = REAL32, 6 = INT32); `#` starts a comment line.

use crate::error::ConfigError;
use crate::params::ParamNumber;
use crate::{Config, Px4Param};

/// MAV_PARAM_TYPE_INT32.
pub const MAV_PARAM_TYPE_INT32: u8 = 6;
/// MAV_PARAM_TYPE_REAL32.
pub const MAV_PARAM_TYPE_REAL32: u8 = 9;

/// The `.params` text of `params`, with QGroundControl's header, in the order given
/// ([`Config::px4_params`] sorts by name). Reals are written with the fewest digits that
/// read back as the same `f32`.
pub fn write_params(params: &[Px4Param], system_id: u8, component_id: u8) -> String {
    let mut out = format!(
        "# Onboard parameters for Vehicle {system_id}\n#\n# Stack: rtflight\n# Vehicle: Multi-Rotor\n# Version: {}\n#\n# Vehicle-Id Component-Id Name Value Type\n",
        env!("CARGO_PKG_VERSION")
    );
    for p in params {
        out.push_str(&format!(
            "{system_id}\t{component_id}\t{}\t{}\t{}\n",
            p.name,
            p.value,
            p.value.mav_param_type()
        ));
    }
    out
}

/// One data line of a `.params` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamLine {
    /// 1-based line number.
    pub line: usize,
    /// Vehicle (system) id.
    pub system_id: u8,
    /// Component id.
    pub component_id: u8,
    /// Parameter name.
    pub name: String,
    /// Value.
    pub value: f64,
    /// MAV_PARAM_TYPE (1–10).
    pub param_type: u8,
}

/// Reads a `.params` file: `(name, value)` in file order. Errors name the line: a wrong
/// column count, a bad number, an unknown type, a non-integral value of an integer type, a
/// name given twice.
pub fn read_params(text: &str, file: &str) -> Result<Vec<(String, f64)>, ConfigError> {
    Ok(read_param_lines(text, file)?
        .into_iter()
        .map(|l| (l.name, l.value))
        .collect())
}

/// [`read_params`] with every line's number, ids and type.
pub fn read_param_lines(text: &str, file: &str) -> Result<Vec<ParamLine>, ConfigError> {
    let mut out: Vec<ParamLine> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let err = |reason: String| ConfigError::new(file, format!("line {line}"), reason);
        let t = raw.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut columns: Vec<&str> = t.split('\t').map(str::trim).collect();
        if columns.len() == 1 {
            // Tabs turned into spaces by an editor.
            columns = t.split_whitespace().collect();
        }
        let [system, component, name, value, kind] = columns[..] else {
            return Err(err(format!(
                "has {} columns, expected 5 tab-separated ones (Vehicle-Id Component-Id Name Value Type)",
                columns.len()
            )));
        };
        let id = |what: &str, s: &str| {
            s.parse::<u8>()
                .map_err(|_| err(format!("{what} {s:?} is not a number from 0 to 255")))
        };
        let system_id = id("vehicle id", system)?;
        let component_id = id("component id", component)?;
        if name.is_empty() || name.len() > 16 || !name.chars().all(|c| c.is_ascii_graphic()) {
            return Err(err(format!(
                "{name:?} is not a parameter name (1–16 characters)"
            )));
        }
        let value: f64 = match value.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => return Err(err(format!("{name}: value {value:?} is not a number"))),
        };
        let param_type = match kind.parse::<u8>() {
            Ok(t @ 1..=10) => t,
            _ => {
                return Err(err(format!(
                    "{name}: unknown parameter type {kind:?} (MAV_PARAM_TYPE 1–10: 6 = INT32, 9 = REAL32)"
                )));
            }
        };
        if param_type <= 8 && value.fract() != 0.0 {
            return Err(err(format!(
                "{name}: value {value} is not an integer, as type {param_type} requires"
            )));
        }
        if let Some(first) = out.iter().find(|p| p.name == name) {
            return Err(err(format!(
                "{name} is given twice (first on line {})",
                first.line
            )));
        }
        out.push(ParamLine {
            line,
            system_id,
            component_id,
            name: name.to_owned(),
            value,
            param_type,
        });
    }
    Ok(out)
}

/// A parameter an import changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamChange {
    /// PX4 name.
    pub name: &'static str,
    /// Its TOML section.
    pub section: &'static str,
    /// The base configuration's value.
    pub old: ParamNumber,
    /// The imported value.
    pub new: ParamNumber,
}

/// What [`import_params`] made.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The base configuration with the file's values.
    pub config: Config,
    /// The parameters whose value differs from the base, sorted by name.
    pub changes: Vec<ParamChange>,
    /// The new configuration file: the base text with the changed values edited in place
    /// (comments kept, absent keys added to their section) and a header naming the changes.
    /// It reads back as [`config`](Self::config).
    pub toml: String,
}

/// Applies a `.params` file onto the configuration `base_text` (named `base_file`): every
/// value through [`Config::set_px4_param`]. A value the whole-configuration checks refuse
/// only in combination with another one still to be applied (e.g. MPC_THR_MIN above the
/// old MPC_THR_MAX) is retried after the others. Errors name the `.params` line; nothing
/// is returned for writing then.
pub fn import_params(
    base_text: &str,
    base_file: &str,
    params_text: &str,
    params_file: &str,
) -> Result<Imported, ConfigError> {
    let base = Config::parse(base_text, base_file)?;
    let lines = read_param_lines(params_text, params_file)?;
    let mut config = base.clone();
    let mut pending: Vec<&ParamLine> = lines.iter().collect();
    while !pending.is_empty() {
        let mut refused = Vec::new();
        let before = pending.len();
        for line in pending {
            if let Err(e) = config.set_px4_param(&line.name, line.value) {
                refused.push((line, e));
            }
        }
        if refused.len() == before {
            let (line, e) = &refused[0];
            let reason = if e.location.is_empty() {
                e.reason.clone()
            } else {
                format!("{} {}", e.location, e.reason)
            };
            return Err(ConfigError::new(
                params_file,
                format!("line {}", line.line),
                format!("{}: {reason}", line.name),
            ));
        }
        pending = refused.into_iter().map(|(line, _)| line).collect();
    }
    let changes: Vec<ParamChange> = base
        .px4_params()
        .into_iter()
        .zip(config.px4_params())
        .filter(|(old, new)| old.value != new.value)
        .map(|(old, new)| ParamChange {
            name: new.name,
            section: new.section,
            old: old.value,
            new: new.value,
        })
        .collect();
    let mut edits = Vec::with_capacity(changes.len());
    for c in &changes {
        let text = config.param_text(c.section, c.name).ok_or_else(|| {
            ConfigError::new(
                base_file,
                format!("[{}] {}", c.section, c.name),
                "has no TOML form",
            )
        })?;
        edits.push((c.section, c.name, text));
    }
    let mut header = format!(
        "# rtflight params import: {} parameter{} from {params_file} onto {base_file}\n",
        changes.len(),
        if changes.len() == 1 { "" } else { "s" }
    );
    for c in &changes {
        header.push_str(&format!("#   {} = {} (was {})\n", c.name, c.new, c.old));
    }
    let toml = format!("{header}{}", edit_config_text(base_text, &edits));
    let mut check = Config::parse(&toml, base_file)?;
    check.file.clone_from(&config.file);
    if check != config {
        return Err(ConfigError::new(
            base_file,
            "",
            "cannot be edited in place (the edited file does not read back as imported): write the parameters into it by hand",
        ));
    }
    Ok(Imported {
        config,
        changes,
        toml,
    })
}

/// The table name of a `[table]` header line (spaces and quotes removed).
fn header_name(line: &str) -> Option<String> {
    let inner = line.strip_prefix('[')?;
    if inner.starts_with('[') {
        return None;
    }
    let name = inner.split(']').next()?;
    Some(
        name.chars()
            .filter(|c| !c.is_whitespace() && *c != '"')
            .collect(),
    )
}

/// `line` with the value of `key` replaced by `value` (its comment kept in its column), if
/// the line sets `key`.
fn replace_value(line: &str, key: &str, value: &str) -> Option<String> {
    let rest = line.trim_start();
    let after = rest.strip_prefix(key)?;
    if !after.trim_start().starts_with('=') {
        return None;
    }
    let eq = line.len() - after.len() + after.find('=')?;
    let mut out = format!("{} {value}", &line[..=eq]);
    if let Some(hash) = line[eq..].find('#').map(|h| eq + h) {
        let pad = hash.saturating_sub(out.len()).max(1);
        out.push_str(&" ".repeat(pad));
        out.push_str(&line[hash..]);
    }
    Some(out)
}

/// `base` with each `(section, key, value)` set: an existing `key = …` line of the section
/// rewritten, else a line added at the end of the section, else the section appended.
fn edit_config_text(base: &str, edits: &[(&str, &str, String)]) -> String {
    let mut lines: Vec<String> = base.lines().map(str::to_owned).collect();
    for (section, key, value) in edits {
        let mut current: Option<String> = None;
        let mut last_in_section = None;
        let mut done = false;
        for (i, line) in lines.iter_mut().enumerate() {
            let t = line.trim();
            if let Some(name) = header_name(t) {
                if name == *section {
                    last_in_section = Some(i);
                }
                current = Some(name);
                continue;
            }
            if current.as_deref() != Some(*section) || t.is_empty() || t.starts_with('#') {
                continue;
            }
            last_in_section = Some(i);
            if let Some(new) = replace_value(line, key, value) {
                *line = new;
                done = true;
                break;
            }
        }
        if done {
            continue;
        }
        let added = format!("{key} = {value}");
        match last_in_section {
            Some(i) => lines.insert(i + 1, added),
            None => {
                lines.push(String::new());
                lines.push(format!("[{section}]"));
                lines.push(added);
            }
        }
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "a value parsed from a literal equals that literal exactly (parsing rounds correctly); a tolerance would hide a changed default or a lost digit"
    )]
    use super::*;
    use crate::{DEFAULT_CONFIG, DEFAULT_CONFIG_NAME};

    fn default() -> Config {
        Config::embedded_default().unwrap()
    }

    #[test]
    fn export_writes_qgc_lines_and_reads_back_exactly() {
        let c = default();
        let params = c.px4_params();
        let text = write_params(&params, 1, 1);
        assert!(text.starts_with("# Onboard parameters for Vehicle 1\n#\n# Stack: rtflight\n"));
        assert!(text.contains("\n# Vehicle-Id Component-Id Name Value Type\n"));
        assert!(text.contains("\n1\t1\tMPC_XY_P\t0.95\t9\n"), "{text}");
        assert!(text.contains("\n1\t1\tMPC_USE_HTE\t1\t6\n"));
        assert!(text.contains("\n1\t1\tIMU_GYRO_RATEMAX\t800\t6\n"));
        assert!(text.contains("\n1\t1\tMC_AIRMODE\t0\t6\n"));
        let back = read_params(&text, "x.params").unwrap();
        assert_eq!(back.len(), params.len());
        for ((name, value), p) in back.iter().zip(&params) {
            assert_eq!(name, p.name);
            match p.value {
                ParamNumber::Real(x) => assert_eq!(*value as f32, x, "{name}"),
                ParamNumber::Int(i) => assert_eq!(*value, f64::from(i), "{name}"),
            }
        }
        // Importing the export changes nothing and gives the default text back.
        let i = import_params(DEFAULT_CONFIG, DEFAULT_CONFIG_NAME, &text, "x.params").unwrap();
        assert!(i.changes.is_empty());
        assert!(i.toml.ends_with(DEFAULT_CONFIG), "the base text is kept");
    }

    #[test]
    fn qgc_full_precision_and_crlf_are_read() {
        let text = "# Onboard parameters for Vehicle 1\r\n#\r\n1\t1\tMPC_XY_P\t0.949999988079071\t9\r\n\r\n1\t1\tMPC_USE_HTE\t0\t6\r\n";
        let p = read_param_lines(text, "q.params").unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].line, 3);
        assert_eq!(p[0].value as f32, 0.95);
        assert_eq!(
            (p[1].name.as_str(), p[1].value, p[1].param_type),
            ("MPC_USE_HTE", 0.0, 6)
        );
    }

    #[test]
    fn bad_lines_are_errors_naming_the_line() {
        let cases = [
            ("1\t1\tMPC_XY_P\t0.9\n", "line 1 has 4 columns"),
            (
                "# c\n1\t1\tMPC_XY_P\tfast\t9\n",
                "line 2 MPC_XY_P: value \"fast\" is not a number",
            ),
            (
                "1\t1\tMPC_XY_P\t0.9\t42\n",
                "line 1 MPC_XY_P: unknown parameter type \"42\"",
            ),
            (
                "1\t1\tMPC_USE_HTE\t0.5\t6\n",
                "line 1 MPC_USE_HTE: value 0.5 is not an integer",
            ),
            ("x\t1\tMPC_XY_P\t0.9\t9\n", "line 1 vehicle id \"x\""),
            (
                "1\t1\tA\t1\t6\n1\t1\tA\t2\t6\n",
                "line 2 A is given twice (first on line 1)",
            ),
            (
                "1\t1\tMPC_XY_P\tnan\t9\n",
                "line 1 MPC_XY_P: value \"nan\" is not a number",
            ),
        ];
        for (text, expected) in cases {
            let e = read_params(text, "b.params").unwrap_err().to_string();
            assert!(e.starts_with(&format!("b.params: {expected}")), "{e}");
        }
    }

    #[test]
    fn import_edits_the_base_in_place() {
        let params = "1\t1\tMPC_XY_P\t1.2\t9\n1\t1\tMPC_USE_HTE\t0\t6\n1\t1\tMPC_TKO_SPEED\t2.5\t9\n1\t1\tMC_AIRMODE\t1\t6\n1\t1\tsystem_id\t3\t6\n";
        let e = import_params(DEFAULT_CONFIG, DEFAULT_CONFIG_NAME, params, "p.params").unwrap_err();
        assert_eq!(
            e.to_string(),
            "p.params: line 5 system_id: unknown parameter system_id"
        );
        let params = &params[..params.rfind("1\t1\tsystem_id").unwrap()];
        let i = import_params(DEFAULT_CONFIG, DEFAULT_CONFIG_NAME, params, "p.params").unwrap();
        let names: Vec<&str> = i.changes.iter().map(|c| c.name).collect();
        assert_eq!(
            names,
            ["MC_AIRMODE", "MPC_TKO_SPEED", "MPC_USE_HTE", "MPC_XY_P"]
        );
        assert_eq!(i.config.position.MPC_XY_P, 1.2);
        assert!(!i.config.position.MPC_USE_HTE);
        // The base's own values stay (0.60 is the x500's, not PX4's default).
        assert_eq!(i.config.position.MPC_THR_HOVER, 0.60);
        // An existing line is rewritten with its comment kept; an absent key joins its section.
        assert!(i.toml.contains("\nMPC_XY_P = 1.2\n"), "{}", i.toml);
        assert!(i.toml.contains("\nMPC_TKO_SPEED = 2.5\n"));
        assert!(i.toml.contains("\nMPC_USE_HTE = false\n"));
        assert!(i.toml.contains("#   MPC_XY_P = 1.2 (was 0.95)\n"));
        let mixer = i.toml.find("[mixer]").unwrap();
        assert!(i.toml[mixer..].contains("MC_AIRMODE = 1"));
        let back = Config::parse(&i.toml, "out.toml").unwrap();
        assert_eq!(back.position.MPC_XY_P, 1.2);
        assert_eq!(
            back.mixer.airmode,
            rtflight_laws::control::allocation::Airmode::RollPitch
        );
    }

    #[test]
    fn import_orders_values_that_depend_on_each_other() {
        // MPC_THR_MAX below the old MPC_THR_MIN only works once MPC_THR_MIN is lowered.
        let params =
            "1\t1\tMPC_THR_MAX\t0.1\t9\n1\t1\tMPC_THR_MIN\t0.05\t9\n1\t1\tMPC_THR_HOVER\t0.1\t9\n";
        let text = "[position]\nMPC_THR_MIN = 0.12\nMPC_THR_MAX = 1.0\n";
        let i = import_params(text, "base.toml", params, "p.params").unwrap();
        assert_eq!(i.config.position.MPC_THR_MAX, 0.1);
        assert_eq!(i.config.position.MPC_THR_MIN, 0.05);
        // A file that stays inconsistent is refused with the line.
        let params = "1\t1\tMPC_THR_MIN\t0.5\t9\n1\t1\tMPC_THR_MAX\t0.4\t9\n";
        let e = import_params(text, "base.toml", params, "p.params").unwrap_err();
        assert!(e.to_string().starts_with("p.params: line 2 MPC_THR_MAX: [position] MPC_THR_MIN = 0.5 must be below MPC_THR_MAX = 0.4"), "{e}");
    }

    #[test]
    fn editing_keeps_comments_and_adds_sections() {
        let base = "[position]   # pos\nMPC_XY_P = 0.95            # gain\nMPC_Z_P=1.0\n\n[rate]\nMC_ROLLRATE_P = 0.15\n";
        let out = edit_config_text(
            base,
            &[
                ("position", "MPC_XY_P", "1.25".to_owned()),
                ("position", "MPC_Z_P", "0.5".to_owned()),
                ("position", "MPC_XY_VEL_P_ACC", "2.0".to_owned()),
                ("attitude", "MC_ROLL_P", "5.0".to_owned()),
                ("actuator.mavlink", "system_id", "2".to_owned()),
            ],
        );
        assert_eq!(
            out,
            "[position]   # pos\nMPC_XY_P = 1.25            # gain\nMPC_Z_P= 0.5\nMPC_XY_VEL_P_ACC = 2.0\n\n[rate]\nMC_ROLLRATE_P = 0.15\n\n[attitude]\nMC_ROLL_P = 5.0\n\n[actuator.mavlink]\nsystem_id = 2\n"
        );
        assert!(replace_value("MPC_XY_P_X = 1", "MPC_XY_P", "2").is_none());
    }
}
