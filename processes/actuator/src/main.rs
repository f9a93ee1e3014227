//! rtflight-actuator: the output stage. Enforces disarmed outputs (SAFETY-CRITICAL), maps
//! motor commands to pulse widths and fails safe on stale commands. The outputs go to the
//! built-in plant (`actuator_outputs`) or over MAVLink (`[actuator] backend = "mavlink"`,
//! HIL_ACTUATOR_CONTROLS; with `mirror`, to both). A MAVLink backend that is not connected,
//! or whose board refuses to be driven, is an arming check that fails.

use rtflight_config::OutputLink;
use rtflight_config::Standby;
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::Stage;
use rtflight_laws::stages::actuator::{ActuatorInputs, ActuatorStage};
use rtflight_link::outputs::{self, MavlinkOutputs};
use rtflight_msg as msg;
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::supervision::Instance;
use rtflight_runtime::{InputPort, Mode, RunOptions, StartError};
use std::process::ExitCode;
use std::time::Duration;

/// The actuator's histogram of a standby's link hand-over: from its first step as the
/// current instance to its link open [ns].
const LINK_TAKEOVER: &str = "link.takeover";

/// How long a failed open waits before the next try [ns].
const REOPEN_NS: u64 = 1_000_000_000;

/// An opened link, and how long the open took [ns].
struct Opened {
    link: MavlinkOutputs,
    took_ns: u64,
}

/// The link of an actuator with an active standby, not open yet: it opens on the first step
/// this process is the current instance.
struct LinkTakeover {
    settings: OutputLink,
    was_standby: bool,
    failed_at: Option<u64>,
}

impl LinkTakeover {
    fn new(settings: OutputLink) -> Self {
        Self {
            settings,
            was_standby: false,
            failed_at: None,
        }
    }

