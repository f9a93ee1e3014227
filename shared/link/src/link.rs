//! A MAVLink link that keeps itself up: a thread of its own opens the connection, reopens it
//! with a backoff when it breaks (the `mavlink` crate has none), sends our HEARTBEAT at 1 Hz,
//! judges the peer alive from its HEARTBEATs, and hands received messages over through a
//! bounded inbox. It reads event-driven: sockets blocking with a read timeout, a serial port
//! through the port's poll(2) with a short timeout (the thread wakes when bytes arrive, not
//! on a polling period), and reopens a stream whose peer spoke and then fell silent
//! (mavlink-reference.md §1.6). Sending goes straight to the connection from the caller's
//! thread (UDP, TCP and serial writers are separate from the reader), and fails — counted —
//! while the link is down.

use crate::messages;
use mavlink::dialects::common::{MavAutopilot, MavMessage, MavState, MavType};
use mavlink::error::MessageReadError;
use mavlink::{Connectable, MavConnection, MavHeader, TcpConfig};
use rtflight_config::endpoint::Endpoint;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

type Connection = mavlink::Connection<MavMessage>;

/// Longest a blocking socket read waits before the link thread looks at its heartbeat and
/// the stop request.
const READ_WAIT: Duration = Duration::from_millis(50);
/// Longest a serial read waits in poll(2) (and a write for room in a full port): short, as a
/// write from the caller's thread waits this long for a peer that stopped reading.
const SERIAL_WAIT: Duration = Duration::from_millis(5);
/// How long a `tcpout` link tries one connection.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);

/// The incompatibility flag of a signed MAVLink 2 frame.
const SIGNED_FRAME: u8 = 0x01;

/// How a link identifies itself and watches its peer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkOptions {
    /// Our system id (the vehicle's).
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// What our HEARTBEAT says we are.
    pub mav_type: MavType,
    /// The autopilot our HEARTBEAT names.
    pub autopilot: MavAutopilot,
    /// Our HEARTBEAT period (PX4 and ArduPilot: 1 Hz).
    pub heartbeat_period: Duration,
    /// No HEARTBEAT from the peer for this long: the peer is gone (a silent stream is
    /// reopened).
    pub peer_timeout: Duration,
    /// Messages the inbox holds before newer ones are dropped (counted).
    pub inbox: usize,
    /// First delay before reopening a broken link; it doubles up to `max_backoff`.
    pub backoff: Duration,
    /// Longest delay between two attempts to open.
    pub max_backoff: Duration,
    /// Send our HEARTBEAT from the link thread (off when the owner sends its own).
    pub heartbeats: bool,
    /// MAVLink 2 signing: outgoing frames are signed, and unsigned incoming frames are
    /// dropped and counted (mavlink devguide `guide/message_signing.md`).
    pub signing: Option<Signing>,
}

/// A signing key and this link's id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signing {
    /// The 32-byte secret key.
    pub key: [u8; 32],
    /// The link id stamped on our signatures.
    pub link_id: u8,
}

impl LinkOptions {
    /// A link of system `system_id`, component `component_id`, with the usual timing.
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Self {
            system_id,
            component_id,
            mav_type: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            heartbeat_period: Duration::from_secs(1),
            peer_timeout: Duration::from_secs(3),
            inbox: 256,
            backoff: Duration::from_millis(100),
            max_backoff: Duration::from_secs(2),
            heartbeats: true,
            signing: None,
        }
    }
}

/// What a link has done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Messages sent.
    pub sent: u64,
    /// Messages that could not be sent (link down, no peer yet on `udpin`, write error).
    pub send_failures: u64,
    /// Messages received.
    pub received: u64,
    /// Frames that arrived but did not decode (unknown enum value, bad payload).
    pub parse_errors: u64,
    /// Received messages dropped because the inbox was full.
    pub inbox_dropped: u64,
    /// Times the link was opened.
    pub opens: u64,
    /// Failed attempts to open.
    pub open_failures: u64,
    /// HEARTBEATs we sent.
    pub heartbeats_sent: u64,
    /// Unsigned frames dropped on a signed link.
    pub unsigned_dropped: u64,
}

#[derive(Default)]
struct Counters {
    sent: AtomicU64,
    send_failures: AtomicU64,
    received: AtomicU64,
    parse_errors: AtomicU64,
    inbox_dropped: AtomicU64,
    opens: AtomicU64,
    open_failures: AtomicU64,
    heartbeats_sent: AtomicU64,
    unsigned_dropped: AtomicU64,
}

