//! The configuration's links, validated across keys: the MAVLink output backend, the
//! ground-station endpoint's links and the simulator link.

use crate::options::{BoardAutopilot, GpsSource, OutputBackend, OutputProtocolKind, SensorSource};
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

    /// Where the GPS fixes come from, resolved against the sensor source: the board's own
    /// or gpsd for "board", gpsd for "iio"; the plant and a simulator bring their own
    /// ([`GpsSource::Auto`]).
    pub fn gps_source(&self) -> Result<GpsSource, ConfigError> {
        let sensors = self.sensor_source()?;
        let chosen = self.sensors_gps.source;
        match (sensors, chosen) {
            (SensorSource::Board, GpsSource::Auto | GpsSource::Board) => Ok(GpsSource::Board),
            (SensorSource::Board | SensorSource::Iio, GpsSource::Gpsd)
            | (SensorSource::Iio, GpsSource::Auto) => Ok(GpsSource::Gpsd),
            (SensorSource::Iio, GpsSource::Board) => Err(self.err(
                "[sensors.gps] source",
                "= \"board\": the iio source reads no board; its GPS comes from gpsd (\"gpsd\" or \"auto\")",
            )),
            (_, GpsSource::Auto) => Ok(GpsSource::Auto),
            (other, _) => Err(self.err(
                "[sensors.gps] source",
                format!(
                    "= \"{}\" is for the \"board\" and \"iio\" sensor sources; source \"{}\" brings its own GPS (leave it \"auto\")",
                    chosen.name(),
                    other.name()
                ),
            )),
        }
    }

    /// gpsd's address (`[sensors.gps] gpsd`), HOST:PORT.
    pub fn gpsd_address(&self) -> Result<String, ConfigError> {
        host_port(&self.sensors_gps.gpsd).map_err(|why| {
            self.err(
                "[sensors.gps] gpsd",
                format!("= {:?}: {why}", self.sensors_gps.gpsd),
            )
        })
    }

    /// Where the stand-in receiver serves gpsd (`[sensors.gps] serve`), HOST:PORT.
    pub fn gps_serve_address(&self) -> Result<String, ConfigError> {
        host_port(&self.sensors_gps.serve).map_err(|why| {
            self.err(
                "[sensors.gps] serve",
                format!("= {:?}: {why}", self.sensors_gps.serve),
            )
        })
    }

    /// The IIO devices' names, each set (`[sensors.iio]`).
    pub fn iio_devices(&self) -> Result<IioDevices, ConfigError> {
        let i = &self.sensors_iio;
        for (key, value) in [
            ("imu", &i.imu),
            ("baro", &i.baro),
            ("mag", &i.mag),
            ("sysfs", &i.sysfs),
            ("dev", &i.dev),
        ] {
            if value.trim().is_empty() {
                return Err(self.err(
                    &format!("[sensors.iio] {key}"),
                    "is empty: the iio source needs an IMU, a barometer and a magnetometer, each by its IIO name",
                ));
            }
        }
        Ok(IioDevices {
            sysfs: i.sysfs.trim().into(),
            dev: i.dev.trim().into(),
            imu: i.imu.trim().to_owned(),
            baro: i.baro.trim().to_owned(),
            mag: i.mag.trim().to_owned(),
            trigger: i.trigger.trim().to_owned(),
            baro_hz: i.baro_hz,
            mag_hz: i.mag_hz,
        })
    }

    /// `[sensors.calibration] SENS_BOARD_ROT`, refused when PX4 has no such rotation.
    pub fn board_rotation_enum(&self) -> Result<u8, ConfigError> {
        let r = self.sensors_calibration.SENS_BOARD_ROT;
        rtflight_laws::calibration::Rotation::from_px4(r)
            .map(|_| r as u8)
            .ok_or_else(|| {
                self.err(
                    "[sensors.calibration] SENS_BOARD_ROT",
                    format!("= {r} is not one of PX4's rotations (0 to 40)"),
                )
            })
    }

    /// The corrections the board and iio sources apply (`[sensors.calibration]`).
    pub fn sensor_calibration(
        &self,
    ) -> Result<rtflight_laws::calibration::SensorCalibration, ConfigError> {
        use rtflight_laws::calibration::{Rotation, SensorCalibration};
        use rtflight_laws::math::Vec3;
        let c = &self.sensors_calibration;
        self.board_rotation_enum()?;
        let rotation = Rotation::board(
            c.SENS_BOARD_ROT,
            c.SENS_BOARD_X_OFF,
            c.SENS_BOARD_Y_OFF,
            c.SENS_BOARD_Z_OFF,
        )
        .map_or_else(rtflight_laws::math::Mat3::identity, |r| r.0);
        Ok(SensorCalibration {
            rotation,
            gyro_offset: Vec3::new(c.CAL_GYRO0_XOFF, c.CAL_GYRO0_YOFF, c.CAL_GYRO0_ZOFF),
            accel_offset: Vec3::new(c.CAL_ACC0_XOFF, c.CAL_ACC0_YOFF, c.CAL_ACC0_ZOFF),
            accel_scale: Vec3::new(c.CAL_ACC0_XSCALE, c.CAL_ACC0_YSCALE, c.CAL_ACC0_ZSCALE),
            mag_offset: Vec3::new(c.CAL_MAG0_XOFF, c.CAL_MAG0_YOFF, c.CAL_MAG0_ZOFF),
            mag_soft_iron: SensorCalibration::soft_iron(
                Vec3::new(c.CAL_MAG0_XSCALE, c.CAL_MAG0_YSCALE, c.CAL_MAG0_ZSCALE),
                c.CAL_MAG0_XODIAG,
                c.CAL_MAG0_YODIAG,
                c.CAL_MAG0_ZODIAG,
            ),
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

/// The IIO devices the iio source reads (`[sensors.iio]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IioDevices {
    /// The devices' sysfs directory.
    pub sysfs: std::path::PathBuf,
    /// Where their character nodes are.
    pub dev: std::path::PathBuf,
    /// The IMU's name.
    pub imu: String,
    /// The barometer's name.
    pub baro: String,
    /// The magnetometer's name.
    pub mag: String,
    /// The IMU's trigger; empty: as it is.
    pub trigger: String,
    /// Barometer reads per second.
    pub baro_hz: u32,
    /// Magnetometer reads per second.
    pub mag_hz: u32,
}

/// `HOST:PORT`, checked (a name or an address, and a port number).
fn host_port(text: &str) -> Result<String, String> {
    let t = text.trim();
    let (host, port) = t
        .rsplit_once(':')
        .ok_or_else(|| "is not HOST:PORT".to_owned())?;
    if host.is_empty() {
        return Err("has no host".to_owned());
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(t.to_owned()),
        _ => Err(format!("port {port:?} is not a port number")),
    }
}
