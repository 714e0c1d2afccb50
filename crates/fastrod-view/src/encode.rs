//! The page's data: arrays quantised to 16 bits, delta-coded in time, byte-split,
//! deflated and base64-encoded into one text block.
//!
//! A trajectory is smooth in time, so consecutive frames differ by a few quanta: the
//! differences of the 16-bit codes, stored as two byte planes (all low bytes, then all high
//! bytes), are mostly zeros that deflate compresses several-fold. The browser inflates them
//! with its own `DecompressionStream` (no script library), sums the differences back and
//! scales each code as `value = centre + step·code`.
//!
//! Precision: a quantity with range `[lo, hi]` over the trajectory is kept to half a step,
//! `(hi − lo)/(2·(2^bits − 2))`: positions with [`POSITION_BITS`] = 16 bits over the
//! scene's bounding box (3.8 µm on a 0.5 m box); unit quaternions and strains with
//! [`DISPLAY_BITS`] = 12 bits (quaternion components to 2.4e-4, strains to 1/8188 of their
//! range over the trajectory).

use std::io::Write;

use base64::Engine;
use flate2::Compression;
use flate2::write::ZlibEncoder;
use serde_json::{Value, json};

/// Largest magnitude of a 16-bit code (symmetric, so that `−code` is a code too).
const CODE_MAX: f64 = 32767.0;

/// Bits of the positions: steps of 1/65534 of the scene's bounding box (a few µm for an arm
/// of decimetres), what one measures on screen.
pub(crate) const POSITION_BITS: u32 = 16;
/// Bits of the directors and strains: steps of 1/4094 of their range (unit quaternions to
/// 2.4e-4, ≈ 0.03°; strains to 1/8188 of their range), far below what the page can show, and
/// coarse enough that the frame-to-frame noise of an estimate costs few bits.
pub(crate) const DISPLAY_BITS: u32 = 12;

/// How one quantised array maps back to values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Quantisation {
    /// `value = centre[c] + step[c]·code` for component `c = index % components`.
    pub centre: Vec<f64>,
    /// Value of one code step per component.
    pub step: Vec<f64>,
}

impl Quantisation {
    /// Codes of `bits` bits (at most 16) spanning `[lo[c], hi[c]]` per component: the range
    /// in `2^bits − 2` steps (a constant gets a step of 1e-9 of its size, so it is kept
    /// exactly enough).
    pub fn spanning(lo: &[f64], hi: &[f64], bits: u32) -> Quantisation {
        assert!((2..=16).contains(&bits), "codes of 2 to 16 bits");
        let steps = f64::from((1u32 << bits) - 2);
        let centre = lo.iter().zip(hi).map(|(a, b)| 0.5 * (a + b)).collect();
        let step = lo
            .iter()
            .zip(hi)
            .map(|(a, b)| {
                let span = b - a;
                if span > 0.0 {
                    span / steps
                } else {
                    1e-9 * a.abs().max(1e-9)
                }
            })
            .collect();
        Quantisation { centre, step }
    }

    /// Codes of `bits` bits over the range of each component of `values` (component `c` at
    /// `index % components`).
    pub fn fitting(values: &[f64], components: usize, bits: u32) -> Quantisation {
        let mut lo = vec![f64::INFINITY; components];
        let mut hi = vec![f64::NEG_INFINITY; components];
        for (i, v) in values.iter().enumerate() {
            if v.is_finite() {
                let c = i % components;
                lo[c] = lo[c].min(*v);
                hi[c] = hi[c].max(*v);
            }
        }
        for c in 0..components {
            if !lo[c].is_finite() {
                (lo[c], hi[c]) = (0.0, 0.0);
            }
        }
        Quantisation::spanning(&lo, &hi, bits)
    }

    fn code(&self, c: usize, v: f64) -> i16 {
        if !v.is_finite() {
            return 0;
        }
        let q = ((v - self.centre[c]) / self.step[c]).round();
        q.clamp(-CODE_MAX, CODE_MAX) as i16
    }

    /// The largest error of a value in range (half a step) over the components.
    pub fn resolution(&self) -> f64 {
        self.step.iter().fold(0.0, |a, s| a.max(0.5 * s))
    }
}