struct Shared {
    /// The open connection and its generation (one per open).
    connection: Mutex<Option<(u64, Arc<Connection>)>>,
    stop: AtomicBool,
    /// The generation of the connection a send found broken (0: none). A failed write on
    /// an older connection, racing a reopen, must not break the new one.
    broken: AtomicU64,
    counters: Counters,
    /// When the peer's last HEARTBEAT arrived, as nanoseconds since `epoch` + 1 (0: never).
    peer_heartbeat_ns: AtomicU64,
    epoch: Instant,
    armed: AtomicBool,
    custom_mode: AtomicU32,
    last_error: Mutex<Option<String>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned lock only means another thread panicked while holding it; the data (an
    // optional connection or error text) is still consistent.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A MAVLink link kept up by its own thread.
pub struct Link {
    endpoint: Endpoint,
    options: LinkOptions,
    shared: Arc<Shared>,
    inbox: Receiver<(MavHeader, MavMessage)>,
    thread: Option<JoinHandle<()>>,
}

impl Link {
    /// Starts keeping a link to `endpoint` up (it opens in the background; a peer that is
    /// not there yet is waited for, with the backoff).
    pub fn open(endpoint: Endpoint, options: LinkOptions) -> Result<Self, String> {
        let shared = Arc::new(Shared {
            connection: Mutex::new(None),
            stop: AtomicBool::new(false),
            broken: AtomicU64::new(0),
            counters: Counters::default(),
            peer_heartbeat_ns: AtomicU64::new(0),
            epoch: Instant::now(),
            armed: AtomicBool::new(false),
            custom_mode: AtomicU32::new(0),
            last_error: Mutex::new(None),
        });
        let (to_inbox, inbox) = sync_channel(options.inbox.max(1));
        let thread = {
            let shared = shared.clone();
            let target = endpoint.clone();
            std::thread::Builder::new()
                .name("mavlink-link".into())
                .spawn(move || keep_up(&target, &options, &shared, &to_inbox))
                .map_err(|e| format!("{endpoint}: cannot start the link thread: {e}"))?
        };
        Ok(Self {
            endpoint,
            options,
            shared,
            inbox,
            thread: Some(thread),
        })
    }

    /// Where it goes.
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// `true` while the connection is open.
    pub fn is_open(&self) -> bool {
        lock(&self.shared.connection).is_some()
    }

    /// `true` if the peer's last HEARTBEAT is younger than the peer timeout.
    pub fn peer_alive(&self) -> bool {
        let at = self.shared.peer_heartbeat_ns.load(Ordering::Acquire);
        at != 0 && {
            let now = self.shared.epoch.elapsed().as_nanos() as u64 + 1;
            now.saturating_sub(at) <= self.options.peer_timeout.as_nanos() as u64
        }
    }

    /// Sends `message` now, from the caller's thread; `false` (counted) if it could not be
    /// sent.
    pub fn send(&self, message: &MavMessage) -> bool {
        let connection = lock(&self.shared.connection).clone();
        let ok = connection.is_some_and(|(generation, c)| {
            send_on(&c, generation, &self.options, message, &self.shared)
        });
        if ok {
            self.shared.counters.sent.fetch_add(1, Ordering::Relaxed);
        } else {
            self.shared
                .counters
                .send_failures
                .fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// What our HEARTBEAT says: armed, and the custom mode.
    pub fn set_heartbeat(&self, armed: bool, custom_mode: u32) {
        self.shared.armed.store(armed, Ordering::Relaxed);
        self.shared
            .custom_mode
            .store(custom_mode, Ordering::Relaxed);
    }

    /// The next received message, if any (never blocks).
    pub fn try_recv(&self) -> Option<(MavHeader, MavMessage)> {
        self.inbox.try_recv().ok()
    }

    /// The next received message, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<(MavHeader, MavMessage)> {
        self.inbox.recv_timeout(timeout).ok()
    }

    /// The counters.
    pub fn stats(&self) -> LinkStats {
        let c = &self.shared.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LinkStats {
            sent: get(&c.sent),
            send_failures: get(&c.send_failures),
            received: get(&c.received),
            parse_errors: get(&c.parse_errors),
            inbox_dropped: get(&c.inbox_dropped),
            opens: get(&c.opens),
            open_failures: get(&c.open_failures),
            heartbeats_sent: get(&c.heartbeats_sent),
            unsigned_dropped: get(&c.unsigned_dropped),
        }
    }

    /// The last reason the link could not be opened or broke, if any.
    pub fn last_error(&self) -> Option<String> {
        lock(&self.shared.last_error).clone()
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn send_on(
    connection: &Connection,
    generation: u64,
    options: &LinkOptions,
    message: &MavMessage,
    shared: &Shared,
) -> bool {
    let header = MavHeader {
        system_id: u32::from(options.system_id),
        component_id: options.component_id,
        sequence: 0,
    };
    match connection.send(&header, message) {
        // `udpin` before any peer spoke: nothing went out.
        Ok(0) => false,
        Ok(_) => true,
        // A connected datagram socket hears "port unreachable" while nobody listens there
        // (no ground station yet): not sent, and nothing is broken.
        Err(mavlink::error::MessageWriteError::Io(e))
            if e.kind() == std::io::ErrorKind::ConnectionRefused =>
        {
            false
        }
        Err(e) => {
            *lock(&shared.last_error) = Some(format!("send failed: {e}"));
            shared.broken.store(generation, Ordering::Release);
            false
        }
    }
}

/// A received message: counted, the peer's HEARTBEAT (not our own echoed back) marks it
/// alive, and it goes to the inbox (dropped, counted, when the inbox is full).
fn deliver(
    shared: &Shared,
    options: &LinkOptions,
    inbox: &SyncSender<(MavHeader, MavMessage)>,
    header: MavHeader,
    message: MavMessage,
) {
    shared.counters.received.fetch_add(1, Ordering::Relaxed);
    let own = header.system_id == u32::from(options.system_id)
        && header.component_id == options.component_id;
    if matches!(message, MavMessage::HEARTBEAT(_)) && !own {
        shared.peer_heartbeat_ns.store(
            shared.epoch.elapsed().as_nanos() as u64 + 1,
            Ordering::Release,
        );
    }
    if let Err(TrySendError::Full(_)) = inbox.try_send((header, message)) {
        shared
            .counters
            .inbox_dropped
            .fetch_add(1, Ordering::Relaxed);
    }
}

/// The reader of a signed connection: blocking raw reads; unsigned frames are dropped and
/// counted, the rest parsed into the inbox. It ends when the connection fails (a datagram
/// socket never does: the thread then lives as long as the process).
fn spawn_signed_reader(
    connection: &Arc<Connection>,
    generation: u64,
    shared: &Arc<Shared>,
    options: &LinkOptions,
    inbox: &SyncSender<(MavHeader, MavMessage)>,
    stream: bool,
) {
    use mavlink::{MAVLinkMessageRaw, Message};
    let (connection, shared, inbox, options) =
        (connection.clone(), shared.clone(), inbox.clone(), *options);
    let _ = std::thread::Builder::new()
        .name("mavlink-signed".into())
        .spawn(move || {
            while !shared.stop.load(Ordering::Acquire) {
                let raw = match connection.recv_raw() {
                    Ok(MAVLinkMessageRaw::V2(raw)) => raw,
                    Ok(MAVLinkMessageRaw::V1(_)) => {
                        shared
                            .counters
                            .unsigned_dropped
                            .fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    Err(MessageReadError::Parse(_)) => {
                        shared.counters.parse_errors.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    // The socket's read timeout: nothing came, look at the stop request.
                    Err(MessageReadError::Io(e))
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                        ) =>
                    {
                        continue;
                    }
                    Err(e) => {
                        if stream {
                            *lock(&shared.last_error) = Some(format!("read failed: {e}"));
                            shared.broken.store(generation, Ordering::Release);
                            return;
                        }
                        continue;
                    }
                };
                if raw.incompatibility_flags() & SIGNED_FRAME == 0 {
                    shared
                        .counters
                        .unsigned_dropped
                        .fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                let message = match MavMessage::parse(
                    mavlink::MavlinkVersion::V2,
                    raw.message_id(),
                    raw.payload(),
                ) {
                    Ok(m) => m,
                    Err(_) => {
                        shared.counters.parse_errors.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                };
                let header = MavHeader {
                    system_id: raw.system_id(),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                };
                deliver(&shared, &options, &inbox, header, message);
            }
        });
}

/// Sleeps `d`, waking early on a stop request; `false` if stopped.
fn nap(shared: &Shared, d: Duration) -> bool {
    let until = Instant::now() + d;
    while Instant::now() < until {
        if shared.stop.load(Ordering::Acquire) {
            return false;
        }
        std::thread::sleep((until - Instant::now()).min(Duration::from_millis(20)));
    }
    !shared.stop.load(Ordering::Acquire)
}

/// Opens `endpoint` (a `tcpin` endpoint waits for its one client on `listener`, checking for
/// a stop request).
fn connect(
    endpoint: &Endpoint,
    listener: &mut Option<std::net::TcpListener>,
    shared: &Shared,
    signing: Option<Signing>,
) -> std::io::Result<Option<Connection>> {
    let connection = match endpoint {
        Endpoint::TcpIn(addr) => {
            if listener.is_none() {
                let l = std::net::TcpListener::bind(addr)?;
                l.set_nonblocking(true)?;
                *listener = Some(l);
            }
            let Some(l) = listener.as_ref() else {
                return Ok(None);
            };
            let stream = loop {
                match l.accept() {
                    Ok((stream, _)) => break stream,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        if !nap(shared, Duration::from_millis(10)) {
                            return Ok(None);
                        }
                    }
                    Err(e) => return Err(e),
                }
            };
            stream.set_nonblocking(false)?;
            stream.set_nodelay(true)?;
            stream.set_read_timeout(Some(READ_WAIT))?;
            TcpConfig::from_stream(stream)?.connect::<MavMessage>()?
        }
        Endpoint::TcpOut(addr) => {
            let stream = std::net::TcpStream::connect_timeout(addr, CONNECT_TIMEOUT)?;
            stream.set_nodelay(true)?;
            stream.set_read_timeout(Some(READ_WAIT))?;
            TcpConfig::from_stream(stream)?.connect::<MavMessage>()?
        }
        Endpoint::UdpIn(addr) => {
            let socket = std::net::UdpSocket::bind(addr)?;
            socket.set_read_timeout(Some(READ_WAIT))?;
            mavlink::UdpConfig::from_socket(socket, mavlink::UdpMode::Udpin)?
                .connect::<MavMessage>()?
        }
        // Our own socket, so that a link to this machine binds to the loopback interface only
        // (nothing listens beyond localhost unless configured), connected so that only the
        // peer we send to can talk to us.
        Endpoint::UdpOut(addr) => {
            let local: std::net::SocketAddr = if addr.ip().is_loopback() {
                (std::net::Ipv4Addr::LOCALHOST, 0).into()
            } else if addr.is_ipv6() {
                (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
            } else {
                (std::net::Ipv4Addr::UNSPECIFIED, 0).into()
            };
            let socket = std::net::UdpSocket::bind(local)?;
            socket.connect(addr)?;
            socket.set_read_timeout(Some(READ_WAIT))?;
            mavlink::UdpConfig::from_socket(socket, mavlink::UdpMode::Udpout)?
                .connect::<MavMessage>()?
        }
        // The crate's default port timeout is 1 ms; with SERIAL_WAIT the read is a poll(2)
        // that returns as soon as bytes arrive.
        Endpoint::Serial { path, baud } => mavlink::SerialConfig::new(path.clone(), *baud)
            .timeout(SERIAL_WAIT)
            .connect::<MavMessage>()?,
    };
    let mut connection = connection;
    if let Some(signing) = signing {
        // Unsigned frames are let through here and dropped (counted) by the reader; frames
        // with a bad signature never get past the crate.
        connection.setup_signing(Some(mavlink::SigningConfig::new(
            signing.key,
            signing.link_id,
            true,
            true,
        )));
    }
    Ok(Some(connection))
}

/// The link thread: open, serve until broken or silent, back off, open again.
fn keep_up(
    endpoint: &Endpoint,
    options: &LinkOptions,
    shared: &Arc<Shared>,
    inbox: &SyncSender<(MavHeader, MavMessage)>,
) {
    let mut backoff = options.backoff;
    let mut listener = None;
    let mut generation = 0u64;
    // Sockets are read blocking, the kernel waking the thread when a frame arrives (at most
    // READ_WAIT later for the heartbeat and the stop request): no polling, and no toggling
    // of O_NONBLOCK per read (the crate's try_recv). A serial port is read through the
    // crate's try_recv, which on a port is a read waiting in poll(2) up to SERIAL_WAIT (its
    // blocking recv retries timeouts for ever): woken by the bytes, never by a period.
    let serial = matches!(endpoint, Endpoint::Serial { .. });
    while !shared.stop.load(Ordering::Acquire) {
        let connection = match connect(endpoint, &mut listener, shared, options.signing) {
            Ok(Some(c)) => Arc::new(c),
            Ok(None) => return,
            Err(e) => {
                shared
                    .counters
                    .open_failures
                    .fetch_add(1, Ordering::Relaxed);
                *lock(&shared.last_error) = Some(format!("{endpoint}: cannot open: {e}"));
                if !nap(shared, backoff) {
                    return;
                }
                backoff = (backoff * 2).min(options.max_backoff);
                continue;
            }
        };
        backoff = options.backoff;
        shared.counters.opens.fetch_add(1, Ordering::Relaxed);
        generation += 1;
        *lock(&shared.connection) = Some((generation, connection.clone()));
        let mut last_frame = Instant::now();
        // Only a peer that has spoken on this connection can fall silent: an output-only
        // peer (a HIL listener, a logger) never does, and is not reconnected every timeout.
        let mut peer_spoke = false;
        let mut last_heartbeat: Option<Instant> = None;
        if options.signing.is_some() {
            // A signed link needs the raw frame (whether it was signed), which the crate only
            // reads blocking: a reader thread of this connection feeds the inbox.
            spawn_signed_reader(
                &connection,
                generation,
                shared,
                options,
                inbox,
                endpoint.is_stream(),
            );
        }
        loop {
            if shared.stop.load(Ordering::Acquire)
                || shared.broken.load(Ordering::Acquire) == generation
            {
                break;
            }
            if options.heartbeats
                && last_heartbeat.is_none_or(|t| t.elapsed() >= options.heartbeat_period)
            {
                last_heartbeat = Some(Instant::now());
                let hb = messages::heartbeat(
                    options.mav_type,
                    options.autopilot,
                    shared.armed.load(Ordering::Relaxed),
                    shared.custom_mode.load(Ordering::Relaxed),
                    MavState::MAV_STATE_ACTIVE,
                );
                if send_on(&connection, generation, options, &hb, shared) {
                    shared
                        .counters
                        .heartbeats_sent
                        .fetch_add(1, Ordering::Relaxed);
                }
            }
            if options.signing.is_some() {
                if !nap(shared, Duration::from_millis(10)) {
                    break;
                }
                if shared.broken.load(Ordering::Acquire) == generation {
                    break;
                }
                continue;
            }
            let received = if serial {
                connection.try_recv()
            } else {
                connection.recv()
            };
            match received {
                Ok((header, message)) => {
                    last_frame = Instant::now();
                    peer_spoke = true;
                    deliver(shared, options, inbox, header, message);
                }
                Err(MessageReadError::Parse(_)) => {
                    shared.counters.parse_errors.fetch_add(1, Ordering::Relaxed);
                }
                Err(MessageReadError::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                // An empty datagram reads as the end of the stream, and a connected datagram
                // socket hears "port unreachable" while nobody listens: a socket has no end.
                Err(MessageReadError::Io(e))
                    if !endpoint.is_stream()
                        && matches!(
                            e.kind(),
                            std::io::ErrorKind::UnexpectedEof
                                | std::io::ErrorKind::ConnectionRefused
                        ) =>
                {
                    shared.counters.parse_errors.fetch_add(1, Ordering::Relaxed);
                }
                Err(MessageReadError::Io(e)) => {
                    *lock(&shared.last_error) = Some(format!("{endpoint}: {e}"));
                    break;
                }
            }
            // A stream whose peer fell silent is reopened (a dead serial peer or a half-open
            // TCP connection never reports an error of its own).
            if endpoint.is_stream() && peer_spoke && last_frame.elapsed() > options.peer_timeout {
                *lock(&shared.last_error) = Some(format!(
                    "{endpoint}: nothing received for {} ms",
                    options.peer_timeout.as_millis()
                ));
                break;
            }
        }
        *lock(&shared.connection) = None;
        drop(connection);
        if !nap(shared, backoff) {
            return;
        }
    }
}
