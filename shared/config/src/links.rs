//! The configuration's links, validated across keys: the MAVLink output backend, the
//! ground-station endpoint's links and the simulator link.

use crate::options::{BoardAutopilot, OutputBackend, OutputProtocolKind, SensorSource};
use crate::{Config, ConfigError, Endpoint};

/// One end of the simulator link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimulatorEnd {
    /// The bridge (the stack's side).
    Bridge,
    /// The simulator serving the API.
    Server,
}

/// What the MAVLink output backend speaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputProtocol {
    /// HIL_ACTUATOR_CONTROLS (simulators, HIL rigs).
    Hil,
    /// RC_CHANNELS_OVERRIDE to an ArduPilot board with RCIN passthrough outputs.
    RcOverride {
        /// The board's system id.
        target_system: u8,
        /// The board's component id.
        target_component: u8,
        /// Override rate [Hz].
        rate_hz: u32,
        /// Longest safe RC_OVERRIDE_TIME [s].
        max_override_time_s: f64,
    },
}

/// ArduPilot's default SYSID_MYGCS (MAV_GCS_SYSID): the only ground station whose
/// RC_CHANNELS_OVERRIDE an unconfigured board obeys.
pub const ARDUPILOT_DEFAULT_GCS_SYSID: u8 = 255;

/// The MAVLink output backend's settings, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLink {
    /// What it speaks.
    pub protocol: OutputProtocol,
    /// Where the link goes.
    pub endpoint: Endpoint,
    /// The vehicle's system id.
    pub system_id: u8,
    /// The actuator's component id.
    pub component_id: u8,
    /// The output channel (0-based) of each motor.
    pub channels: Vec<usize>,
    /// Also feed the built-in plant.
    pub mirror: bool,
}

/// The sensor board's link, validated ([`Config::board_link`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BoardLink {
    /// Where the board is.
    pub endpoint: Endpoint,
    /// Its firmware.
    pub autopilot: BoardAutopilot,
    /// Its system id (ours on the link: we are a component of the same vehicle).
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// The output frames of `[actuator.mavlink]`, on the board's link.
    pub outputs: OutputLink,
}

/// MAV_COMP_ID_ONBOARD_COMPUTER: the board source speaks as the vehicle's companion.
pub const ONBOARD_COMPUTER_COMPONENT: u8 = 191;

/// The ground-station endpoint's validated settings ([`Config::gcs_links`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GcsLinks {
    /// Our system id.
    pub system_id: u8,
    /// The links.
    pub links: Vec<Endpoint>,
    /// System ids allowed to change the vehicle (empty: everyone).
    pub accept_system_ids: Vec<u8>,
    /// MAVLink 2 signing key.
    pub signing_key: Option<[u8; 32]>,
}

/// Reads a signing key file: 32 raw bytes, or 64 hex digits (surrounding whitespace ignored).
pub fn read_signing_key(path: &str) -> Result<[u8; 32], String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() == 32 {
        let mut key = [0u8; 32];
        key.copy_from_slice(&bytes);
        return Ok(key);
    }
    let text = String::from_utf8_lossy(&bytes);
    let hex = text.trim();
    if hex.len() != 64 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!(
            "holds {} bytes: a key is 32 raw bytes or 64 hex digits",
            bytes.len()
        ));
    }
    let mut key = [0u8; 32];
    for (i, k) in key.iter_mut().enumerate() {
        *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
            .map_err(|_| "is not hexadecimal".to_owned())?;
    }
    Ok(key)
}

impl Config {
    /// The address of one end of the simulator link (`[simulator.mavlink] connect` for the
    /// bridge, `serve` for the built-in plant serving the API); both are TCP.
    pub fn simulator_link(&self, end: SimulatorEnd) -> Result<Endpoint, ConfigError> {
        let (key, endpoint) = match end {
            SimulatorEnd::Bridge => ("connect", &self.simulator_mavlink.connect),
            SimulatorEnd::Server => ("serve", &self.simulator_mavlink.serve),
        };
        if !matches!(endpoint, Endpoint::TcpIn(_) | Endpoint::TcpOut(_)) {
            return Err(self.err(
                &format!("[simulator.mavlink] {key}"),
                format!(
                    "= \"{endpoint}\": PX4's simulator protocol is one TCP connection (tcpout:HOST:PORT or tcpin:HOST:PORT)"
                ),
            ));
        }
        Ok(endpoint.clone())
    }

