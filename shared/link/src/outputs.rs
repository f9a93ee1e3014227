//! The MAVLink output backend: the actuator's outputs as frames on a MAVLink link (the
//! actuator's own, or the board link the `board` sensor source owns: one owner per serial
//! port), carrying either
//! - `hil`: HIL_ACTUATOR_CONTROLS with PX4 SITL's conventions (simulators, HIL rigs), one per
//!   actuator step; or
//! - `rc-override` (experimental): RC_CHANNELS_OVERRIDE in µs to an ArduPilot board whose motor
//!   outputs are RCIN passthrough, at most at `rc_override_hz` (a disarm goes out at once),
//!   and only once the board's parameters passed [`BoardCheck`]; SERVO_OUTPUT_RAW is read back.
//!
//! The disarm decision was taken by the stage (SAFETY-CRITICAL): a disarmed `out` is sent as
//! the disarmed values whatever the protocol.

use crate::board::{BoardCheck, Verdict, servo_raw};
use crate::{Link, LinkOptions, LinkStats, MavMessage, hil, messages};
use mavlink::MavHeader;
use mavlink::dialects::common::MavType;
use rtflight_config::{OutputLink, OutputProtocol};
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck};

/// The actuator's histogram of the time from a motor_commands sample's publication to the
/// completed write of its frame [ns].
pub const COMMAND_TO_WIRE: &str = "wire.command_to_write";
/// The actuator's histogram of the time from an override's write to the board's
/// SERVO_OUTPUT_RAW reporting those pulse widths [ns] (rc-override only; the board reports at
/// 50 Hz, so up to 20 ms of it is the report's period).
pub const READBACK_RTT: &str = "wire.readback_rtt";

/// The actuator's histograms of frames sent, and frames that could not be sent (link down,
/// write failed), per wall second. Recorded ×1000, so the report's "µs" columns read as
/// frames per second.
pub const FRAMES_SENT_PER_S: &str = "wire.frames_sent_per_s";
/// See [`FRAMES_SENT_PER_S`].
pub const FRAMES_FAILED_PER_S: &str = "wire.frames_failed_per_s";

/// Overrides remembered for the readback match.
const SENT_RING: usize = 16;

struct RcOverride {
    target_system: u8,
    target_component: u8,
    period_ns: u64,
    check: BoardCheck,
    last_sent: Option<(u64, bool)>,
    /// (write time [ns], pulse widths on the motor channels).
    sent: [(u64, [u16; 8]); SENT_RING],
    sent_next: usize,
    reported: bool,
    /// Who prints the verdict.
    owner: &'static str,
}

enum Protocol {
    Hil,
    RcOverride(Box<RcOverride>),
}

/// The MAVLink output backend.
pub struct MavlinkOutputs {
    link: Link,
    channels: Vec<usize>,
    mapping: OutputMappingParams,
    lockstep: bool,
    protocol: Protocol,
    /// Also publish to the built-in plant.
    pub mirror: bool,
}

impl MavlinkOutputs {
    /// Opens the link of `settings` (it connects in the background); `owner` names the
    /// process in what it prints.
    pub fn open(
        settings: &OutputLink,
        mapping: OutputMappingParams,
        lockstep: bool,
        owner: &'static str,
    ) -> Result<Self, String> {
        Self::open_with(settings, mapping, lockstep, owner, |_| {})
    }

