//! UDP: one JSON frame per datagram in, one JSON line per datagram out.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use crate::json::{OutputEncoder, decode_frame, encode_frame};
use crate::message::{DecodeError, MarkerNames, Message};
use crate::replay::{MocapSender, Outgoing};
use crate::transport::{Published, Receipt, Sink, Source, TransportError};

/// The largest UDP payload (IPv4).
const MAX_DATAGRAM: usize = 65_507;

/// `udp://host:port` → a socket address.
///
/// # Errors
/// [`TransportError::Invalid`] naming the expected form.
pub fn parse_udp_address(spec: &str) -> Result<SocketAddr, TransportError> {
    let rest = spec.strip_prefix("udp://").ok_or_else(|| {
        TransportError::Invalid(format!(
            "`{spec}` is not a UDP address: write udp://host:port"
        ))
    })?;
    rest.to_socket_addrs()
        .map_err(|e| TransportError::Invalid(format!("`{spec}`: {e} (write udp://host:port)")))?
        .next()
        .ok_or_else(|| TransportError::Invalid(format!("`{spec}` names no address")))
}

/// Listens for JSON frames on a UDP port.
pub struct UdpSource {
    socket: UdpSocket,
    names: MarkerNames,
    buffer: Vec<u8>,
    nonblocking: bool,
    timeout: Option<Duration>,
    address: SocketAddr,
}

impl UdpSource {
    /// Binds `address` (`0.0.0.0:9870`; port 0 picks a free one) for markers named
    /// `names`.
    ///
    /// # Errors
    /// [`TransportError::Io`] when the port cannot be bound.
    pub fn bind(address: SocketAddr, names: MarkerNames) -> Result<UdpSource, TransportError> {
        let socket = UdpSocket::bind(address).map_err(|source| TransportError::Io {
            what: format!("binding udp://{address}"),
            source,
        })?;
        let address = socket.local_addr().unwrap_or(address);
        Ok(UdpSource {
            socket,
            names,
            // one byte more than the largest datagram, to tell a truncated one
            buffer: vec![0; MAX_DATAGRAM + 1],
            nonblocking: false,
            timeout: None,
            address,
        })
    }

    /// The bound address (with the port picked for port 0).
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.address
    }

    fn io(&self, e: std::io::Error) -> TransportError {
        TransportError::Io {
            what: format!("receiving on udp://{}", self.address),
            source: e,
        }
    }
}

impl Source for UdpSource {
    fn receive(
        &mut self,
        timeout: Duration,
        into: &mut Message,
    ) -> Result<Receipt, TransportError> {
        if timeout.is_zero() {
            if !self.nonblocking {
                self.socket.set_nonblocking(true).map_err(|e| self.io(e))?;
                self.nonblocking = true;
            }
        } else {
            if self.nonblocking {
                self.socket.set_nonblocking(false).map_err(|e| self.io(e))?;
                self.nonblocking = false;
            }
            if self.timeout != Some(timeout) {
                self.socket
                    .set_read_timeout(Some(timeout))
                    .map_err(|e| self.io(e))?;
                self.timeout = Some(timeout);
            }
        }
        let n = match self.socket.recv(&mut self.buffer) {
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                return Ok(Receipt::Timeout);
            }
            // an ICMP "port unreachable" of an earlier send on some systems: not ours
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => return Ok(Receipt::Timeout),
            Err(e) => return Err(self.io(e)),
        };
        let at = Instant::now();
        if n > MAX_DATAGRAM {
            into.clear();
            return Ok(Receipt::Malformed(
                at,
                DecodeError::TooLarge {
                    got: n,
                    limit: MAX_DATAGRAM,
                },
            ));
        }
        match decode_frame(&self.buffer[..n], &self.names, into) {
            Ok(()) => Ok(Receipt::Message(at)),
            Err(e) => Ok(Receipt::Malformed(at, e)),
        }
    }

    fn describe(&self) -> String {
        format!("udp://{}", self.address)
    }
}

/// Sends each reconstructed frame as one JSON datagram.
pub struct UdpJsonSink {
    socket: UdpSocket,
    to: SocketAddr,
    encoder: OutputEncoder,
}

impl UdpJsonSink {
    /// A sink sending to `to`.
    ///
    /// # Errors
    /// [`TransportError::Io`] when no local socket can be bound.
    pub fn new(to: SocketAddr) -> Result<UdpJsonSink, TransportError> {
        Ok(UdpJsonSink {
            socket: local_for(to)?,
            to,
            encoder: OutputEncoder::default(),
        })
    }
}

impl Sink for UdpJsonSink {
    fn publish(&mut self, frame: &Published<'_>) -> Result<(), TransportError> {
        let bytes = self.encoder.encode(frame);
        match self.socket.send_to(bytes, self.to) {
            Ok(_) => Ok(()),
            // nobody listening (yet): UDP does not care, neither do we
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(()),
            Err(source) => Err(TransportError::Io {
                what: format!("sending to udp://{}", self.to),
                source,
            }),
        }
    }

    fn describe(&self) -> String {
        format!("udp://{}", self.to)
    }
}

fn local_for(to: SocketAddr) -> Result<UdpSocket, TransportError> {
    let local: SocketAddr = if to.is_ipv4() {
        ([0, 0, 0, 0], 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    UdpSocket::bind(local).map_err(|source| TransportError::Io {
        what: "binding a local UDP socket".into(),
        source,
    })
}

/// Sends frames of marker poses as JSON datagrams, one frame each (the replay's UDP
/// side, and what a lab's own mocap bridge would do).
pub struct UdpJsonSender {
    socket: UdpSocket,
    to: SocketAddr,
    names: MarkerNames,
    buffer: Vec<u8>,
}

impl UdpJsonSender {
    /// A sender to `to` for markers named `names`.
    ///
    /// # Errors
    /// [`TransportError::Io`] when no local socket can be bound.
    pub fn new(to: SocketAddr, names: MarkerNames) -> Result<UdpJsonSender, TransportError> {
        Ok(UdpJsonSender {
            socket: local_for(to)?,
            to,
            names,
            buffer: Vec::with_capacity(1024),
        })
    }

    /// Sends raw bytes as one datagram (for tests of malformed input).
    ///
    /// # Errors
    /// [`TransportError::Io`].
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), TransportError> {
        self.socket
            .send_to(bytes, self.to)
            .map(|_| ())
            .map_err(|source| TransportError::Io {
                what: format!("sending to udp://{}", self.to),
                source,
            })
    }
}

impl MocapSender for UdpJsonSender {
    fn per_marker(&self) -> bool {
        false
    }

    fn send(&mut self, m: &Outgoing<'_>) -> Result<(), TransportError> {
        encode_frame(
            Some(m.frame),
            m.time,
            &self.names,
            m.poses,
            m.omit,
            &mut self.buffer,
        );
        match self.socket.send_to(&self.buffer, self.to) {
            Ok(_) => Ok(()),
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(()),
            Err(source) => Err(TransportError::Io {
                what: format!("sending to udp://{}", self.to),
                source,
            }),
        }
    }
}