    /// The sensor source, `auto` resolved by the profile, refused when the profile does not
    /// take it.
    pub fn sensor_source(&self) -> Result<SensorSource, ConfigError> {
        let profile = self.stack.profile;
        let source = match self.sensors.source {
            SensorSource::Auto => profile.default_source(),
            other => other,
        };
        if !profile.sources().contains(&source) {
            let takes: Vec<String> = profile
                .sources()
                .iter()
                .map(|s| format!("\"{}\"", s.name()))
                .collect();
            return Err(self.err(
                "[sensors] source",
                format!(
                    "= \"{}\" is not a source of profile \"{}\" (it takes {})",
                    source.name(),
                    profile.name(),
                    takes.join(" or ")
                ),
            ));
        }
        Ok(source)
    }

    /// `true` when the MAVLink output frames travel on the sensor board's link, sent by the
    /// board source (the actuator then feeds it over iceoryx2 and opens no link).
    pub fn outputs_on_board_link(&self) -> bool {
        self.sensor_source() == Ok(SensorSource::Board)
            && self.actuator.backend == OutputBackend::Mavlink
    }

    /// The sensor board's link and the output frames it carries (`[sensors] source =
    /// "board"`).
    pub fn board_link(&self) -> Result<BoardLink, ConfigError> {
        let b = &self.sensors_board;
        let Some(mut outputs) = self.output_link()? else {
            return Err(self.err(
                "[sensors] source",
                "= \"board\" carries the motor outputs on the board's link: it needs [actuator] backend = \"mavlink\"",
            ));
        };
        outputs.endpoint = b.url.clone();
        Ok(BoardLink {
            endpoint: b.url.clone(),
            autopilot: b.autopilot,
            system_id: b.system_id as u8,
            component_id: b.component_id as u8,
            outputs,
        })
    }

    /// The ground-station endpoint's settings, validated: links, accepted system ids, and
    /// the signing key (read from its file).
    pub fn gcs_links(&self) -> Result<GcsLinks, ConfigError> {
        let g = &self.gcs;
        let links = [&g.link_0, &g.link_1, &g.link_2, &g.link_3]
            .into_iter()
            .flatten()
            .cloned()
            .collect();
        let signing_key = if g.signing_key_file.trim().is_empty() {
            None
        } else {
            Some(read_signing_key(g.signing_key_file.trim()).map_err(|e| {
                self.err(
                    "[gcs] signing_key_file",
                    format!("= {:?}: {e}", g.signing_key_file),
                )
            })?)
        };
        Ok(GcsLinks {
            system_id: g.MAV_SYS_ID as u8,
            links,
            // Read in [1, 255].
            accept_system_ids: g.accept_system_ids.0.iter().map(|id| *id as u8).collect(),
            signing_key,
        })
    }

    /// The MAVLink output link, when `[actuator] backend = "mavlink"`: the endpoint and the
    /// output channel (0-based) of each motor.
    pub fn output_link(&self) -> Result<Option<OutputLink>, ConfigError> {
        if self.actuator.backend == OutputBackend::Sim {
            return Ok(None);
        }
        let m = &self.actuator_mavlink;
        let protocol = match m.protocol {
            OutputProtocolKind::Hil => OutputProtocol::Hil,
            OutputProtocolKind::RcOverride => OutputProtocol::RcOverride {
                target_system: m.target_system as u8,
                target_component: m.target_component as u8,
                rate_hz: m.rc_override_hz,
                max_override_time_s: m.max_override_time_s,
            },
        };
        let motors = self.mixer.rotors.len();
        // Read in [1, MAX_OUTPUT_CHANNELS].
        let channels: Vec<usize> = if m.channels.0.is_empty() {
            (0..motors).collect()
        } else {
            m.channels.0.iter().map(|c| *c as usize - 1).collect()
        };
        if channels.len() != motors {
            return Err(self.err(
                "[actuator.mavlink] channels",
                format!(
                    "= {} names {} channels for {motors} motors",
                    crate::params::ParamValue::toml_text(&m.channels),
                    channels.len()
                ),
            ));
        }
        let mut seen = channels.clone();
        seen.sort_unstable();
        seen.dedup();
        if seen.len() != channels.len() {
            return Err(self.err(
                "[actuator.mavlink] channels",
                format!(
                    "= {} names a channel twice",
                    crate::params::ParamValue::toml_text(&m.channels)
                ),
            ));
        }
        let system_id = match (m.system_id, m.protocol) {
            (0, OutputProtocolKind::Hil) => self.gcs.MAV_SYS_ID as u8,
            (0, OutputProtocolKind::RcOverride) => ARDUPILOT_DEFAULT_GCS_SYSID,
            (id, _) => id as u8,
        };
        Ok(Some(OutputLink {
            protocol,
            endpoint: m.url.clone(),
            system_id,
            component_id: m.component_id as u8,
            channels,
            mirror: m.mirror,
        }))
    }
}