    /// Opens the link once `instance` is the current one (a failed open is tried again a
    /// second later); `None` until then.
    fn step(
        &mut self,
        instance: Instance,
        open: &impl Fn(&OutputLink) -> Result<MavlinkOutputs, String>,
    ) -> Option<Opened> {
        match instance {
            Instance::Standby => self.was_standby = true,
            Instance::Unknown => {}
            Instance::Current => {
                let now = monotonic_ns();
                if self
                    .failed_at
                    .is_some_and(|t| now.saturating_sub(t) < REOPEN_NS)
                {
                    return None;
                }
                match open(&self.settings) {
                    Ok(link) => {
                        let took_ns = monotonic_ns().saturating_sub(now);
                        if self.was_standby {
                            eprintln!(
                                "rtflight-actuator: the standby took over the MAVLink outputs on {} (opened in {:.2} ms)",
                                link.describe(),
                                took_ns as f64 * 1e-6
                            );
                        }
                        return Some(Opened { link, took_ns });
                    }
                    Err(reason) => {
                        if self.failed_at.is_none() {
                            eprintln!(
                                "rtflight-actuator: the MAVLink output link does not open: {reason}; trying again every second"
                            );
                        }
                        self.failed_at = Some(now);
                    }
                }
            }
        }
        None
    }
}

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Actuator, |p| {
        let motors = p.input::<msg::MotorCommands>()?;
        let status = p.input::<msg::VehicleStatus>()?;
        let outputs = p.output::<msg::ActuatorOutputs>()?;
        let channels = p.params.geometry.rotors().len();
        let mut stage = ActuatorStage::new(p.params.actuator, channels);
        // With the board as the sensor source, its link is the one to the board: the source
        // owns the port and carries the frames; the actuator feeds it over iceoryx2.
        let settings = p
            .config
            .output_link()?
            .filter(|_| !p.config.outputs_on_board_link());
        // Stateless: a restart (or a spare's activation) only waits here.
        p.restore(&mut stage)?;
        let (mapping, lockstep) = (p.params.actuator.mapping, p.mode == Mode::Lockstep);
        let open =
            |settings: &_| MavlinkOutputs::open(settings, mapping, lockstep, "rtflight-actuator");
        // With an active standby, exactly one instance drives the link — the current one —
        // and the standby opens it when it takes over (its first step as the current one).
        let standby = p.config.supervision(Role::Actuator).standby == Standby::Active;
        let mut takeover = settings.clone().filter(|_| standby).map(LinkTakeover::new);
        // Otherwise the link opens only now: a spare standing by must not hold the serial
        // port or the peer's one TCP connection (the peer would talk to a process that sends
        // nothing).
        let mut link = match settings.filter(|_| !standby) {
            Some(settings) => Some(open(&settings).map_err(|reason| StartError::Link {
                what: "the MAVLink output link",
                reason,
            })?),
            None => None,
        };
        // The iio source drives nothing, but holds its at-rest checks and the gyro's
        // re-estimation to a disarmed vehicle: it reads the armed state from the outputs.
        let to_plant = link.as_ref().is_none_or(|l| l.mirror)
            || p.config.sensor_source() == Ok(rtflight_config::SensorSource::Iio);
        // Until the commander's status reaches a restarted process, the safety registers:
        // a restart never disarms a flying vehicle.
        let registers = p.registers_status();
        // The stage ages the motor commands itself (hold for command_timeout_ms, then disarmed
        // outputs), so it reads them whatever their age. In real time it wakes at least every
        // 10 ms, so stale commands fail safe without a trigger (in lockstep the step clocks it
        // while the motor commands' producer is down).
        let options = RunOptions {
            idle_after: Some(Duration::from_millis(10)),
            histograms: &[
                outputs::COMMAND_TO_WIRE,
                outputs::READBACK_RTT,
                outputs::FRAMES_SENT_PER_S,
                outputs::FRAMES_FAILED_PER_S,
                LINK_TAKEOVER,
            ],
        };
        // Frames per wall second, sent and failed: (second started, counters then).
        let mut second: Option<(u64, u64, u64)> = None;
        let result = p.run(options, |s| {
            // SAFETY-CRITICAL: when the supervisor has given up on the commander nobody can
            // land and disarm the vehicle; the outputs go to their disarmed values.
            let status = if s.supervision.disarm {
                None
            } else {
                status.sample_any_age().or(registers)
            };
            let out = stage.step(&ActuatorInputs {
                now_ns: s.now_ns,
                motors: motors.sample_any_age(),
                status,
            });
            if let Some(t) = takeover.as_mut() {
                if let Some(opened) = t.step(s.supervision.instance, &open) {
                    s.record(4, opened.took_ns);
                    link = Some(opened.link);
                    takeover = None;
                } else {
                    // SAFETY-CRITICAL: no link of its own yet (the standby, or an open that
                    // failed): this instance cannot have the vehicle armed on its account.
                    s.arming_check(rtflight_laws::stages::ArmingCheck::OutputsNotConnected);
                }
            }
            if let Some(l) = link.as_mut() {
                let readback_rtt = l.poll(monotonic_ns());
                let wrote = l.send(&out, s.now_ns, monotonic_ns());
                // SAFETY-CRITICAL: a board that is absent or refuses our frames blocks arming.
                s.arming_check(l.arming_check());
                if wrote
                    && !s.idle
                    && let Some(h) = motors.latest_header()
                {
                    // From the motor_commands sample's publication to the completed write.
                    s.record(0, monotonic_ns().saturating_sub(h.publish_wall_ns));
                }
                if let Some(rtt) = readback_rtt {
                    s.record(1, rtt);
                }
                let (now, st) = (monotonic_ns(), l.stats());
                match second {
                    Some((since, sent, failed)) if now - since >= 1_000_000_000 => {
                        // ×1000: the report shows values in µs, so its columns read as frames.
                        s.record(2, (st.sent - sent) * 1000);
                        s.record(3, (st.send_failures - failed) * 1000);
                        second = Some((now, st.sent, st.send_failures));
                    }
                    Some(_) => {}
                    None => second = Some((now, st.sent, st.send_failures)),
                }
            }
            if to_plant {
                s.publish(&outputs, &out);
            }
            s.failsafe(msg::FailsafeKind::OutputsDisarmed, out.failsafe);
        });
        if let Some(l) = link.as_mut() {
            l.send_disarmed(monotonic_ns());
            let st = l.stats();
            eprintln!(
                "rtflight-actuator: MAVLink outputs on {}: {} frames sent, {} not sent, {} heartbeats, {} opens{}",
                l.describe(),
                st.sent,
                st.send_failures,
                st.heartbeats_sent,
                st.opens,
                l.last_error()
                    .map_or(String::new(), |e| format!("; last link error: {e}"))
            );
        }
        result
    })
}
