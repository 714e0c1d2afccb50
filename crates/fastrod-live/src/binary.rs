//! The binary output of the UDP transport (`--output udp://host:port?format=binary`): one
//! reconstructed frame per datagram as little-endian fixed-width fields and `f64` arrays,
//! for control loops that cannot spend the time JSON takes (docs/live.md §7.2).
//!
//! The JSON line of a BR2 frame is ~14 kB of shortest round-trip decimals: about 900
//! numbers at ~25 ns each on the bench machine, ~20 µs per frame, as long as the
//! reconstruction itself. The binary frame carries the same content, every number
//! bit-exact, in 7.4 kB that are copied, not formatted.
//!
//! Layout (offsets in bytes; `u32`, `u64`, `i64`, `f64` little-endian):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | `[u8; 4]` | magic `FRLB` |
//! | 4 | `u32` | layout version, `1` |
//! | 8 | `u32` | flags: bit 0 `frame` present, bit 1 `flagged`, bit 2 `beyond_prior` |
//! | 12 | `u32` | `iterations` |
//! | 16 | `i64` | `frame` (0 when absent) |
//! | 24 | `f64` | `time` \[s\] |
//! | 32 | `f64` | `latency_s` |
//! | 40 | `f64` | `solve_latency_s` |
//! | 48 | `f64` | `J` (NaN when flagged) |
//! | 56 | `f64` | `error` |
//! | 64 | `u64` | `dropped_before` |
//! | 72 | `u32` | `M`, markers |
//! | 76 | `u32` | `N`, nodes (`n + 1`) |
//! | 80 | `u32` | `K`, Voronoi points of `kappa` (`n − 1`) |
//! | 84 | `u32` | `E`, elements of `nu` (`n`) |
//! | 88 | `u32` | `P`, coefficients |
//! | 92 | `u32` | reserved, `0` |
//! | 96 | `[u8; M]` | `valid`, 0 or 1 per marker, then zeros to a multiple of 8 |
//! | … | `[f64; 3N]` | `position`, node-major `[x, y, z]` |
//! | … | `[f64; 3K]` | `kappa` |
//! | … | `[f64; 3E]` | `nu` |
//! | … | `[f64; P]` | `coefficients` |
//!
//! Every array starts at a multiple of 8, so that `numpy.frombuffer(data, "<f8", count,
//! offset)` reads it in place.

use fastrod_core::Vec3;

use crate::message::DecodeError;
use crate::transport::Published;

/// The first four bytes of a binary frame.
pub const MAGIC: [u8; 4] = *b"FRLB";
/// The layout version this module writes and reads.
pub const VERSION: u32 = 1;
/// Bytes before the `valid` flags.
pub const HEADER_LEN: usize = 96;

const FLAG_FRAME: u32 = 1;
const FLAG_FLAGGED: u32 = 1 << 1;
const FLAG_BEYOND_PRIOR: u32 = 1 << 2;

/// Encodes reconstructed frames in the binary layout of the [module documentation](self),
/// reusing one buffer.
#[derive(Default)]
pub struct BinaryEncoder {
    buffer: Vec<u8>,
}

impl BinaryEncoder {
    /// The frame as one binary datagram; `latency_s` is the time from the receipt of the
    /// frame to this encoding.
    pub fn encode(&mut self, p: &Published<'_>) -> &[u8] {
        let latency = p.received.elapsed().as_secs_f64();
        self.write(p, latency);
        &self.buffer
    }

