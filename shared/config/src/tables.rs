//! Where each section's keys are in the file: `[position]` is a table of the root,
//! `[actuator.mavlink]` a table inside `[actuator]`, whose own keys are the others. The
//! declared sections ([`SECTION_NAMES`]) and three tables read apart — `[mixer]`,
//! `[logger.interval_ms]`, `[runtime.<role>]` — are every table a file may hold.

use crate::error::ConfigError;
use crate::sections::SECTION_NAMES;
use rtflight_laws::schedule::Role;

/// The tables read apart from the declared sections.
const MIXER: &str = "mixer";
/// `[[faults.sensor]]` lives in `[faults]`.
const FAULTS: &str = "faults";

/// `true` if `key` of section `parent` is a table of its own: a declared section
/// (`actuator` → `mavlink`), the logger's intervals, or a role's runtime settings.
fn is_child(parent: &str, key: &str) -> bool {
    let dotted = format!("{parent}.{key}");
    SECTION_NAMES.contains(&dotted.as_str())
        || (parent == "logger" && key == "interval_ms")
        || (parent == "runtime" && Role::from_name(key).is_some())
        || (parent == FAULTS && key == "sensor")
}

/// The top-level tables a file may hold: the first part of every declared section's name,
/// and the mixer.
pub fn top_level() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = SECTION_NAMES
        .iter()
        .map(|n| n.split('.').next().unwrap_or(n))
        .collect();
    names.push(MIXER);
    names.push(FAULTS);
    names.dedup();
    names
}

/// Takes out of `root` what an error's `location` names — `[section] KEY` (a key),
/// `[section]` (a whole table), `[[faults.sensor]] N …` (the whole list: taking one entry
/// out would renumber the others in later errors), with dotted sections — so that the rest
/// of the file can be read past it. `false` when the location
/// names nothing the file holds.
pub fn remove_location(root: &mut toml::Table, location: &str) -> bool {
    let Some(rest) = location.strip_prefix('[') else {
        return false;
    };
    let array = rest.starts_with('[');
    let rest = rest.trim_start_matches('[');
    let Some((path, key)) = rest.split_once(']') else {
        return false;
    };
    let key = key.trim_start_matches(']').trim();
    let key = key.split_whitespace().next().unwrap_or("");
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = if key.is_empty() || array {
        parts.pop()
    } else {
        Some(key)
    };
    let Some(last) = last else {
        return false;
    };
    let mut table = root;
    for part in parts {
        match table.get_mut(part).and_then(toml::Value::as_table_mut) {
            Some(t) => table = t,
            None => return false,
        }
    }
    table.remove(last).is_some()
}

/// Refuses a top-level key that is no section, naming every one there is.
pub fn check_top_level(root: &toml::Table, file: &str) -> Result<(), ConfigError> {
    let known = top_level();
    for key in root.keys() {
        if !known.contains(&key.as_str()) {
            return Err(ConfigError::new(
                file,
                format!("[{key}]"),
                format!(
                    "is not a known section (expected one of {})",
                    known.join(", ")
                ),
            ));
        }
    }
    // A table that only holds others (`[simulator]` holds `[simulator.mavlink]`) has no
    // keys of its own.
    for name in known {
        if SECTION_NAMES.contains(&name) || name == MIXER {
            continue;
        }
        if let Some(t) = table_at(root, name, file)?
            && let Some(key) = t.keys().find(|k| !is_child(name, k))
        {
            let children: Vec<String> = SECTION_NAMES
                .iter()
                .filter(|n| n.starts_with(&format!("{name}.")))
                .map(|n| format!("[{n}]"))
                .collect();
            return Err(ConfigError::new(
                file,
                format!("[{name}] {key}"),
                format!(
                    "is not a known key (the section holds {})",
                    children.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// The table at `dotted` (`"actuator.mavlink"`), if the file has one; anything but a table
/// there is an error naming it.
pub fn table_at<'a>(
    root: &'a toml::Table,
    dotted: &str,
    file: &str,
) -> Result<Option<&'a toml::Table>, ConfigError> {
    let mut table = root;
    for part in dotted.split('.') {
        match table.get(part) {
            None => return Ok(None),
            Some(toml::Value::Table(t)) => table = t,
            Some(other) => {
                return Err(ConfigError::new(
                    file,
                    format!("[{dotted}]"),
                    format!("must be a table, not {}", other.type_str()),
                ));
            }
        }
    }
    Ok(Some(table))
}

/// The keys of section `dotted` that are its own: the table at `dotted` without the tables
/// of its own inside it (each of those is read as a section of its own).
pub fn own_table(
    root: &toml::Table,
    dotted: &str,
    file: &str,
) -> Result<Option<toml::Table>, ConfigError> {
    let Some(table) = table_at(root, dotted, file)? else {
        return Ok(None);
    };
    // A child must be a table: `[actuator] mavlink = 3` is refused as `[actuator.mavlink]`.
    for (key, value) in table {
        if is_child(dotted, key) && !value.is_table() {
            return Err(ConfigError::new(
                file,
                format!("[{dotted}.{key}]"),
                format!("must be a table, not {}", value.type_str()),
            ));
        }
    }
    Ok(Some(
        table
            .iter()
            .filter(|(k, _)| !is_child(dotted, k))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect(),
    ))
}
