//! `rtflight-plant --serve-mavlink tcpin:HOST:PORT`: the built-in plant as a stand-alone
//! simulator on PX4's simulator MAVLink API (what jMAVSim or Gazebo-classic serve to PX4
//! SITL): it waits for one client, then per physics step sends HIL_GPS when a fix is due,
//! HIL_STATE_QUATERNION and HIL_SENSOR (last: it completes the step), and takes
//! HIL_ACTUATOR_CONTROLS back. In lockstep it steps only once the client answered the step's
//! HIL_SENSOR (the controls carry its `time_usec`); in real time it steps on deadlines with
//! the latest controls. It ends when the client goes away.

use clap::Parser;
use rtflight_laws::stages::ActuatorOutputs;
use rtflight_laws::stages::plant::PlantStage;
use rtflight_link::{MavMessage, Received, SimConnection, hil};
use rtflight_runtime::StackArgs;
use rtflight_runtime::clock::{monotonic_ns, sleep_until_ns};
use rtflight_runtime::signals;
use rtflight_runtime::trajectory::TrajectoryWriter;
use std::process::ExitCode;
use std::time::Duration;

/// The serving simulator's command line.
#[derive(Parser, Debug, Clone)]
#[command(about = "rtflight's built-in plant serving PX4's simulator MAVLink API")]
struct ServeArgs {
    /// Serve here (tcpin:HOST:PORT, or tcpout:HOST:PORT to connect to the flight stack);
    /// "config" takes `[simulator.mavlink] serve`.
    #[arg(long)]
    serve_mavlink: String,
    #[command(flatten)]
    stack: StackArgs,
    /// Stop after this much simulated time [s].
    #[arg(long)]
    duration: Option<f64>,
}

/// Runs the serving simulator if the command line asks for it.
pub fn main_if_serving() -> Option<ExitCode> {
    if !std::env::args().any(|a| a == "--serve-mavlink" || a.starts_with("--serve-mavlink=")) {
        return None;
    }
    let args = ServeArgs::parse();
    Some(match serve(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtflight-plant: {e}");
            ExitCode::from(2)
        }
    })
}

/// Motor `i` on channel `i`, as PX4 SITL's simulators expect.
fn in_order(count: usize) -> Vec<usize> {
    (0..count).collect()
}

fn serve(args: &ServeArgs) -> Result<(), String> {
    let mut args = args.clone();
    rtflight_runtime::startup::prepare("rtflight-plant", &mut args.stack);
    let args = &args;
    let flight = args.stack.load().map_err(|e| e.to_string())?;
    let config = &flight.config;
    let params = flight.stack_params().map_err(|e| e.to_string())?;
    let endpoint = if args.serve_mavlink == "config" {
        config
            .simulator_link(rtflight_config::SimulatorEnd::Server)
            .map_err(|e| e.to_string())?
    } else {
        rtflight_link::Endpoint::parse(&args.serve_mavlink)?
    };
    let lockstep = !args.stack.realtime;
    // Lockstep: this world and the bridge in the plant's seat take turns, never run together,
    // so they share the plant's core: a same-core wake-up costs a tenth of a cross-core one on
    // a VM (default.toml), and a step has two of them (sensors out, controls back).
    if lockstep && let Some(core) = config.placement(rtflight_laws::schedule::Role::Plant).core {
        rtflight_runtime::realtime::pin("rtflight-plant", core);
    }
    let schedule = params.schedule;
    let period_ns = schedule.step_period_ns();
    let home = hil::Home::new(
        config.plant.home_lat,
        config.plant.home_lon,
        config.plant.home_alt,
    );
    let channels = in_order(params.plant.vehicle.rotor_count);
    let mapping = params.plant.esc;
    let mut stage = PlantStage::new(schedule, params.plant);
    let mut writer = match args.stack.truth_csv() {
        Some(path) => Some(
            TrajectoryWriter::create_with_period(path, lockstep, period_ns)
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let max_steps = args.duration.map_or(u64::MAX, |d| {
        (d * f64::from(schedule.rates().physics_hz)) as u64
    });
    let timeout = Duration::from_secs(u64::from(config.simulator_mavlink.connect_timeout_s));
    eprintln!("rtflight-plant: serving the simulator API on {endpoint}");
    let mut link = SimConnection::open(&endpoint, 1, 51, timeout, || {
        !signals::stop_requested() && !signals::orphaned()
    })?;
    // PX4's simulators start stepping once the flight stack has spoken.
    let deadline = std::time::Instant::now() + timeout;
    loop {
        match link.recv(Duration::from_millis(50)) {
            Received::Message(..) => break,
            Received::Timeout if std::time::Instant::now() < deadline => {
                if signals::stop_requested() {
                    return Ok(());
                }
            }
            Received::Timeout => return Err(format!("{endpoint}: the client never spoke")),
            Received::Closed(e) => return Err(format!("the client went away: {e}")),
        }
    }
    let mut latest: Option<(u64, ActuatorOutputs)> = None;
    let t0 = monotonic_ns();
    let mut k = 0u64;
    let mut ended = None;
    while k < max_steps && !signals::stop_requested() && ended.is_none() {
        let out = stage.sample(k);
        let time_usec = schedule.time_ns(k) / 1000;
        if let Some(g) = &out.sensors.gps {
            link.queue(&hil::hil_gps(time_usec, g))?;
        }
        link.queue(&hil::hil_state_quaternion(time_usec, &out.truth, &home))?;
        link.queue(&hil::hil_sensor(time_usec, &out.sensors))?;
        if let Err(e) = link.flush() {
            ended = Some(e);
            break;
        }
        if let Some(w) = writer.as_mut() {
            w.push(k, &out.truth);
        }
        // Take what arrived: in lockstep, until the answer to this step.
        let answered =
            |latest: &Option<(u64, ActuatorOutputs)>| latest.is_some_and(|(t, _)| t >= time_usec);
        let deadline = t0 + (k + 1) * period_ns;
        if !lockstep {
            // Real time: step on the deadline (clock_nanosleep, not a socket timeout, which
            // the kernel rounds up to its tick), then take whatever controls arrived.
            while !sleep_until_ns(deadline) && !signals::stop_requested() {}
        }
        loop {
            let got = if lockstep {
                link.recv(Duration::from_millis(50))
            } else {
                link.try_recv()
            };
            match got {
                Received::Message(_, MavMessage::HIL_ACTUATOR_CONTROLS(c)) => {
                    let o = hil::outputs_from_controls(&c.controls, c.mode, &mapping, &channels);
                    latest = Some((c.time_usec, o));
                }
                Received::Message(..) => {}
                Received::Timeout => {
                    if !lockstep {
                        break;
                    }
                }
                Received::Closed(e) => {
                    ended = Some(e);
                    break;
                }
            }
            if signals::stop_requested() || signals::orphaned() {
                break;
            }
            if lockstep && answered(&latest) {
                break;
            }
        }
        let age = latest.map_or(0, |(t, _)| (time_usec.saturating_sub(t) * 1000) / period_ns);
        stage.advance(latest.as_ref().map(|(_, o)| o), age);
        k += 1;
    }
    if let Some(w) = writer.take() {
        w.finish().map_err(|e| e.to_string())?;
    }
    eprintln!(
        "rtflight-plant: served {k} steps to {} ({} messages sent, {} received, {} undecodable){}",
        link.peer(),
        link.sent,
        link.received,
        link.parse_errors,
        ended.map_or(String::new(), |e| format!("; the client went away: {e}"))
    );
    Ok(())
}
