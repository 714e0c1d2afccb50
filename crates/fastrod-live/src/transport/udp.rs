//! UDP: one JSON frame per datagram in, one JSON line (or one binary frame,
//! [`crate::binary`]) per datagram out.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use crate::binary::BinaryEncoder;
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

/// What a UDP output sends: a JSON line per datagram, or the binary frame of
/// [`crate::binary`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// docs/live.md §7.1 (the default).
    Json,
    /// docs/live.md §7.2: the same content as little-endian `f64`s, bit-exact.
    Binary,
}

/// `udp://host:port` (JSON) or `udp://host:port?format=json|binary` → the address and
/// the format.
///
/// # Errors
/// [`TransportError::Invalid`] naming the expected form.
pub fn parse_udp_output(spec: &str) -> Result<(SocketAddr, OutputFormat), TransportError> {
    let (address, query) = match spec.split_once('?') {
        Some((a, q)) => (a, Some(q)),
        None => (spec, None),
    };
    let format = match query {
        None | Some("format=json") => OutputFormat::Json,
        Some("format=binary") => OutputFormat::Binary,
        Some(q) => {
            return Err(TransportError::Invalid(format!(
                "`{spec}`: unknown option `{q}`; write udp://host:port?format=json or ?format=binary"
            )));
        }
    };
    Ok((parse_udp_address(address)?, format))
}

/// Listens for JSON frames on a UDP port.
pub struct UdpSource {
    socket: UdpSocket,
    names: MarkerNames,
    buffer: Vec<u8>,
    nonblocking: bool,
    timeout: Option<Duration>,
    address: SocketAddr,
    busy_poll: bool,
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
            busy_poll: false,
        })
    }

    /// Waits for datagrams by polling the socket without blocking, on and on, rather than
    /// by sleeping in the kernel until one arrives (`fastrod live --busy-poll`): the
    /// thread keeps its core (100 % of it) and its caches warm, so that a frame does not
    /// wait for the thread to wake up and does not start on cold caches. For a loop with a
    /// core of its own.
    #[must_use]
    pub fn with_busy_poll(mut self, on: bool) -> UdpSource {
        self.busy_poll = on;
        self
    }

    fn set_nonblocking(&mut self, on: bool) -> Result<(), TransportError> {
        if self.nonblocking != on {
            self.socket.set_nonblocking(on).map_err(|e| self.io(e))?;
            self.nonblocking = on;
        }
        Ok(())
    }

    /// `recv`, with `WouldBlock`, `TimedOut` and `Interrupted` as `None` (nothing came),
    /// and ICMP "port unreachable" of an earlier send (some systems report it on the
    /// next receive: not ours) as well.
    fn recv(&mut self) -> Result<Option<usize>, TransportError> {
        match self.socket.recv(&mut self.buffer) {
            Ok(n) => Ok(Some(n)),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock
                        | ErrorKind::TimedOut
                        | ErrorKind::Interrupted
                        | ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(self.io(e)),
        }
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
        let received = if timeout.is_zero() {
            self.set_nonblocking(true)?;
            self.recv()?
        } else if self.busy_poll {
            self.set_nonblocking(true)?;
            let until = Instant::now() + timeout;
            loop {
                if let Some(n) = self.recv()? {
                    break Some(n);
                }
                if Instant::now() >= until {
                    break None;
                }
                std::hint::spin_loop();
            }
        } else {
            self.set_nonblocking(false)?;
            if self.timeout != Some(timeout) {
                self.socket
                    .set_read_timeout(Some(timeout))
                    .map_err(|e| self.io(e))?;
                self.timeout = Some(timeout);
            }
            self.recv()?
        };
        let Some(n) = received else {
            return Ok(Receipt::Timeout);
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
        if self.busy_poll {
            format!("udp://{} (busy poll)", self.address)
        } else {
            format!("udp://{}", self.address)
        }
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
        send(&self.socket, bytes, self.to)
    }

    fn describe(&self) -> String {
        format!("udp://{}", self.to)
    }
}

/// Sends each reconstructed frame as one binary datagram ([`crate::binary`]).
pub struct UdpBinarySink {
    socket: UdpSocket,
    to: SocketAddr,
    encoder: BinaryEncoder,
}

impl UdpBinarySink {
    /// A sink sending to `to`.
    ///
    /// # Errors
    /// [`TransportError::Io`] when no local socket can be bound.
    pub fn new(to: SocketAddr) -> Result<UdpBinarySink, TransportError> {
        Ok(UdpBinarySink {
            socket: local_for(to)?,
            to,
            encoder: BinaryEncoder::default(),
        })
    }
}

impl Sink for UdpBinarySink {
    fn publish(&mut self, frame: &Published<'_>) -> Result<(), TransportError> {
        let bytes = self.encoder.encode(frame);
        send(&self.socket, bytes, self.to)
    }

    fn describe(&self) -> String {
        format!("udp://{}?format=binary", self.to)
    }
}

/// One datagram to `to`; nobody listening (yet) is not an error: UDP does not care,
/// neither do we.
fn send(socket: &UdpSocket, bytes: &[u8], to: SocketAddr) -> Result<(), TransportError> {
    match socket.send_to(bytes, to) {
        Ok(_) => Ok(()),
        Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(()),
        Err(source) => Err(TransportError::Io {
            what: format!("sending to udp://{to}"),
            source,
        }),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_addresses_name_their_format() {
        let (a, f) = parse_udp_output("udp://127.0.0.1:9871").unwrap();
        assert_eq!((a.port(), f), (9871, OutputFormat::Json));
        let (_, f) = parse_udp_output("udp://127.0.0.1:9871?format=json").unwrap();
        assert_eq!(f, OutputFormat::Json);
        let (_, f) = parse_udp_output("udp://127.0.0.1:9871?format=binary").unwrap();
        assert_eq!(f, OutputFormat::Binary);
        let e = parse_udp_output("udp://127.0.0.1:9871?format=cbor").unwrap_err();
        assert!(e.to_string().contains("`format=cbor`"), "{e}");
        assert!(parse_udp_output("tcp://127.0.0.1:1?format=binary").is_err());
    }

    /// Polling, the source waits out its timeout when nothing comes and returns a frame
    /// that was sent, as the sleeping one does.
    #[test]
    fn a_busy_polling_source_times_out_and_receives() {
        let names = MarkerNames::default_for(1);
        for busy in [false, true] {
            let mut source = UdpSource::bind(([127, 0, 0, 1], 0).into(), names.clone())
                .unwrap()
                .with_busy_poll(busy);
            let mut m = Message::default();
            let start = Instant::now();
            let r = source.receive(Duration::from_millis(20), &mut m).unwrap();
            assert!(matches!(r, Receipt::Timeout), "{r:?}");
            // (a kernel timeout may round to its tick)
            assert!(start.elapsed() >= Duration::from_millis(15));
            let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
            tx.send_to(
                br#"{"frame": 3, "markers": [{"name": "marker1", "p": [0, 0, 0], "q": [0, 0, 0, 1]}]}"#,
                source.local_addr(),
            )
            .unwrap();
            let r = source.receive(Duration::from_secs(5), &mut m).unwrap();
            assert!(matches!(r, Receipt::Message(_)), "{r:?}");
            assert_eq!(m.frame, Some(3));
            // and, non-blocking, nothing more
            let r = source.receive(Duration::ZERO, &mut m).unwrap();
            assert!(matches!(r, Receipt::Timeout), "{r:?}");
            assert_eq!(source.describe().ends_with("(busy poll)"), busy);
        }
    }
}
