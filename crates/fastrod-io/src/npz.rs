//! Reading and writing NumPy `.npz` archives.
//!
//! Arrays go through `ndarray-npy` (`.npy` members); the archive itself through `zip`, so
//! that one reader takes both `numpy.savez` (stored) and `numpy.savez_compressed`
//! (deflate) files, widens `f32` to `f64` where the schema names `f64`, and reads 0-d
//! unicode strings (the embedded arm description), which `ndarray-npy` does not support:
//! that one `.npy` form (`'<U…'`, shape `()`) is written and parsed here by hand.

use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;

use ndarray::{ArrayD, IxDyn};
use ndarray_npy::{ReadNpyError, ReadNpyExt, WriteNpyExt};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipArchive, ZipWriter};

use crate::IoError;
use crate::atomic::AtomicFile;

/// An `.npz` archive read into memory.
pub struct NpzIn {
    path: String,
    members: HashMap<String, Vec<u8>>,
}

fn io_err(path: &str, source: std::io::Error) -> IoError {
    IoError::Io {
        path: path.to_string(),
        source,
    }
}

impl NpzIn {
    /// Reads every member of the archive at `path`.
    ///
    /// # Errors
    /// [`IoError::Io`] when the file cannot be opened, [`IoError::NotNpz`] when it is not a
    /// complete zip archive.
    pub fn open(path: &Path) -> Result<NpzIn, IoError> {
        let p = path.display().to_string();
        let file = File::open(path).map_err(|e| io_err(&p, e))?;
        let mut zip = ZipArchive::new(file).map_err(|e| IoError::NotNpz {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let mut members = HashMap::new();
        for i in 0..zip.len() {
            let mut entry = zip.by_index(i).map_err(|e| IoError::NotNpz {
                path: p.clone(),
                reason: e.to_string(),
            })?;
            let name = entry.name().trim_end_matches(".npy").to_string();
            let mut bytes = Vec::with_capacity(entry.size() as usize);
            entry.read_to_end(&mut bytes).map_err(|e| IoError::NotNpz {
                path: p.clone(),
                reason: format!("member `{name}`: {e}"),
            })?;
            members.insert(name, bytes);
        }
        Ok(NpzIn { path: p, members })
    }

    /// The file's path, for messages.
    #[must_use]
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Whether the archive has an array `name`.
    #[must_use]
    pub fn has(&self, name: &str) -> bool {
        self.members.contains_key(name)
    }

    /// Array names, sorted.
    #[must_use]
    pub fn names(&self) -> Vec<&str> {
        let mut v: Vec<&str> = self.members.keys().map(String::as_str).collect();
        v.sort_unstable();
        v
    }

    fn bytes(&self, name: &str, hint: &str) -> Result<&[u8], IoError> {
        self.members
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| IoError::MissingArray {
                path: self.path.clone(),
                array: name.to_string(),
                hint: hint.to_string(),
            })
    }

    fn dtype_err(&self, name: &str, e: ReadNpyError) -> IoError {
        IoError::DType {
            path: self.path.clone(),
            array: name.to_string(),
            reason: e.to_string(),
        }
    }

    /// Array `name` as `f64` (an `f32` array is widened). `hint` is appended to the message
    /// when the array is missing.
    ///
    /// # Errors
    /// [`IoError::MissingArray`] or [`IoError::DType`].
    pub fn f64(&self, name: &str, hint: &str) -> Result<ArrayD<f64>, IoError> {
        let b = self.bytes(name, hint)?;
        match ArrayD::<f64>::read_npy(b) {
            Ok(a) => Ok(a),
            Err(ReadNpyError::WrongDescriptor(_)) => ArrayD::<f32>::read_npy(b)
                .map(|a| a.mapv(f64::from))
                .map_err(|e| self.dtype_err(name, e)),
            Err(e) => Err(self.dtype_err(name, e)),
        }
    }

    /// Array `name` as `i64` (`i32`, `u32`, `u8` are widened).
    ///
    /// # Errors
    /// [`IoError::MissingArray`] or [`IoError::DType`].
    pub fn i64(&self, name: &str, hint: &str) -> Result<ArrayD<i64>, IoError> {
        let b = self.bytes(name, hint)?;
        match ArrayD::<i64>::read_npy(b) {
            Ok(a) => Ok(a),
            Err(ReadNpyError::WrongDescriptor(_)) => {
                if let Ok(a) = ArrayD::<i32>::read_npy(b) {
                    return Ok(a.mapv(i64::from));
                }
                if let Ok(a) = ArrayD::<u32>::read_npy(b) {
                    return Ok(a.mapv(i64::from));
                }
                ArrayD::<u8>::read_npy(b)
                    .map(|a| a.mapv(i64::from))
                    .map_err(|e| self.dtype_err(name, e))
            }
            Err(e) => Err(self.dtype_err(name, e)),
        }
    }

    /// Array `name` as `bool` (integer 0/1 arrays are accepted).
    ///
    /// # Errors
    /// [`IoError::MissingArray`] or [`IoError::DType`].
    pub fn bool(&self, name: &str, hint: &str) -> Result<ArrayD<bool>, IoError> {
        let b = self.bytes(name, hint)?;
        match ArrayD::<bool>::read_npy(b) {
            Ok(a) => Ok(a),
            Err(ReadNpyError::WrongDescriptor(_)) => {
                self.i64(name, hint).map(|a| a.mapv(|v| v != 0))
            }
            Err(e) => Err(self.dtype_err(name, e)),
        }
    }

    /// A 0-d string array (`'<U…'` or `'|S…'`), as NumPy writes `np.savez(f, arm=json)`.
    ///
    /// # Errors
    /// [`IoError::MissingArray`] or [`IoError::DType`].
    pub fn string(&self, name: &str, hint: &str) -> Result<String, IoError> {
        let b = self.bytes(name, hint)?;
        parse_string_npy(b).map_err(|reason| IoError::DType {
            path: self.path.clone(),
            array: name.to_string(),
            reason,
        })
    }

    /// A 0-d (or one-element) `f64` scalar.
    ///
    /// # Errors
    /// As [`f64`](Self::f64), and [`IoError::Shape`] for more than one element.
    pub fn scalar(&self, name: &str, hint: &str) -> Result<f64, IoError> {
        let a = self.f64(name, hint)?;
        if a.len() != 1 {
            return Err(IoError::Shape {
                path: self.path.clone(),
                array: name.to_string(),
                expected: "() (a scalar)".into(),
                got: a.shape().to_vec(),
            });
        }
        Ok(*a.iter().next().expect("one element"))
    }

    /// Checks that `a` has `expected` shape; `names` spells the axes for the message.
    ///
    /// # Errors
    /// [`IoError::Shape`].
    pub fn expect_shape<T>(
        &self,
        name: &str,
        a: &ArrayD<T>,
        expected: &[usize],
        names: &str,
    ) -> Result<(), IoError> {
        if a.shape() != expected {
            return Err(IoError::Shape {
                path: self.path.clone(),
                array: name.to_string(),
                expected: format!("{names} = {expected:?}"),
                got: a.shape().to_vec(),
            });
        }
        Ok(())
    }

    /// The schema check of a numeric array: [`expect_shape`](Self::expect_shape), then
    /// [`expect_finite`](Self::expect_finite).
    ///
    /// # Errors
    /// [`IoError::Shape`] or [`IoError::NonFinite`].
    pub fn expect_shape_finite(
        &self,
        name: &str,
        a: &ArrayD<f64>,
        expected: &[usize],
        names: &str,
    ) -> Result<(), IoError> {
        self.expect_shape(name, a, expected, names)?;
        self.expect_finite(name, a)
    }

    /// Array `name` as a finite `f64` vector of any length (its length sets the axis
    /// `names`, e.g. `"(T)"`); `hint` as in [`f64`](Self::f64).
    ///
    /// # Errors
    /// [`IoError::MissingArray`], [`IoError::DType`], [`IoError::Shape`] (not 1-D) or
    /// [`IoError::NonFinite`].
    pub fn f64_vector(&self, name: &str, hint: &str, names: &str) -> Result<ArrayD<f64>, IoError> {
        let a = self.f64(name, hint)?;
        self.expect_shape_finite(name, &a, &[a.len()], names)?;
        Ok(a)
    }

    /// Checks that every value of `a` is finite; frames are the first axis.
    ///
    /// # Errors
    /// [`IoError::NonFinite`] naming the first bad frame.
    pub fn expect_finite(&self, name: &str, a: &ArrayD<f64>) -> Result<(), IoError> {
        if let Some(i) = a.iter().position(|v| !v.is_finite()) {
            let per_frame = if a.ndim() > 1 {
                a.len() / a.shape()[0].max(1)
            } else {
                1
            };
            return Err(IoError::NonFinite {
                path: self.path.clone(),
                array: name.to_string(),
                frame: i / per_frame.max(1),
            });
        }
        Ok(())
    }
}

fn parse_string_npy(b: &[u8]) -> Result<String, String> {
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" {
        return Err("not a .npy member".into());
    }
    let major = b[6];
    let (len, start) = match major {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        2 | 3 => {
            if b.len() < 12 {
                return Err("truncated .npy header".into());
            }
            (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12)
        }
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = std::str::from_utf8(b.get(start..start + len).ok_or("truncated .npy header")?)
        .map_err(|_| "the .npy header is not text")?;
    let descr = header
        .split("'descr':")
        .nth(1)
        .and_then(|r| r.split('\'').nth(1))
        .ok_or("no 'descr' in the .npy header")?;
    let shape = header
        .split("'shape':")
        .nth(1)
        .ok_or("no 'shape' in the .npy header")?;
    let shape = shape.trim_start();
    if !(shape.starts_with("()") || shape.starts_with("(1,)")) {
        return Err("expected a 0-d string array".into());
    }
    let data = &b[start + len..];
    if let Some(n) = descr.strip_prefix("<U") {
        let n: usize = n
            .parse()
            .map_err(|_| format!("bad string type `{descr}`"))?;
        let bytes = data.get(..4 * n).ok_or("string data truncated")?;
        let s: Option<String> = bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .take_while(|&u| u != 0)
            .map(char::from_u32)
            .collect();
        s.ok_or_else(|| "string data is not valid UTF-32".into())
    } else if let Some(n) = descr.strip_prefix("|S") {
        let n: usize = n
            .parse()
            .map_err(|_| format!("bad string type `{descr}`"))?;
        let bytes = data.get(..n).ok_or("string data truncated")?;
        let end = bytes.iter().position(|&c| c == 0).unwrap_or(n);
        String::from_utf8(bytes[..end].to_vec()).map_err(|_| "string data is not UTF-8".into())
    } else {
        Err(format!("expected a string array, found type `{descr}`"))
    }
}

/// A 0-d unicode `.npy` (format 1.0, `'<U{len}'`, UTF-32LE), as `numpy.save` writes a `str`.
fn string_npy(s: &str) -> Vec<u8> {
    let chars: Vec<char> = s.chars().collect();
    let n = chars.len().max(1);
    let dict = format!("{{'descr': '<U{n}', 'fortran_order': False, 'shape': (), }}");
    // magic (6) + version (2) + length (2) + header, padded with spaces and '\n' to 64 bytes
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let mut header = dict;
    header.push_str(&" ".repeat(pad));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 4 * n);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for c in &chars {
        out.extend_from_slice(&(*c as u32).to_le_bytes());
    }
    if chars.is_empty() {
        out.extend_from_slice(&[0; 4]);
    }
    out
}

