//! PX4's simulator MAVLink API over one TCP connection (PX4 `SimulatorMavlink.cpp`): the
//! simulator sends HIL_SENSOR (with `fields_updated`), HIL_GPS and HIL_STATE_QUATERNION, the
//! flight stack answers with HIL_ACTUATOR_CONTROLS; in lockstep exactly one per HIL_SENSOR,
//! so the simulator steps only after the controllers ran. The simulator is the TCP server
//! (4560 by default).
//!
//! Unlike [`crate::Link`] this connection is read on the caller's thread with a blocking read:
//! the lockstep loop waits on the socket itself, with no thread hand-off and no polling
//! interval in the step's critical path.

use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader};
use rtflight_config::endpoint::Endpoint;
use std::io::{BufWriter, Write};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

/// One simulator connection, as either end.
pub struct SimConnection {
    reader: MavlinkReader<TcpStream>,
    writer: BufWriter<TcpStream>,
    header: MavHeader,
    peer: std::net::SocketAddr,
    read_timeout: Option<Duration>,
    /// Frames that arrived but did not decode.
    pub parse_errors: u64,
    /// Messages sent.
    pub sent: u64,
    /// Messages received.
    pub received: u64,
}

/// What a read brought.
#[derive(Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "the message is the common case; boxing it would allocate on every step"
)]
pub enum Received {
    /// A message.
    Message(MavHeader, MavMessage),
    /// Nothing within the timeout.
    Timeout,
    /// The peer closed the connection or it broke.
    Closed(String),
}

impl SimConnection {
    /// Connects to (`tcpout`) or waits for one client on (`tcpin`) `endpoint`, giving up after
    /// `timeout` or when `keep_going` says so (it is asked every 20 ms).
    pub fn open(
        endpoint: &Endpoint,
        system_id: u8,
        component_id: u8,
        timeout: Duration,
        mut keep_going: impl FnMut() -> bool,
    ) -> Result<Self, String> {
        let deadline = Instant::now() + timeout;
        let stream = match endpoint {
            Endpoint::TcpOut(addr) => loop {
                match TcpStream::connect_timeout(addr, Duration::from_millis(200)) {
                    Ok(s) => break s,
                    Err(e) => {
                        if Instant::now() > deadline || !keep_going() {
                            return Err(format!("{endpoint}: cannot connect: {e}"));
                        }
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
            },
            Endpoint::TcpIn(addr) => {
                let listener = TcpListener::bind(addr)
                    .map_err(|e| format!("{endpoint}: cannot listen: {e}"))?;
                listener
                    .set_nonblocking(true)
                    .map_err(|e| format!("{endpoint}: {e}"))?;
                loop {
                    match listener.accept() {
                        Ok((s, _)) => break s,
                        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                            if Instant::now() > deadline || !keep_going() {
                                return Err(format!(
                                    "{endpoint}: no simulator client within {} s",
                                    timeout.as_secs()
                                ));
                            }
                            std::thread::sleep(Duration::from_millis(20));
                        }
                        Err(e) => return Err(format!("{endpoint}: accept: {e}")),
                    }
                }
            }
            other => {
                return Err(format!(
                    "{other}: the simulator protocol runs over TCP (tcpout:HOST:PORT or tcpin:HOST:PORT)"
                ));
            }
        };
        Self::from_stream(stream, system_id, component_id).map_err(|e| format!("{endpoint}: {e}"))
    }

    fn from_stream(stream: TcpStream, system_id: u8, component_id: u8) -> std::io::Result<Self> {
        stream.set_nonblocking(false)?;
        stream.set_nodelay(true)?;
        let peer = stream.peer_addr()?;
        let reader = MavlinkReader::new(stream.try_clone()?);
        Ok(Self {
            reader,
            writer: BufWriter::with_capacity(1024, stream),
            header: MavHeader {
                system_id: u32::from(system_id),
                component_id,
                sequence: 0,
            },
            peer,
            read_timeout: None,
            parse_errors: 0,
            sent: 0,
            received: 0,
        })
    }

    /// The other end.
    pub fn peer(&self) -> std::net::SocketAddr {
        self.peer
    }

    /// Queues `message` (sent with the next [`flush`](Self::flush)).
    pub fn queue(&mut self, message: &MavMessage) -> Result<(), String> {
        self.header.sequence = self.header.sequence.wrapping_add(1);
        mavlink::write_v2_msg(&mut self.writer, self.header, message)
            .map_err(|e| format!("send to {}: {e}", self.peer))?;
        self.sent += 1;
        Ok(())
    }

    /// Sends what was queued, in one write where it fits.
    pub fn flush(&mut self) -> Result<(), String> {
        self.writer
            .flush()
            .map_err(|e| format!("send to {}: {e}", self.peer))
    }

    /// Sends `message` now.
    pub fn send(&mut self, message: &MavMessage) -> Result<(), String> {
        self.queue(message)?;
        self.flush()
    }

    /// The next message if one is already there, without waiting (a socket timeout is
    /// rounded up to the kernel's tick, 4 ms at HZ=250: far too coarse for a step's poll).
    pub fn try_recv(&mut self) -> Received {
        if let Err(e) = self.reader.get_ref().set_nonblocking(true) {
            return Received::Closed(e.to_string());
        }
        let got = self.recv(Duration::from_secs(1));
        if let Err(e) = self.reader.get_ref().set_nonblocking(false) {
            return Received::Closed(e.to_string());
        }
        got
    }

    /// Reads the next message, waiting at most `timeout` (rounded up to the kernel's tick).
    /// Undecodable frames are counted and skipped.
    pub fn recv(&mut self, timeout: Duration) -> Received {
        // One system call less per read when the timeout is the one already set.
        let timeout = timeout.max(Duration::from_micros(1));
        if self.read_timeout != Some(timeout) {
            if let Err(e) = self.reader.get_ref().set_read_timeout(Some(timeout)) {
                return Received::Closed(e.to_string());
            }
            self.read_timeout = Some(timeout);
        }
        loop {
            match self.reader.read_any_message::<MavMessage>() {
                Ok((h, m)) => {
                    self.received += 1;
                    return Received::Message(h, m);
                }
                Err(MessageReadError::Parse(_)) => self.parse_errors += 1,
                Err(MessageReadError::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Received::Timeout;
                }
                Err(MessageReadError::Io(e)) => {
                    return Received::Closed(format!("{}: {e}", self.peer));
                }
            }
        }
    }
}
