//! Where the actuator's outputs go (one process, chosen in config; nothing above the actuator
//! knows which): the built-in plant over iceoryx2, or a MAVLink link carrying
//! HIL_ACTUATOR_CONTROLS with PX4 SITL's conventions (and, with `mirror`, the plant too).

use rtflight_config::OutputLink;
use rtflight_laws::control::output_mapping::OutputMappingParams;
use rtflight_laws::stages::ActuatorOutputs;
use rtflight_link::{Link, LinkOptions, LinkStats, hil};

/// The actuator's histogram of the time from a motor_commands sample's publication to the
/// completed write of its frame [ns].
pub const COMMAND_TO_WIRE: &str = "wire.command_to_write";

/// The MAVLink output backend.
pub struct MavlinkOutputs {
    link: Link,
    channels: Vec<usize>,
    mapping: OutputMappingParams,
    lockstep: bool,
    /// Also publish to the built-in plant.
    pub mirror: bool,
}

impl MavlinkOutputs {
    /// Opens the link of `settings` (it connects in the background).
    pub fn open(
        settings: &OutputLink,
        mapping: OutputMappingParams,
        lockstep: bool,
    ) -> Result<Self, String> {
        let mut options = LinkOptions::new(settings.system_id, settings.component_id);
        options.mav_type = rtflight_link::mavlink::dialects::common::MavType::MAV_TYPE_SERVO;
        Ok(Self {
            link: Link::open(settings.endpoint.clone(), options)?,
            channels: settings.channels.clone(),
            mapping,
            lockstep,
            mirror: settings.mirror,
        })
    }

    /// Sends `out`, computed at the stage's `time_ns` (the step's sensor time in lockstep,
    /// CLOCK_MONOTONIC in real time), as HIL_ACTUATOR_CONTROLS: each
    /// motor's pulse width back to [0, 1] on its channel; all zero, ARMED clear, unless the
    /// outputs are armed (SAFETY-CRITICAL: the disarm decision was taken by the stage).
    pub fn send(&self, out: &ActuatorOutputs, time_ns: u64) -> bool {
        self.link.set_heartbeat(out.armed, 0);
        self.link.send(&hil::actuator_controls(
            time_ns / 1000,
            out,
            &self.mapping,
            &self.channels,
            self.lockstep,
        ))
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