/// Writes an `.npz` archive member by member; call [`finish`](Self::finish) at the end.
///
/// The archive is an [`AtomicFile`]: it appears under its name only when
/// [`finish`](Self::finish) succeeds; dropped before (an error, a panic) or killed, it
/// leaves nothing, and an older file of that name stays as it was. Entries carry a fixed
/// timestamp, so the same arrays give the same bytes.
pub struct NpzOut {
    path: String,
    zip: ZipWriter<AtomicFile>,
    options: SimpleFileOptions,
}

impl NpzOut {
    /// Starts writing `path` (replaced at [`finish`](Self::finish)); `compress` chooses
    /// deflate (`savez_compressed`) over stored (`savez`).
    ///
    /// # Errors
    /// [`IoError::Io`] when the file cannot be created.
    pub fn create(path: &Path, compress: bool) -> Result<NpzOut, IoError> {
        let p = path.display().to_string();
        let file = AtomicFile::create(path)?;
        let method = if compress {
            CompressionMethod::Deflated
        } else {
            CompressionMethod::Stored
        };
        let options = SimpleFileOptions::default()
            .compression_method(method)
            .last_modified_time(DateTime::default())
            .large_file(true);
        Ok(NpzOut {
            path: p,
            zip: ZipWriter::new(file),
            options,
        })
    }

