//! How every process of the stack starts and ends — the stages and the source
//! ([`main_with`]) and the processes beside the loop, the ground-station endpoint and the
//! flight logger ([`auxiliary_main`]) alike: [`prepare`] (signal handlers, parent-death
//! check, iceoryx2's log level), the flight's configuration with every override applied, and
//! one line on stderr and exit status 2 when it fails.

use crate::args::StackArgs;
use crate::error::{ProcessError, StartError};
use crate::process::Process;
use crate::startup::prepare;
use clap::Parser;
use iceoryx2::prelude::*;
use rtflight_config::Flight;
use rtflight_laws::schedule::Role;
use std::process::ExitCode;

/// Runs `body` as the stage or source process of `role`: an error in start-up or in the
/// loop ends the process with one message and exit status 2.
pub fn main_with(role: Role, body: impl FnOnce(Process) -> Result<(), ProcessError>) -> ExitCode {
    let name = format!("rtflight-{role}");
    let result = Process::start(role)
        .map_err(ProcessError::from)
        .and_then(body);
    finish(&name, result)
}

/// The command line of a process beside the loop: the stack's options and its own.
pub trait AuxiliaryArgs: Parser {
    /// The stack's options in it.
    fn stack(&mut self) -> &mut StackArgs;
}

/// A started process beside the loop (the ground-station endpoint, the flight logger).
pub struct Auxiliary<A> {
    /// `rtflight-<name>`.
    pub name: &'static str,
    /// Its command line.
    pub args: A,
    /// What is flown: configuration (every override applied) and mission.
    pub flight: Flight,
    /// Its iceoryx2 node.
    pub node: Node<rtflight_msg::Ipc>,
}

/// Runs `body` as the process `name` beside the loop, started as every process is
/// ([`prepare`], the flight loaded as the stages load it, its node); an error ends it with
/// one message and exit status 2.
pub fn auxiliary_main<A: AuxiliaryArgs>(
    name: &'static str,
    body: impl FnOnce(Auxiliary<A>) -> Result<(), ProcessError>,
) -> ExitCode {
    let start = || -> Result<Auxiliary<A>, StartError> {
        let mut args = A::parse();
        prepare(name, args.stack());
        let flight = args.stack().load()?;
        let node = rtflight_msg::create_node(&flight.config.vehicle.name, name)?;
        Ok(Auxiliary {
            name,
            args,
            flight,
            node,
        })
    };
    let result = start().map_err(ProcessError::from).and_then(body);
    finish(name, result)
}

/// The exit status of a process that ended with `result`.
fn finish(name: &str, result: Result<(), ProcessError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_release() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(2)
        }
    }
}
