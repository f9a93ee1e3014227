//! `rtflight params export|import`: the configuration's PX4-named parameters as a
//! QGroundControl `.params` file, and such a file back into a TOML configuration.

use clap::{Args, Subcommand};
use rtflight_config::{Config, DEFAULT_CONFIG, DEFAULT_CONFIG_NAME};
use std::path::PathBuf;
use std::process::ExitCode;

/// `rtflight params …`.
#[derive(Subcommand, Debug)]
pub enum ParamsCommand {
    /// Write the configuration's PX4-named parameters as a QGroundControl .params file.
    Export(ExportArgs),
    /// Apply a QGroundControl .params file to a configuration and write the result as a
    /// TOML configuration (the base with the changed values edited in).
    Import(ImportArgs),
}

/// Options of `rtflight params export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The configuration (default: the embedded config/default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where to write the .params file (default: standard output).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Options of `rtflight params import`.
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// The .params file (QGroundControl's tab-separated format).
    pub file: PathBuf,
    /// The configuration the values apply to (default: the embedded config/default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The TOML configuration to write; nothing is written if any line is refused.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs `rtflight params …`.
pub fn run(command: &ParamsCommand) -> Result<ExitCode, String> {
    match command {
        ParamsCommand::Export(args) => export(args),
        ParamsCommand::Import(args) => import(args),
    }
}

/// The base configuration's text and name.
fn base(config: Option<&PathBuf>) -> Result<(String, String), String> {
    match config {
        Some(path) => {
            let name = path.display().to_string();
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
            Ok((text, name))
        }
        None => Ok((DEFAULT_CONFIG.to_owned(), DEFAULT_CONFIG_NAME.to_owned())),
    }
}

fn export(args: &ExportArgs) -> Result<ExitCode, String> {
    let (text, name) = base(args.config.as_ref())?;
    let config = Config::parse(&text, &name).map_err(|e| e.to_string())?;
    // The vehicle's system id (MAV_SYS_ID), the autopilot's component id, as rtflight-gcs
    // presents the vehicle to QGroundControl.
    let system_id = config.gcs.MAV_SYS_ID as u8;
    let params = rtflight_config::write_params(&config.px4_params(), system_id, 1);
    match &args.output {
        Some(path) => {
            std::fs::write(path, params)
                .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
            eprintln!(
                "{}: {} parameters of {name}",
                path.display(),
                config.px4_params().len()
            );
        }
        None => print!("{params}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn import(args: &ImportArgs) -> Result<ExitCode, String> {
    let (base_text, base_name) = base(args.config.as_ref())?;
    let file = args.file.display().to_string();
    let params =
        std::fs::read_to_string(&args.file).map_err(|e| format!("{file}: cannot read: {e}"))?;
    let imported = rtflight_config::import_params(&base_text, &base_name, &params, &file)
        .map_err(|e| format!("{e} (nothing written)"))?;
    let out = &args.output;
    std::fs::write(out, &imported.toml)
        .map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    eprintln!(
        "{}: {} parameter{} changed from {base_name}",
        out.display(),
        imported.changes.len(),
        if imported.changes.len() == 1 { "" } else { "s" }
    );
    for c in &imported.changes {
        eprintln!("  [{}] {} = {} (was {})", c.section, c.name, c.new, c.old);
    }
    Ok(ExitCode::SUCCESS)
}