    /// [`Self::open`], with the link's options adjusted first (the board source sends as a
    /// component of the vehicle and takes a larger inbox).
    pub fn open_with(
        settings: &OutputLink,
        mapping: OutputMappingParams,
        lockstep: bool,
        owner: &'static str,
        adjust: impl FnOnce(&mut LinkOptions),
    ) -> Result<Self, String> {
        let mut options = LinkOptions::new(settings.system_id, settings.component_id);
        options.mav_type = MavType::MAV_TYPE_SERVO;
        let protocol = match settings.protocol {
            OutputProtocol::Hil => Protocol::Hil,
            OutputProtocol::RcOverride {
                target_system,
                target_component,
                rate_hz,
                max_override_time_s,
            } => {
                if settings.channels.iter().any(|c| *c >= 8) {
                    return Err(
                        "rc-override drives RC channels 1-8 only: map the motors there".to_owned(),
                    );
                }
                // We are the board's ground station.
                options.mav_type = MavType::MAV_TYPE_GCS;
                Protocol::RcOverride(Box::new(RcOverride {
                    target_system,
                    target_component,
                    period_ns: 1_000_000_000 / u64::from(rate_hz.max(1)),
                    check: BoardCheck::new(
                        &settings.channels,
                        settings.system_id,
                        max_override_time_s,
                    ),
                    last_sent: None,
                    sent: [(0, [0; 8]); SENT_RING],
                    sent_next: 0,
                    reported: false,
                    owner,
                }))
            }
        };
        adjust(&mut options);
        Ok(Self {
            link: Link::open(settings.endpoint.clone(), options)?,
            channels: settings.channels.clone(),
            mapping,
            lockstep,
            protocol,
            mirror: settings.mirror,
        })
    }

    /// Takes every message the link received (the actuator's own link): see
    /// [`Self::accept`]. The readback round trip of the last override the board reported.
    pub fn poll(&mut self, wall_ns: u64) -> Option<u64> {
        let mut rtt = None;
        while let Some((header, message)) = self.link.try_recv() {
            rtt = self.accept(&header, &message, wall_ns).or(rtt);
        }
        rtt
    }

    /// Takes one message the board sent at `wall_ns` (its parameters for the rc-override
    /// check; SERVO_OUTPUT_RAW for the readback): the round trip [ns] when it shows an
    /// override we sent.
    pub fn accept(
        &mut self,
        header: &MavHeader,
        message: &MavMessage,
        wall_ns: u64,
    ) -> Option<u64> {
        let Protocol::RcOverride(rc) = &mut self.protocol else {
            return None;
        };
        if u32::from(rc.target_system) != header.system_id {
            return None;
        }
        match message {
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                let reported: [u16; 8] =
                    core::array::from_fn(|i| self.channels.get(i).map_or(0, |c| servo_raw(s, *c)));
                // The oldest override these outputs show.
                let i = (0..SENT_RING)
                    .map(|k| (rc.sent_next + k) % SENT_RING)
                    .find(|i| rc.sent[*i].0 != 0 && rc.sent[*i].1 == reported)?;
                let rtt = wall_ns.saturating_sub(rc.sent[i].0);
                rc.sent.iter_mut().for_each(|e| e.0 = 0);
                Some(rtt)
            }
            other => {
                rc.check.accept(other);
                None
            }
        }
    }

    /// Sends `out`, computed at the stage's `time_ns` (the step's sensor time in lockstep,
    /// CLOCK_MONOTONIC in real time); `wall_ns` is CLOCK_MONOTONIC now. `true` when a frame
    /// was written (rc-override sends at its own rate, and nothing before the board passed
    /// its check).
    pub fn send(&mut self, out: &ActuatorOutputs, time_ns: u64, wall_ns: u64) -> bool {
        self.link.set_heartbeat(out.armed, 0);
        match &mut self.protocol {
            Protocol::Hil => self.link.send(&hil::actuator_controls(
                time_ns / 1000,
                out,
                &self.mapping,
                &self.channels,
                self.lockstep,
            )),
            Protocol::RcOverride(rc) => {
                rc_override(&self.link, rc, out, &self.mapping, &self.channels, wall_ns)
            }
        }
    }

    /// The link the frames go on (the board source reads the board's stream from it).
    pub fn link(&self) -> &Link {
        &self.link
    }

    /// Best effort at shutdown: the disarmed values once more (not for a lockstep simulator,
    /// which takes exactly one frame per step).
    pub fn send_disarmed(&mut self, wall_ns: u64) {
        if self.lockstep && matches!(self.protocol, Protocol::Hil) {
            return;
        }
        let disarmed = ActuatorOutputs {
            armed: false,
            failsafe: false,
            pwm_us: [self.mapping.pwm_disarmed; rtflight_laws::model::MAX_ROTORS],
            count: self.channels.len() as u8,
        };
        if let Protocol::RcOverride(rc) = &mut self.protocol {
            rc.last_sent = None;
        }
        self.send(&disarmed, wall_ns, wall_ns);
    }

    /// The backend's arming check: nothing may arm while the link is down, while the board
    /// has not answered the rc-override checks, or once it failed them (the reason was
    /// printed when it did).
    pub fn arming_check(&self) -> ArmingCheck {
        let board = match &self.protocol {
            Protocol::Hil => ArmingCheck::Pass,
            Protocol::RcOverride(rc) => match rc.check.verdict() {
                Verdict::Safe => ArmingCheck::Pass,
                Verdict::Pending => ArmingCheck::OutputsNotConnected,
                Verdict::Refused(_) if !rc.check.answered() => ArmingCheck::OutputsNotConnected,
                Verdict::Refused(_) => ArmingCheck::OutputsRefused,
            },
        };
        match board {
            ArmingCheck::Pass if !self.link.is_open() => ArmingCheck::OutputsNotConnected,
            other => other,
        }
    }

    /// The link's counters.
    pub fn stats(&self) -> LinkStats {
        self.link.stats()
    }

    /// Why the link last broke or could not open, if it did.
    pub fn last_error(&self) -> Option<String> {
        self.link.last_error()
    }

    /// Where the link goes.
    pub fn describe(&self) -> String {
        self.link.endpoint().to_string()
    }
}