/// The arrays of a page, packed one after another (each 4-byte aligned).
///
/// Quantised arrays (`"type": "v8"`): residuals zigzag-coded (`0, −1, 1, −2, …` →
/// `0, 1, 2, 3, …`), one byte each when below 255, else the byte 255 and the residual in
/// two bytes (little-endian); a trajectory's residuals nearly all fit in one byte.
#[derive(Default)]
pub(crate) struct Blob {
    raw: Vec<u8>,
    arrays: Vec<Value>,
}

/// A packed blob: the table of arrays and the base64 text of the deflated bytes.
pub(crate) struct Packed {
    /// One entry per array: `name`, `type`, `offset`, `count`, and how to decode it.
    pub arrays: Vec<Value>,
    /// Base64 of the zlib stream of all arrays.
    pub base64: String,
    /// Bytes before deflate.
    pub raw_bytes: usize,
    /// Bytes after deflate (before base64).
    pub compressed_bytes: usize,
}

impl Blob {
    fn align(&mut self) {
        while !self.raw.len().is_multiple_of(4) {
            self.raw.push(0);
        }
    }

    /// `values` as little-endian `f32` (non-finite values stay NaN/±∞).
    pub fn f32(&mut self, name: &str, values: &[f64]) {
        self.align();
        let offset = self.raw.len();
        for v in values {
            self.raw.extend_from_slice(&(*v as f32).to_le_bytes());
        }
        self.arrays.push(json!({
            "name": name, "type": "f32", "offset": offset, "count": values.len(),
        }));
    }

    /// `values` as bytes (booleans as 0/1).
    pub fn u8(&mut self, name: &str, values: &[u8]) {
        self.align();
        let offset = self.raw.len();
        self.raw.extend_from_slice(values);
        self.arrays.push(json!({
            "name": name, "type": "u8", "offset": offset, "count": values.len(),
        }));
    }

    /// `values` (frames × `per_frame`, frame-major, component `index % components`)
    /// quantised by `q`, low bytes then high bytes of each stored code. The codes are
    /// stored as the residuals of a prediction, in wrapping 16-bit arithmetic (so that the
    /// decoder restores every code exactly):
    ///
    /// 1. along the frame (`spatial`): optionally as differences to the previous vector of
    ///    the frame — a node's position to the previous node's, a strain to its neighbour's
    ///    — which leaves the segment vectors, whose length barely changes in time;
    /// 2. in time (`order`): as they are (0), as differences to the previous frame (1), or
    ///    as the residual of linear extrapolation `2c[t−1] − c[t−2]` (2).
    ///
    /// Of the six combinations the one with the smallest residuals is taken: smooth
    /// trajectories take order 2, noisy ones order 1 or 0.
    pub fn quantised(
        &mut self,
        name: &str,
        values: &[f64],
        per_frame: usize,
        components: usize,
        q: &Quantisation,
    ) {
        assert!(per_frame > 0 && values.len().is_multiple_of(per_frame));
        assert_eq!(per_frame % components, 0, "whole vectors per frame");
        let codes: Vec<i16> = values
            .iter()
            .enumerate()
            .map(|(i, v)| q.code((i % per_frame) % components, *v))
            .collect();
        let along: Vec<i16> = (0..codes.len())
            .map(|i| {
                if i % per_frame >= components {
                    codes[i].wrapping_sub(codes[i - components])
                } else {
                    codes[i]
                }
            })
            .collect();
        let residual = |c: &[i16], order: usize, i: usize| -> i16 {
            match (order, i / per_frame) {
                (0, _) | (_, 0) => c[i],
                (1, _) | (2, 1) => c[i].wrapping_sub(c[i - per_frame]),
                _ => c[i]
                    .wrapping_sub(c[i - per_frame].wrapping_mul(2))
                    .wrapping_add(c[i - 2 * per_frame]),
            }
        };
        // the cost of a residual: about the bits deflate will spend on it; taken over up to
        // ~1000 frames spread over the trajectory
        let frames = codes.len() / per_frame;
        let stride = frames.div_ceil(1000).max(1);
        let cost = |c: &[i16], order: usize| -> f64 {
            (0..frames)
                .step_by(stride)
                .flat_map(|t| t * per_frame..(t + 1) * per_frame)
                .map(|i| f64::from(residual(c, order, i).unsigned_abs()).ln_1p())
                .sum()
        };
        let (spatial, order, _) = [false, true]
            .into_iter()
            .flat_map(|sp| (0..3).map(move |o| (sp, o)))
            .map(|(sp, o)| (sp, o, cost(if sp { &along } else { &codes }, o)))
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .expect("six candidates");
        let stored = if spatial { &along } else { &codes };
        self.align();
        let offset = self.raw.len();
        let n = values.len();
        for i in 0..n {
            let z = zigzag(residual(stored, order, i));
            if z < ESCAPE {
                self.raw.push(z as u8);
            } else {
                self.raw.push(ESCAPE as u8);
                self.raw.extend_from_slice(&z.to_le_bytes());
            }
        }
        self.arrays.push(json!({
            "name": name, "type": "v8", "order": order, "spatial": spatial,
            "offset": offset, "bytes": self.raw.len() - offset, "count": n,
            "frame": per_frame, "components": components,
            "centre": q.centre, "step": q.step,
        }));
    }