    fn member(&mut self, name: &str, bytes: &[u8]) -> Result<(), IoError> {
        let p = self.path.clone();
        self.zip
            .start_file(format!("{name}.npy"), self.options)
            .map_err(|e| io_err(&p, std::io::Error::other(e)))?;
        self.zip.write_all(bytes).map_err(|e| io_err(&p, e))
    }

    /// Adds an `f64` array of shape `shape` from row-major `data`.
    ///
    /// # Errors
    /// [`IoError::Io`].
    ///
    /// # Panics
    /// If `data.len()` is not the product of `shape`.
    pub fn f64(&mut self, name: &str, shape: &[usize], data: Vec<f64>) -> Result<(), IoError> {
        let a = ArrayD::from_shape_vec(IxDyn(shape), data).expect("data matches its shape");
        self.array(name, &a)
    }

    /// Adds an `i64` array.
    ///
    /// # Errors
    /// [`IoError::Io`].
    ///
    /// # Panics
    /// If `data.len()` is not the product of `shape`.
    pub fn i64(&mut self, name: &str, shape: &[usize], data: Vec<i64>) -> Result<(), IoError> {
        let a = ArrayD::from_shape_vec(IxDyn(shape), data).expect("data matches its shape");
        self.array(name, &a)
    }

    /// Adds a `bool` array.
    ///
    /// # Errors
    /// [`IoError::Io`].
    ///
    /// # Panics
    /// If `data.len()` is not the product of `shape`.
    pub fn bool(&mut self, name: &str, shape: &[usize], data: Vec<bool>) -> Result<(), IoError> {
        let a = ArrayD::from_shape_vec(IxDyn(shape), data).expect("data matches its shape");
        self.array(name, &a)
    }

    /// Adds any array `ndarray-npy` can write.
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn array<T: WriteNpyExt>(&mut self, name: &str, a: &T) -> Result<(), IoError> {
        let mut bytes = Vec::new();
        a.write_npy(&mut bytes)
            .map_err(|e| io_err(&self.path, std::io::Error::other(e.to_string())))?;
        self.member(name, &bytes)
    }

    /// Adds a 0-d unicode string.
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn string(&mut self, name: &str, s: &str) -> Result<(), IoError> {
        self.member(name, &string_npy(s))
    }

    /// Writes the central directory and puts the complete file in place.
    ///
    /// # Errors
    /// [`IoError::Io`]; nothing is then left at the path.
    pub fn finish(self) -> Result<(), IoError> {
        let p = self.path;
        let f = self
            .zip
            .finish()
            .map_err(|e| io_err(&p, std::io::Error::other(e)))?;
        f.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_round_trip() {
        for s in ["", "br2", "{\"name\":\"κ°\"}", &"x".repeat(200)] {
            let b = string_npy(s);
            assert_eq!((10 + u16::from_le_bytes([b[8], b[9]]) as usize) % 64, 0);
            assert_eq!(parse_string_npy(&b).unwrap(), s);
        }
    }
}