    fn write(&mut self, p: &Published<'_>, latency: f64) {
        let r = p.result;
        let b = &mut self.buffer;
        b.clear();
        let mut flags = 0;
        if p.frame.is_some() {
            flags |= FLAG_FRAME;
        }
        if r.flagged() {
            flags |= FLAG_FLAGGED;
        }
        if r.beyond_prior {
            flags |= FLAG_BEYOND_PRIOR;
        }
        let count = |n: usize| u32::try_from(n).expect("an arm's arrays fit a u32");
        b.extend_from_slice(&MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&flags.to_le_bytes());
        b.extend_from_slice(&r.iterations.to_le_bytes());
        b.extend_from_slice(&p.frame.unwrap_or(0).to_le_bytes());
        for x in [
            p.time,
            latency,
            r.latency.as_secs_f64(),
            r.objective(),
            r.error(),
        ] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&p.dropped_before.to_le_bytes());
        for n in [
            p.markers.valid.len(),
            r.posture.position.len(),
            r.strain.kappa.len(),
            r.strain.nu.len(),
            r.coefficients.len(),
            0,
        ] {
            b.extend_from_slice(&count(n).to_le_bytes());
        }
        debug_assert_eq!(b.len(), HEADER_LEN);
        b.extend(p.markers.valid.iter().map(|&v| u8::from(v)));
        b.resize(b.len().next_multiple_of(8), 0);
        for v in [&r.posture.position, &r.strain.kappa, &r.strain.nu] {
            for x in v.iter() {
                for c in x.0 {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        for c in &r.coefficients {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
}

/// One binary frame, decoded: the fields of the JSON output (docs/live.md §7.1).
#[derive(Clone, Debug, PartialEq)]
pub struct OutputFrame {
    /// The input's frame number, when it had one.
    pub frame: Option<i64>,
    /// The input's time stamp \[s\].
    pub time: f64,
    /// Receipt → encoding \[s\].
    pub latency_s: f64,
    /// The reconstruction's own time \[s\].
    pub solve_latency_s: f64,
    /// A frame with nothing to reconstruct from.
    pub flagged: bool,
    /// `nn+map` served it by `nn+lm`: beyond the prior.
    pub beyond_prior: bool,
    /// `J` at the answer (NaN when flagged).
    pub objective: f64,
    /// The reconstruction error `Φ/N_m`.
    pub error: f64,
    /// Solver iterations.
    pub iterations: u32,
    /// Stale frames dropped just before this one.
    pub dropped_before: u64,
    /// Which markers were seen.
    pub valid: Vec<bool>,
    /// Node positions \[m\], base frame.
    pub position: Vec<Vec3>,
    /// `κ` on the Voronoi points \[1/m\].
    pub kappa: Vec<Vec3>,
    /// `ν` on the elements.
    pub nu: Vec<Vec3>,
    /// The basis coefficients.
    pub coefficients: Vec<f64>,
}

fn field(name: &str, problem: impl Into<String>) -> DecodeError {
    DecodeError::field(name, problem)
}

/// Reads little-endian fields off a byte slice, naming what is missing.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self, name: &str) -> Result<[u8; N], DecodeError> {
        let end = self.at + N;
        let Some(chunk) = self.bytes.get(self.at..end) else {
            return Err(field(
                name,
                format!(
                    "is cut off: the datagram has {} bytes, the field ends at byte {end}",
                    self.bytes.len()
                ),
            ));
        };
        self.at = end;
        Ok(chunk.try_into().expect("N bytes"))
    }

    fn u32(&mut self, name: &str) -> Result<u32, DecodeError> {
        self.take::<4>(name).map(u32::from_le_bytes)
    }

    fn f64(&mut self, name: &str) -> Result<f64, DecodeError> {
        self.take::<8>(name).map(f64::from_le_bytes)
    }

    fn vectors(&mut self, n: usize, name: &str) -> Result<Vec<Vec3>, DecodeError> {
        (0..n)
            .map(|_| Ok(Vec3([self.f64(name)?, self.f64(name)?, self.f64(name)?])))
            .collect()
    }
}

/// Decodes one binary frame (the consumer's side of [`BinaryEncoder`]).
///
/// # Errors
/// [`DecodeError::Field`] naming the field: another magic or layout version, a datagram
/// cut short or longer than its counts say, counts no arm has.
pub fn decode_output(bytes: &[u8]) -> Result<OutputFrame, DecodeError> {
    let mut r = Reader { bytes, at: 0 };
    let magic = r.take::<4>("magic")?;
    if magic != MAGIC {
        return Err(field(
            "magic",
            format!(
                "is {magic:?}, not `FRLB`: this is not a binary frame of `fastrod live` (JSON output starts with `{{`)"
            ),
        ));
    }
    let version = r.u32("version")?;
    if version != VERSION {
        return Err(field(
            "version",
            format!(
                "is {version}; this build reads layout {VERSION}: decode with the fastrod that sent it"
            ),
        ));
    }
    let flags = r.u32("flags")?;
    let iterations = r.u32("iterations")?;
    let frame = i64::from_le_bytes(r.take::<8>("frame")?);
    let time = r.f64("time")?;
    let latency_s = r.f64("latency_s")?;
    let solve_latency_s = r.f64("solve_latency_s")?;
    let objective = r.f64("J")?;
    let error = r.f64("error")?;
    let dropped_before = u64::from_le_bytes(r.take::<8>("dropped_before")?);
    let mut count = |name: &str| -> Result<usize, DecodeError> {
        let n = r.u32(name)? as usize;
        // a datagram holds at most 64 KiB: larger counts are corrupt, not a big arm
        if n > 1 << 16 {
            return Err(field(
                name,
                format!("= {n} is larger than any datagram holds"),
            ));
        }
        Ok(n)
    };
    let markers = count("M")?;
    let nodes = count("N")?;
    let voronoi = count("K")?;
    let elements = count("E")?;
    let coefficients = count("P")?;
    let _reserved = r.u32("reserved")?;
    let valid_len = markers.next_multiple_of(8);
    let expected = HEADER_LEN + valid_len + 8 * (3 * (nodes + voronoi + elements) + coefficients);
    if bytes.len() != expected {
        return Err(field(
            "length",
            format!(
                "is {} bytes; M = {markers}, N = {nodes}, K = {voronoi}, E = {elements}, P = {coefficients} make {expected}: the datagram is cut or padded",
                bytes.len()
            ),
        ));
    }
    let valid = bytes[HEADER_LEN..HEADER_LEN + markers]
        .iter()
        .map(|&v| v != 0)
        .collect();
    r.at = HEADER_LEN + valid_len;
    let position = r.vectors(nodes, "position")?;
    let kappa = r.vectors(voronoi, "kappa")?;
    let nu = r.vectors(elements, "nu")?;
    let coefficients = (0..coefficients)
        .map(|_| r.f64("coefficients"))
        .collect::<Result<_, _>>()?;
    Ok(OutputFrame {
        frame: (flags & FLAG_FRAME != 0).then_some(frame),
        time,
        latency_s,
        solve_latency_s,
        flagged: flags & FLAG_FLAGGED != 0,
        beyond_prior: flags & FLAG_BEYOND_PRIOR != 0,
        objective,
        error,
        iterations,
        dropped_before,
        valid,
        position,
        kappa,
        nu,
        coefficients,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_bytes(valid: usize, nodes: usize, coefficients: usize) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(FLAG_FRAME | FLAG_BEYOND_PRIOR).to_le_bytes());
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(&(-5i64).to_le_bytes());
        for x in [0.5, 1e-5, 2e-6, 1.25, 3e-4] {
            b.extend_from_slice(&f64::to_le_bytes(x));
        }
        b.extend_from_slice(&7u64.to_le_bytes());
        for n in [valid, nodes, nodes - 2, nodes - 1, coefficients, 0] {
            b.extend_from_slice(&(n as u32).to_le_bytes());
        }
        b.extend((0..valid).map(|m| u8::from(m % 2 == 0)));
        b.resize(b.len().next_multiple_of(8), 0);
        let floats = 3 * (3 * nodes - 3) + coefficients;
        for k in 0..floats {
            b.extend_from_slice(&(k as f64 * 0.5).to_le_bytes());
        }
        b
    }

    #[test]
    fn a_hand_made_frame_decodes_field_by_field() {
        let f = decode_output(&frame_bytes(3, 5, 2)).unwrap();
        assert_eq!(f.frame, Some(-5));
        assert!(!f.flagged && f.beyond_prior);
        assert_eq!(f.iterations, 3);
        assert_eq!((f.time, f.latency_s, f.solve_latency_s), (0.5, 1e-5, 2e-6));
        assert_eq!((f.objective, f.error, f.dropped_before), (1.25, 3e-4, 7));
        assert_eq!(f.valid, [true, false, true]);
        assert_eq!(f.position.len(), 5);
        assert_eq!(f.kappa.len(), 3);
        assert_eq!(f.nu.len(), 4);
        assert_eq!(f.position[1], Vec3([1.5, 2.0, 2.5]));
        // positions (15 numbers), κ (9), ν (12), then the coefficients
        assert_eq!(f.coefficients, [18.0, 18.5]);
    }

    #[test]
    fn cut_padded_and_foreign_datagrams_are_refused_by_name() {
        let good = frame_bytes(3, 5, 2);
        let cut = decode_output(&good[..good.len() - 1]).unwrap_err();
        assert!(cut.to_string().contains("`length`"), "{cut}");
        let mut padded = good.clone();
        padded.push(0);
        assert!(
            decode_output(&padded)
                .unwrap_err()
                .to_string()
                .contains("`length`")
        );
        let header = decode_output(&good[..50]).unwrap_err();
        assert!(header.to_string().contains("`J` is cut off"), "{header}");
        let json = decode_output(br#"{"frame": 1}"#).unwrap_err();
        assert!(json.to_string().contains("`magic`"), "{json}");
        let mut v2 = good.clone();
        v2[4] = 2;
        assert!(
            decode_output(&v2)
                .unwrap_err()
                .to_string()
                .contains("`version` is 2")
        );
        let mut huge = good;
        huge[76..80].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(
            decode_output(&huge)
                .unwrap_err()
                .to_string()
                .contains("`N`")
        );
    }
}
