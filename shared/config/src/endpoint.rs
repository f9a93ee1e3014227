//! Link addresses (MAVLink links, serial ports, sockets), as the configuration writes them: `serial:/dev/ttyUSB0:921600`,
//! `udpout:127.0.0.1:14550`, `udpin:0.0.0.0:14540`, `tcpout:127.0.0.1:4560`,
//! `tcpin:127.0.0.1:4560` (the spelling of the `mavlink` crate and pymavlink).

use std::fmt;
use std::net::SocketAddr;

/// Where a MAVLink link goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial port, 8N1, no flow control.
    Serial {
        /// Device path (`/dev/ttyUSB0`, or a `socat` pty link).
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// Send to this address from an ephemeral port; replies come back to it.
    UdpOut(SocketAddr),
    /// Listen here; replies go to whoever sent last (nothing can be sent before a peer spoke).
    UdpIn(SocketAddr),
    /// Connect to this TCP server.
    TcpOut(SocketAddr),
    /// Serve here, one client at a time.
    TcpIn(SocketAddr),
}

/// Baud rates a serial link accepts (the standard Linux set above 1200).
pub const BAUD_RATES: [u32; 15] = [
    2400, 4800, 9600, 19200, 38400, 57600, 115_200, 230_400, 460_800, 500_000, 576_000, 921_600,
    1_000_000, 1_500_000, 2_000_000,
];

impl Endpoint {
    /// Parses `address`; the error says what is wrong with it.
    pub fn parse(address: &str) -> Result<Self, String> {
        let bad = |why: &str| {
            format!(
                "{address:?} is not a link address: {why} (expected serial:PATH:BAUD, udpout:IP:PORT, udpin:IP:PORT, tcpout:IP:PORT or tcpin:IP:PORT)"
            )
        };
        let (scheme, rest) = address.split_once(':').ok_or_else(|| bad("no scheme"))?;
        let socket = |rest: &str| -> Result<SocketAddr, String> {
            let rest = rest
                .strip_prefix("localhost:")
                .map_or_else(|| rest.to_owned(), |port| format!("127.0.0.1:{port}"));
            rest.parse::<SocketAddr>()
                .map_err(|_| bad(&format!("{rest:?} is not IP:PORT")))
        };
        match scheme {
            "serial" => {
                let (path, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| bad("a serial link needs PATH:BAUD"))?;
                if path.is_empty() {
                    return Err(bad("the serial device path is empty"));
                }
                let baud: u32 = baud
                    .parse()
                    .map_err(|_| bad(&format!("{baud:?} is not a baud rate")))?;
                if !BAUD_RATES.contains(&baud) {
                    return Err(bad(&format!(
                        "{baud} is not a standard baud rate ({})",
                        BAUD_RATES.map(|b| b.to_string()).join(", ")
                    )));
                }
                Ok(Self::Serial {
                    path: path.to_owned(),
                    baud,
                })
            }
            "udpout" => Ok(Self::UdpOut(socket(rest)?)),
            "udpin" => Ok(Self::UdpIn(socket(rest)?)),
            "tcpout" => Ok(Self::TcpOut(socket(rest)?)),
            "tcpin" => Ok(Self::TcpIn(socket(rest)?)),
            other => Err(bad(&format!("unknown scheme {other:?}"))),
        }
    }

    /// `true` for a link whose peer can vanish without the socket saying so until it is
    /// written to or times out (serial, TCP): a silent peer there means reopen.
    pub fn is_stream(&self) -> bool {
        matches!(self, Self::Serial { .. } | Self::TcpOut(_) | Self::TcpIn(_))
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
            Self::UdpOut(a) => write!(f, "udpout:{a}"),
            Self::UdpIn(a) => write!(f, "udpin:{a}"),
            Self::TcpOut(a) => write!(f, "tcpout:{a}"),
            Self::TcpIn(a) => write!(f, "tcpin:{a}"),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn every_transport_parses_and_prints_back() {
        for a in [
            "serial:/dev/ttyUSB0:921600",
            "serial:./ttyB:115200",
            "udpout:127.0.0.1:14550",
            "udpin:0.0.0.0:14540",
            "tcpout:127.0.0.1:4560",
            "tcpin:127.0.0.1:4560",
        ] {
            assert_eq!(Endpoint::parse(a).unwrap().to_string(), a);
        }
        assert_eq!(
            Endpoint::parse("udpout:localhost:14550").unwrap(),
            Endpoint::UdpOut("127.0.0.1:14550".parse().unwrap())
        );
        assert!(
            Endpoint::parse("serial:/dev/ttyS0:57600")
                .unwrap()
                .is_stream()
        );
        assert!(!Endpoint::parse("udpin:0.0.0.0:1").unwrap().is_stream());
    }

    #[test]
    fn bad_addresses_say_what_is_wrong() {
        for (a, why) in [
            ("ttyUSB0", "no scheme"),
            ("serial:/dev/ttyUSB0", "needs PATH:BAUD"),
            ("serial:/dev/ttyUSB0:fast", "\"fast\" is not a baud rate"),
            (
                "serial:/dev/ttyUSB0:12345",
                "12345 is not a standard baud rate",
            ),
            ("serial::115200", "path is empty"),
            ("udpout:example.com:14550", "is not IP:PORT"),
            ("tcpout:127.0.0.1", "is not IP:PORT"),
            ("http:127.0.0.1:80", "unknown scheme \"http\""),
        ] {
            let e = Endpoint::parse(a).unwrap_err();
            assert!(e.contains(why) && e.contains(a), "{a}: {e}");
        }
    }
}