    /// Deflates (zlib, level 6) and base64-encodes everything packed.
    pub fn finish(self) -> Packed {
        let mut z = ZlibEncoder::new(Vec::with_capacity(self.raw.len() / 3), Compression::new(6));
        z.write_all(&self.raw).expect("writing to memory");
        let compressed = z.finish().expect("writing to memory");
        Packed {
            arrays: self.arrays,
            base64: base64::engine::general_purpose::STANDARD.encode(&compressed),
            raw_bytes: self.raw.len(),
            compressed_bytes: compressed.len(),
        }
    }
}

/// A residual byte of this value says that the residual follows in two bytes.
const ESCAPE: u16 = 255;

/// `0, −1, 1, −2, 2, …` → `0, 1, 2, 3, 4, …`: small residuals of either sign are small
/// numbers, stored in one byte.
pub(crate) fn zigzag(r: i16) -> u16 {
    ((r << 1) ^ (r >> 15)) as u16
}

/// The inverse of [`zigzag`].
#[cfg(test)]
fn unzigzag(z: u16) -> i16 {
    ((z >> 1) as i16) ^ -((z & 1) as i16)
}

/// The values of a `v8` array of `raw` described by `entry`, decoded as the page does:
/// residuals back to codes (the prediction in time, then the sum along the frame), codes to
/// values. `None` when the entry or the bytes are not those of such an array.
pub(crate) fn decode_quantised(raw: &[u8], entry: &Value) -> Option<Vec<f64>> {
    let get = |k: &str| entry[k].as_u64().map(|v| v as usize);
    let (n, f, c, off, order) = (
        get("count")?,
        get("frame")?,
        get("components")?,
        get("offset")?,
        get("order")?,
    );
    let centre: Vec<f64> = serde_json::from_value(entry["centre"].clone()).ok()?;
    let step: Vec<f64> = serde_json::from_value(entry["step"].clone()).ok()?;
    if f == 0 || c == 0 || f % c != 0 || centre.len() != c || step.len() != c {
        return None;
    }
    let mut codes = vec![0i16; n];
    let mut p = off;
    for i in 0..n {
        let b = *raw.get(p)?;
        p += 1;
        let z = if u16::from(b) < ESCAPE {
            u16::from(b)
        } else {
            p += 2;
            u16::from_le_bytes([*raw.get(p - 2)?, *raw.get(p - 1)?])
        };
        let r = ((z >> 1) as i16) ^ -((z & 1) as i16);
        codes[i] = match (order, i / f) {
            (0, _) | (_, 0) => r,
            (1, _) | (2, 1) => codes[i - f].wrapping_add(r),
            _ => codes[i - f]
                .wrapping_mul(2)
                .wrapping_sub(codes[i - 2 * f])
                .wrapping_add(r),
        };
    }
    if entry["spatial"].as_bool()? {
        for i in 0..n {
            if i % f >= c {
                codes[i] = codes[i].wrapping_add(codes[i - c]);
            }
        }
    }
    Some(
        (0..n)
            .map(|i| centre[(i % f) % c] + step[(i % f) % c] * f64::from(codes[i]))
            .collect(),
    )
}

