//! The command line every process of a stack shares ([`StackArgs`]: what to fly and how),
//! defined once: the launcher takes it from its own command line and hands it on to each
//! child with [`StackArgs::to_args`], and it is the command line's share of a flight's
//! overrides ([`StackArgs::load`]).

use clap::Parser;
use rtflight_config::{ConfigError, Flight, Overrides};
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::named::Named;
use std::path::{Path, PathBuf};

/// The options the launcher and every process share: what to fly and how.
#[derive(clap::Args, Debug, Clone, Default, PartialEq)]
pub struct StackArgs {
    /// Configuration file (default: the embedded x500 configuration).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// Real-time mode: the plant steps on absolute 800 Hz deadlines (default: lockstep).
    #[arg(long)]
    pub realtime: bool,
    /// Thrust-vector → attitude conversion: geometric (PX4) or linearized (paper Eq. 14),
    /// over `[position] attitude_setpoint`.
    #[arg(long, value_parser = AttitudeSetpointConversion::parse_name)]
    pub attitude_setpoint: Option<AttitudeSetpointConversion>,
    /// Write the ground truth of every physics step to this CSV file (the plant writes it).
    #[arg(long, value_name = "FILE")]
    pub truth_csv: Option<PathBuf>,
    /// Fly the mission again after each landing (the operator re-arms and restarts it): the
    /// plant runs on past a completed mission until its step limit (`rtflight bench soak`).
    /// With `--operator gcs` the stack stays up after a landing for the ground station's
    /// next flight (a service: `rtflight service print`).
    #[arg(long)]
    pub repeat_mission: bool,
    /// The former spelling of `--truth-csv`, kept for one release: it read like `[position]
    /// trajectory`, the mission's setpoint generation.
    #[arg(long = "trajectory", value_name = "FILE", hide = true)]
    pub deprecated_trajectory: Option<PathBuf>,
}

/// What a deprecated `--trajectory FILE` is told.
pub const TRAJECTORY_DEPRECATED: &str =
    "--trajectory FILE is deprecated and will be removed: use --truth-csv FILE";

impl StackArgs {
    /// Moves a deprecated `--trajectory FILE` to `--truth-csv`, saying once on stderr (as
    /// `program`) that it is deprecated. Every command calls it right after parsing.
    pub fn settle_deprecated(&mut self, program: &str) {
        if let Some(path) = self.deprecated_trajectory.take() {
            eprintln!("{program}: warning: {TRAJECTORY_DEPRECATED}");
            self.truth_csv.get_or_insert(path);
        }
    }

    /// Where the ground truth goes, by either spelling.
    pub fn truth_csv(&self) -> Option<&Path> {
        self.truth_csv
            .as_deref()
            .or(self.deprecated_trajectory.as_deref())
    }

    /// The command line's overrides of the flight's configuration.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            attitude_setpoint: self.attitude_setpoint,
            ..Overrides::default()
        }
    }

    /// The flight these options name: configuration and mission, with the mission's own
    /// choices and then the command line's applied (the one way in).
    pub fn load(&self) -> Result<Flight, ConfigError> {
        Flight::load(
            self.config.as_deref(),
            self.mission.as_deref(),
            &self.overrides(),
        )
    }

    /// The command-line flags that give a process these options.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(c) = &self.config {
            args.extend(["--config".to_owned(), c.display().to_string()]);
        }
        if let Some(m) = &self.mission {
            args.extend(["--mission".to_owned(), m.display().to_string()]);
        }
        if self.realtime {
            args.push("--realtime".to_owned());
        }
        if let Some(a) = self.attitude_setpoint {
            args.extend(["--attitude-setpoint".to_owned(), a.name().to_owned()]);
        }
        if let Some(t) = self.truth_csv() {
            args.extend(["--truth-csv".to_owned(), t.display().to_string()]);
        }
        if self.repeat_mission {
            args.push("--repeat-mission".to_owned());
        }
        args
    }
}

/// The command line every process accepts.
#[derive(Parser, Debug, Clone, Default)]
#[command(about = "One process of the rtflight stack (normally started by `rtflight fly`)")]
pub struct ProcessArgs {
    /// What to fly and how.
    #[command(flatten)]
    pub stack: StackArgs,
    /// Plant: start without a launcher, as soon as every other role reports ready.
    #[arg(long)]
    pub autostart: bool,
    /// Plant with --autostart: stop after this much simulated time [s].
    #[arg(long)]
    pub duration: Option<f64>,
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    /// What the launcher passes on is what a process parses back: one definition of the
    /// stack's options, whatever is set.
    #[test]
    fn stack_args_survive_the_command_line() {
        let full = StackArgs {
            config: Some(PathBuf::from("/tmp/a config.toml")),
            mission: Some(PathBuf::from("m.plan")),
            realtime: true,
            attitude_setpoint: Some(AttitudeSetpointConversion::Linearized),
            truth_csv: Some(PathBuf::from("t.csv")),
            repeat_mission: true,
            deprecated_trajectory: None,
        };
        for stack in [
            full.clone(),
            StackArgs::default(),
            StackArgs {
                realtime: false,
                ..full
            },
        ] {
            let argv = std::iter::once("rtflight-x".to_owned()).chain(stack.to_args());
            let parsed = ProcessArgs::try_parse_from(argv).unwrap();
            assert_eq!(parsed.stack, stack);
        }
    }

    #[test]
    fn the_deprecated_trajectory_flag_still_names_the_truth_csv_and_is_passed_on_renamed() {
        let mut parsed =
            ProcessArgs::try_parse_from(["rtflight-x", "--trajectory", "old.csv"]).unwrap();
        assert_eq!(parsed.stack.truth_csv(), Some(Path::new("old.csv")));
        assert_eq!(parsed.stack.to_args(), ["--truth-csv", "old.csv"]);
        parsed.stack.settle_deprecated("rtflight-x");
        assert_eq!(parsed.stack.truth_csv, Some(PathBuf::from("old.csv")));
        assert_eq!(parsed.stack.deprecated_trajectory, None);
    }

    #[test]
    fn an_unknown_attitude_setpoint_conversion_is_refused_with_the_spellings() {
        let e = ProcessArgs::try_parse_from(["rtflight-x", "--attitude-setpoint", "exact"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(
                "\"exact\" is not a valid attitude setpoint conversion (expected \"geometric\" or \"linearized\")"
            ),
            "{e}"
        );
    }
}