/// One actuator step of the rc-override protocol (what the board said was taken by
/// [`MavlinkOutputs::accept`]): the check's requests, then an override when one is due.
fn rc_override(
    link: &Link,
    rc: &mut RcOverride,
    out: &ActuatorOutputs,
    mapping: &OutputMappingParams,
    channels: &[usize],
    wall_ns: u64,
) -> bool {
    rc.check.tick();
    for request in rc.check.requests(rc.target_system, rc.target_component) {
        link.send(&request);
    }
    match rc.check.verdict() {
        Verdict::Safe => {}
        Verdict::Pending => return false,
        Verdict::Refused(why) => {
            if !rc.reported {
                rc.reported = true;
                eprintln!(
                    "{}: refusing to drive the board's outputs over RC_CHANNELS_OVERRIDE:\n  {}",
                    rc.owner,
                    why.join("\n  ")
                );
            }
            return false;
        }
    }
    if !rc.reported {
        rc.reported = true;
        eprintln!(
            "{}: the board's parameters make its outputs safe to drive (RCIN passthrough, short override time, our GCS id)",
            rc.owner
        );
    }
    // SAFETY-CRITICAL: armed only as the stage decided; otherwise the disarmed value.
    let mut pwm = [0u16; 8];
    for (motor, channel) in channels.iter().enumerate() {
        if let Some(p) = pwm.get_mut(*channel) {
            *p = if out.armed {
                out.pwm_us
                    .get(motor)
                    .copied()
                    .unwrap_or(mapping.pwm_disarmed)
            } else {
                mapping.pwm_disarmed
            };
        }
    }
    let due = rc
        .last_sent
        .is_none_or(|(t, armed)| armed != out.armed || wall_ns.saturating_sub(t) >= rc.period_ns);
    if !due {
        return false;
    }
    // Only the motor channels; every other channel is left to the radio.
    let mut values = [u16::MAX; 8];
    for c in channels {
        if let (Some(v), Some(p)) = (values.get_mut(*c), pwm.get(*c)) {
            *v = *p;
        }
    }
    let wrote = link.send(&messages::rc_channels_override(
        rc.target_system,
        rc.target_component,
        &values,
    ));
    if wrote {
        rc.last_sent = Some((wall_ns, out.armed));
        let motor_pwm: [u16; 8] = core::array::from_fn(|i| {
            channels
                .get(i)
                .and_then(|c| pwm.get(*c))
                .copied()
                .unwrap_or(0)
        });
        rc.sent[rc.sent_next] = (wall_ns, motor_pwm);
        rc.sent_next = (rc.sent_next + 1) % SENT_RING;
    }
    wrote
}