/// The unit quaternion `(w, x, y, z)` of a rotation matrix `R` (row-major `r[i][j]`), by
/// Shepperd's method (S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and
/// Control 1(3), 1978): the largest of `4w², 4x², 4y², 4z²` is taken from the diagonal,
/// the rest from the off-diagonal sums, so no division is by a small number.
pub(crate) fn quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    let trace = r[0][0] + r[1][1] + r[2][2];
    let q = if trace > 0.0 {
        let s = 2.0 * (trace + 1.0).sqrt();
        [
            0.25 * s,
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = 2.0 * (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt();
        [
            (r[2][1] - r[1][2]) / s,
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = 2.0 * (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt();
        [
            (r[0][2] - r[2][0]) / s,
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt();
        [
            (r[1][0] - r[0][1]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
        ]
    };
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / norm)
}

/// `q` or `−q`, whichever is nearer `reference` (both are the same rotation; the nearer one
/// keeps a sequence of quaternions continuous, so its time differences stay small).
pub(crate) fn align_sign(q: [f64; 4], reference: &[f64; 4]) -> [f64; 4] {
    let dot: f64 = q.iter().zip(reference).map(|(a, b)| a * b).sum();
    if dot < 0.0 { q.map(|v| -v) } else { q }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::{Vec3, so3};

    /// The inverse of [`quaternion`], as the page computes it.
    fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
        let [w, x, y, z] = q;
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    #[test]
    fn zigzag_is_a_bijection_that_keeps_small_values_small() {
        for r in i16::MIN..=i16::MAX {
            assert_eq!(unzigzag(zigzag(r)), r);
        }
        assert_eq!([0, -1, 1, -2, 2].map(zigzag), [0, 1, 2, 3, 4]);
        assert_eq!(zigzag(i16::MIN), u16::MAX);
    }

    #[test]
    fn quaternions_round_trip_every_branch() {
        // rotations with each of w, x, y, z the largest component, and near-π angles
        let mut cases = so3::examples();
        cases.extend([
            Vec3::new(3.1, 0.0, 0.0),
            Vec3::new(0.0, std::f64::consts::PI - 1e-6, 0.0),
            Vec3::new(0.0, 0.0, -std::f64::consts::PI + 1e-4),
            Vec3::new(1.7, -1.7, 1.0),
        ]);
        for phi in cases {
            let r = so3::exp(phi);
            let back = fastrod_core::Mat3(rotation(quaternion(&r.0)));
            assert!((back - r).max_abs() < 1e-12, "{phi:?}");
        }
    }

    #[test]
    fn quantised_arrays_decode_to_half_a_step() {
        // smooth (order 2), jumpy (order 1 or 0) and random (order 0) arrays; two
        // components of very different ranges, jumps bigger than half the code range
        let frames = 200;
        let smooth: Vec<f64> = (0..frames)
            .flat_map(|t| {
                let x = (t as f64 * 0.03).sin();
                [x, 1e-3 * t as f64, 2.0 * x, 5e-4]
            })
            .collect();
        let jumpy: Vec<f64> = (0..frames)
            .flat_map(|t| {
                let x = if t % 7 == 0 {
                    -1.0
                } else {
                    (t as f64 * 0.3).sin()
                };
                [x, 1e-3 * (t % 3) as f64, 2.0 * x, 5e-4]
            })
            .collect();
        let mut state = 1u64;
        let random: Vec<f64> = (0..4 * frames)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mut orders = Vec::new();
        for values in [&smooth, &jumpy, &random] {
            let q = Quantisation::fitting(values, 2, 16);
            let mut blob = Blob::default();
            blob.u8("pad", &[1, 2, 3]);
            blob.quantised("v", values, 4, 2, &q);
            let back = decode_quantised(&blob.raw, &blob.arrays[1]).unwrap();
            for (i, (a, b)) in values.iter().zip(&back).enumerate() {
                let tol = 0.5 * q.step[i % 2] * (1.0 + 1e-9);
                assert!((a - b).abs() <= tol, "value {i}: {a} came back as {b}");
            }
            orders.push(blob.arrays[1]["order"].as_u64().unwrap());
            assert!(q.resolution() < 1e-4);
            let packed = blob.finish();
            assert!(packed.raw_bytes > 0);
        }
        assert_eq!(orders[0], 2, "a smooth trajectory is extrapolated");
        assert_eq!(orders.len(), 3);
        assert_ne!(orders[2], 2, "noise is not extrapolated");
    }
}
