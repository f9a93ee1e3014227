//! systemd's service notification protocol (`sd_notify(3)`), spoken when `NOTIFY_SOCKET` is
//! set: `READY=1` once every process of the stack is up and ready, `WATCHDOG=1` from the
//! supervision loop (so a launcher whose loop hangs is restarted by systemd, which a side
//! thread would hide), `STATUS=` with the flight's state, `STOPPING=1` on shutdown. One
//! datagram per message to the socket systemd named (a path, or `@` for the abstract
//! namespace); nothing is sent without it.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::{Duration, Instant};

/// The variables of the protocol, which only the launcher may use.
pub const ENV: [&str; 3] = ["NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"];

/// The launcher's line to systemd.
pub struct Notifier {
    link: Option<(UnixDatagram, SocketAddr)>,
    /// `WATCHDOG_USEC` for this process: ping at half of it.
    watchdog: Option<Duration>,
    last_ping: Option<Instant>,
    last_status: String,
}

impl Notifier {
    /// From the environment systemd gave the service (`NOTIFY_SOCKET`, `WATCHDOG_USEC`,
    /// `WATCHDOG_PID`); a no-op notifier without them. The stack's children are spawned
    /// without these variables ([`ENV`]), so none of them speaks for the launcher.
    pub fn from_env() -> Self {
        let socket = std::env::var_os("NOTIFY_SOCKET");
        let watchdog_usec = std::env::var("WATCHDOG_USEC").ok();
        let watchdog_pid = std::env::var("WATCHDOG_PID").ok();
        let link = socket.and_then(|s| {
            let addr = address(&s.to_string_lossy())?;
            let sock = UnixDatagram::unbound().ok()?;
            Some((sock, addr))
        });
        let ours = watchdog_pid.is_none_or(|p| p.trim() == std::process::id().to_string());
        let watchdog = watchdog_usec
            .and_then(|u| u.trim().parse::<u64>().ok())
            .filter(|u| *u > 0 && ours)
            .map(Duration::from_micros);
        Self {
            link,
            watchdog,
            last_ping: None,
            last_status: String::new(),
        }
    }

    /// `true` when systemd is listening.
    pub fn active(&self) -> bool {
        self.link.is_some()
    }

    /// The watchdog interval systemd asked for.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    fn send(&self, message: &str) {
        if let Some((sock, addr)) = &self.link {
            // A lost notification is systemd's to time out on: never the flight's problem.
            let _ = sock.send_to_addr(message.as_bytes(), addr);
        }
    }

    /// Every process is up and ready.
    pub fn ready(&mut self, status: &str) {
        self.last_status = status.to_owned();
        self.send(&format!("READY=1\nSTATUS={status}"));
    }

    /// One supervision tick: the watchdog ping when half its interval has passed, and the
    /// status when it changed.
    pub fn tick(&mut self, status: &str) {
        if let Some(interval) = self.watchdog
            && self.last_ping.is_none_or(|t| t.elapsed() >= interval / 2)
        {
            self.send("WATCHDOG=1");
            self.last_ping = Some(Instant::now());
        }
        if status != self.last_status {
            self.last_status = status.to_owned();
            self.send(&format!("STATUS={status}"));
        }
    }

    /// The stack is shutting down.
    pub fn stopping(&mut self, status: &str) {
        self.send(&format!("STOPPING=1\nSTATUS={status}"));
    }
}

/// `NOTIFY_SOCKET`'s address: a path, or `@name` in the abstract namespace.
fn address(socket: &str) -> Option<SocketAddr> {
    if let Some(name) = socket.strip_prefix('@') {
        use std::os::linux::net::SocketAddrExt;
        SocketAddr::from_abstract_name(name.as_bytes()).ok()
    } else if socket.starts_with('/') {
        SocketAddr::from_pathname(socket).ok()
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    fn listening(name: &str) -> (UnixDatagram, Notifier) {
        let path =
            std::env::temp_dir().join(format!("rtflight-notify-{name}-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let server = UnixDatagram::bind(&path).unwrap();
        server
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        let n = Notifier {
            link: Some((
                UnixDatagram::unbound().unwrap(),
                address(path.to_str().unwrap()).unwrap(),
            )),
            watchdog: Some(Duration::from_millis(100)),
            last_ping: None,
            last_status: String::new(),
        };
        (server, n)
    }

    fn next(server: &UnixDatagram) -> String {
        let mut buf = [0u8; 512];
        let n = server.recv(&mut buf).unwrap();
        String::from_utf8_lossy(&buf[..n]).into_owned()
    }

    #[test]
    fn ready_watchdog_status_and_stopping_reach_the_socket() {
        let (server, mut n) = listening("proto");
        n.ready("ready: waiting for a ground station");
        assert_eq!(
            next(&server),
            "READY=1\nSTATUS=ready: waiting for a ground station"
        );
        n.tick("ready: waiting for a ground station");
        assert_eq!(next(&server), "WATCHDOG=1");
        // Within half the interval: no ping; a changed status is sent.
        n.tick("armed");
        assert_eq!(next(&server), "STATUS=armed");
        std::thread::sleep(Duration::from_millis(60));
        n.tick("armed");
        assert_eq!(next(&server), "WATCHDOG=1");
        n.stopping("stopping: SIGTERM");
        assert_eq!(next(&server), "STOPPING=1\nSTATUS=stopping: SIGTERM");
    }

    #[test]
    fn addresses_are_paths_or_abstract_names_and_nothing_else() {
        assert!(address("/run/systemd/notify").is_some());
        assert!(address("@/org/freedesktop/systemd1/notify/123").is_some());
        assert!(address("relative/path").is_none());
        assert!(address("").is_none());
    }

    #[test]
    fn without_systemd_nothing_is_sent_and_nothing_fails() {
        let mut n = Notifier {
            link: None,
            watchdog: None,
            last_ping: None,
            last_status: String::new(),
        };
        assert!(!n.active());
        n.ready("x");
        n.tick("y");
        n.stopping("z");
    }
}
