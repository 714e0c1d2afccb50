//! The crash-safe live log.
//!
//! While the loop runs, every served frame is appended to a journal next to the log,
//! `<log>.journal`, as one fixed-size checksummed record handed to the operating system
//! right after the frame is published (so a crash of the process loses nothing that was
//! served), and the journal is synced to disk once a second by a helper thread (so a
//! crash of the machine loses at most the last second). When the loop stops, the
//! journal becomes the log, a NumPy `.npz` written to a temporary file and renamed
//! into place, and the journal is removed. [`recover`] turns the journal of an
//! interrupted run into its log the same way, keeping every complete record.
//!
//! The log is a reconstruction file (docs/conventions.md §6: the keys `fastrod
//! reconstruct` writes) and also a marker recording of what the reconstructor was given
//! (`marker_position`, `marker_director`, `valid`, `marker_s`), so `fastrod reconstruct
//! run.npz` re-runs the session offline; plus `raw_marker_position`,
//! `raw_marker_director` (before the filter), `frame` (the input frame numbers, −1
//! without), `receipt_s`, `solve_latency_s`, `dropped_before`, `marker_names` and
//! `live` (the settings and exit statistics as JSON). `latency_s` is the time from the
//! receipt of a frame to its published output; `time` is the input's stamp.

use std::fs::{File, OpenOptions};
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use fastrod_core::{Arm, Mat3, Pose, Vec3};
use fastrod_io::npz::NpzOut;
use fastrod_solve::{FrameResult, MarkerStatus};
use serde::{Deserialize, Serialize};

const MAGIC: &[u8; 8] = b"FRLIVEJ3";

/// Why the log could not be written or recovered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file system refused.
    #[error("`{path}`: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
    /// A journal of an interrupted run is in the way.
    #[error(
        "`{journal}` holds the frames of an interrupted run; recover them with `fastrod live --recover {log}` (it writes {log}), or move the journal away"
    )]
    JournalExists {
        /// The journal.
        journal: String,
        /// The log it belongs to.
        log: String,
    },
    /// Not a journal, or one of another version.
    #[error("`{path}` is not a fastrod live journal: {reason}")]
    NotJournal {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The `.npz` could not be written.
    #[error(transparent)]
    Npz(#[from] fastrod_io::IoError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LogError + '_ {
    move |source| LogError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The journal that belongs to the log `log`: `<log>.journal`.
#[must_use]
pub fn journal_path(log: &Path) -> PathBuf {
    let mut s = log.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

/// What the journal's header records: everything the log needs besides the frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogHeader {
    /// The arm, as JSON (`Arm::to_json_string`).
    pub arm: String,
    /// The solver's name.
    pub solver: String,
    /// Coefficients per frame.
    pub parameters: usize,
    /// The marker names in the model's order.
    pub marker_names: Vec<String>,
    /// The settings of the run (free-form JSON, copied into the log's `live`).
    pub settings: serde_json::Value,
}

/// One served frame, as logged.
pub struct LogRecord<'a> {
    /// Input frame number (−1 without).
    pub frame: i64,
    /// Input time stamp \[s\].
    pub time: f64,
    /// Receipt, seconds since the loop started.
    pub receipt_s: f64,
    /// Receipt → published \[s\].
    pub latency_s: f64,
    /// Stale frames dropped just before this one.
    pub dropped_before: u64,
    /// Marker poses as received (in the base frame, before the filter; `None` occluded).
    pub raw: &'a [Option<Pose>],
    /// Marker poses given to the reconstructor (after the filter; `None` occluded).
    pub filtered: &'a [Option<Pose>],
    /// The reconstruction (its `latency` is the solve time).
    pub result: &'a FrameResult,
}

/// The layout of a record: word offsets of each field (8-byte words).
#[derive(Clone, Copy, Debug)]
struct Layout {
    m: usize,
    n: usize,
    p: usize,
}

impl Layout {
    const SCALARS: usize = 13; // frame, time, receipt, latency, solve, dropped, iterations, flagged, J, error, loss, converged, beyond_prior
    fn valid(&self) -> usize {
        Self::SCALARS
    }
    fn rejected(&self) -> usize {
        self.valid() + self.m
    }
    fn raw(&self) -> usize {
        self.rejected() + self.m
    }
    fn filtered(&self) -> usize {
        self.raw() + 12 * self.m
    }
    fn coefficients(&self) -> usize {
        self.filtered() + 12 * self.m
    }
    fn kappa(&self) -> usize {
        self.coefficients() + self.p
    }
    fn nu(&self) -> usize {
        self.kappa() + 3 * (self.n - 1)
    }
    fn position(&self) -> usize {
        self.nu() + 3 * self.n
    }
    fn director(&self) -> usize {
        self.position() + 3 * (self.n + 1)
    }
    /// Payload words.
    fn words(&self) -> usize {
        self.director() + 9 * self.n
    }
    /// Record bytes: index, payload, checksum.
    fn bytes(&self) -> usize {
        8 * (self.words() + 2)
    }
}

/// FNV-1a, 64 bit: a record's checksum (a torn or corrupted record is not taken).
fn checksum(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The journal writer (see the [module documentation](self)).
pub struct LiveLog {
    log: PathBuf,
    journal: PathBuf,
    file: File,
    layout: Layout,
    buffer: Vec<u8>,
    records: u64,
    stop: Arc<AtomicBool>,
    syncer: Option<JoinHandle<()>>,
}

impl LiveLog {
    /// Starts the journal of the log `log` for `header` (refusing to overwrite the
    /// journal of an interrupted run).
    ///
    /// # Errors
    /// [`LogError::JournalExists`], [`LogError::Io`].
    pub fn create(log: &Path, header: &LogHeader) -> Result<LiveLog, LogError> {
        let journal = journal_path(log);
        if journal.exists() {
            return Err(LogError::JournalExists {
                journal: journal.display().to_string(),
                log: log.display().to_string(),
            });
        }
        let arm = Arm::from_json_str(&header.arm).map_err(|e| LogError::NotJournal {
            path: journal.display().to_string(),
            reason: format!("the arm does not parse: {e}"),
        })?;
        let layout = Layout {
            m: header.marker_names.len(),
            n: arm.elements(),
            p: header.parameters,
        };
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&journal)
            .map_err(io(&journal))?;
        let json = serde_json::to_vec(header).expect("the header serialises");
        let mut head = Vec::with_capacity(16 + json.len());
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&(json.len() as u64).to_le_bytes());
        head.extend_from_slice(&json);
        file.write_all(&head).map_err(io(&journal))?;
        file.sync_all().map_err(io(&journal))?;
        let stop = Arc::new(AtomicBool::new(false));
        let syncer = {
            let file = file.try_clone().map_err(io(&journal))?;
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("fastrod-log-sync".into())
                .spawn(move || {
                    // sync once a second; wake often enough to stop promptly
                    let mut ticks = 0u32;
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(50));
                        ticks += 1;
                        if ticks.is_multiple_of(20) {
                            let _ = file.sync_data();
                        }
                    }
                })
                .map_err(io(&journal))?
        };
        Ok(LiveLog {
            log: log.to_path_buf(),
            journal,
            file,
            layout,
            buffer: Vec::with_capacity(layout.bytes()),
            records: 0,
            stop,
            syncer: Some(syncer),
        })
    }

    /// Frames logged so far.
    #[must_use]
    pub fn records(&self) -> u64 {
        self.records
    }

    /// The journal's path.
    #[must_use]
    pub fn journal(&self) -> &Path {
        &self.journal
    }

    /// Appends one served frame (one `write` to the journal).
    ///
    /// # Errors
    /// [`LogError::Io`].
    pub fn append(&mut self, r: &LogRecord<'_>) -> Result<(), LogError> {
        let l = self.layout;
        let b = &mut self.buffer;
        b.clear();
        let f = |b: &mut Vec<u8>, x: f64| b.extend_from_slice(&x.to_le_bytes());
        b.extend_from_slice(&self.records.to_le_bytes());
        b.extend_from_slice(&r.frame.to_le_bytes());
        f(b, r.time);
        f(b, r.receipt_s);
        f(b, r.latency_s);
        f(b, r.result.latency.as_secs_f64());
        b.extend_from_slice(&r.dropped_before.to_le_bytes());
        b.extend_from_slice(&u64::from(r.result.iterations).to_le_bytes());
        b.extend_from_slice(&u64::from(r.result.flagged()).to_le_bytes());
        f(b, r.result.objective());
        f(b, r.result.error());
        f(b, r.result.normalized_loss());
        b.extend_from_slice(&u64::from(r.result.converged).to_le_bytes());
        b.extend_from_slice(&u64::from(r.result.beyond_prior).to_le_bytes());
        for m in 0..l.m {
            b.extend_from_slice(&u64::from(r.raw[m].is_some()).to_le_bytes());
        }
        for m in 0..l.m {
            let rejected = r.result.markers.get(m) == Some(&MarkerStatus::Rejected);
            b.extend_from_slice(&u64::from(rejected).to_le_bytes());
        }
        for poses in [r.raw, r.filtered] {
            for p in poses.iter().take(l.m) {
                let (x, rot) = match p {
                    Some(p) => (p.position, p.lab_from_material),
                    None => (Vec3([f64::NAN; 3]), Mat3([[f64::NAN; 3]; 3])),
                };
                for v in x.0 {
                    f(b, v);
                }
                for row in rot.0 {
                    for v in row {
                        f(b, v);
                    }
                }
            }
        }
        for c in &r.result.coefficients {
            f(b, *c);
        }
        for v in r.result.strain.kappa.iter().chain(&r.result.strain.nu) {
            for x in v.0 {
                f(b, x);
            }
        }
        for v in &r.result.posture.position {
            for x in v.0 {
                f(b, x);
            }
        }
        for rot in &r.result.posture.lab_from_material {
            for row in rot.0 {
                for v in row {
                    f(b, v);
                }
            }
        }
        assert_eq!(
            b.len(),
            8 * (l.words() + 1),
            "a record of the journal's layout"
        );
        let sum = checksum(b);
        b.extend_from_slice(&sum.to_le_bytes());
        self.file.write_all(b).map_err(io(&self.journal))?;
        self.records += 1;
        Ok(())
    }

    /// Stops the journal and writes the log (see [`finalize`]) with `stats` (JSON) under
    /// `live`; removes the journal.
    ///
    /// # Errors
    /// [`LogError`]; the journal stays then, for [`recover`].
    pub fn finish(mut self, stats: &serde_json::Value) -> Result<Recovered, LogError> {
        self.stop_syncer();
        self.file.sync_all().map_err(io(&self.journal))?;
        let out = finalize(&self.journal, &self.log, Some(stats))?;
        std::fs::remove_file(&self.journal).map_err(io(&self.journal))?;
        Ok(out)
    }

    fn stop_syncer(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.syncer.take() {
            let _ = h.join();
        }
    }
}

impl Drop for LiveLog {
    fn drop(&mut self) {
        self.stop_syncer();
        let _ = self.file.sync_all();
    }
}

/// What a finished or recovered log holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Recovered {
    /// The log written.
    pub log: PathBuf,
    /// Frames in it.
    pub frames: usize,
    /// Bytes at the end of the journal that were not a complete, intact record
    /// (a write cut short by a crash).
    pub discarded_bytes: u64,
}

/// Turns the journal of an interrupted run (`<log>.journal`) into the log `log`,
/// keeping every complete record, and removes the journal.
///
/// # Errors
/// [`LogError`].
pub fn recover(log: &Path) -> Result<Recovered, LogError> {
    let journal = journal_path(log);
    if !journal.exists() {
        return Err(LogError::Io {
            path: journal.display().to_string(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no journal to recover (a run that stopped cleanly has already written its log)",
            ),
        });
    }
    let out = finalize(&journal, log, None)?;
    std::fs::remove_file(&journal).map_err(io(&journal))?;
    Ok(out)
}

struct Journal {
    header: LogHeader,
    arm: Arm,
    layout: Layout,
    data_start: u64,
    records: usize,
    discarded: u64,
}

fn open_journal(path: &Path) -> Result<Journal, LogError> {
    let not = |reason: String| LogError::NotJournal {
        path: path.display().to_string(),
        reason,
    };
    let mut file = File::open(path).map_err(io(path))?;
    let total = file.metadata().map_err(io(path))?.len();
    let mut head = [0u8; 16];
    file.read_exact(&mut head)
        .map_err(|_| not("shorter than its header".into()))?;
    if &head[..8] != MAGIC {
        return Err(not("it does not start with the journal's signature".into()));
    }
    let len = u64::from_le_bytes(head[8..16].try_into().expect("8 bytes"));
    if len > total.saturating_sub(16) {
        return Err(not(format!(
            "its header claims {len} bytes, the file is shorter"
        )));
    }
    let mut json = vec![0u8; len as usize];
    file.read_exact(&mut json).map_err(io(path))?;
    let header: LogHeader =
        serde_json::from_slice(&json).map_err(|e| not(format!("its header: {e}")))?;
    let arm = Arm::from_json_str(&header.arm).map_err(|e| not(format!("its arm: {e}")))?;
    let layout = Layout {
        m: header.marker_names.len(),
        n: arm.elements(),
        p: header.parameters,
    };
    let data_start = 16 + len;
    // count the intact records: consecutive index, matching checksum
    let mut reader = BufReader::new(file);
    let mut rec = vec![0u8; layout.bytes()];
    let mut records = 0usize;
    loop {
        match reader.read_exact(&mut rec) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(io(path)(e)),
        }
        let body = &rec[..rec.len() - 8];
        let sum = u64::from_le_bytes(rec[rec.len() - 8..].try_into().expect("8 bytes"));
        let index = u64::from_le_bytes(rec[..8].try_into().expect("8 bytes"));
        if sum != checksum(body) || index != records as u64 {
            break;
        }
        records += 1;
    }
    let used = data_start + (records * layout.bytes()) as u64;
    Ok(Journal {
        header,
        arm,
        layout,
        data_start,
        records,
        discarded: total - used,
    })
}

/// Reads `len` words at word `offset` of every intact record.
fn column(path: &Path, j: &Journal, offset: usize, len: usize) -> Result<Vec<u64>, LogError> {
    let mut file = File::open(path).map_err(io(path))?;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::Start(j.data_start)).map_err(io(path))?;
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let mut rec = vec![0u8; j.layout.bytes()];
    let mut out = Vec::with_capacity(j.records * len);
    for _ in 0..j.records {
        reader.read_exact(&mut rec).map_err(io(path))?;
        // word 0 is the record index
        let start = 8 * (1 + offset);
        out.extend(
            rec[start..start + 8 * len]
                .chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes"))),
        );
    }
    Ok(out)
}

fn floats(words: Vec<u64>) -> Vec<f64> {
    words.into_iter().map(f64::from_bits).collect()
}

/// `(T, k, 3)` per-frame vectors → `(T, 3, k)` (component-major, docs/conventions.md §6).
fn component_major(v: &[f64], t: usize, k: usize) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for f in 0..t {
        for j in 0..k {
            for a in 0..3 {
                out[(f * 3 + a) * k + j] = v[(f * k + j) * 3 + a];
            }
        }
    }
    out
}

/// Row-major `R` per (frame, item) → the row form `director[f, i, a, item] = R[a][i]`
/// (`(T, 3, 3, k)`, docs/conventions.md §6) when `item_last`, else `(T, k, 3, 3)` with
/// `[f, item, i, a] = R[a][i]` (the recording's marker layout).
fn row_form(v: &[f64], t: usize, k: usize, item_last: bool) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for f in 0..t {
        for j in 0..k {
            let r = &v[(f * k + j) * 9..(f * k + j) * 9 + 9];
            for i in 0..3 {
                for a in 0..3 {
                    let dst = if item_last {
                        ((f * 3 + i) * 3 + a) * k + j
                    } else {
                        ((f * k + j) * 3 + i) * 3 + a
                    };
                    out[dst] = r[a * 3 + i];
                }
            }
        }
    }
    out
}

/// Writes the log `log` from the journal at `journal` (atomically: a temporary file in
/// the log's folder, then renamed); `stats` (JSON) goes under `live` with the settings.
///
/// # Errors
/// [`LogError`].
pub fn finalize(
    journal: &Path,
    log: &Path,
    stats: Option<&serde_json::Value>,
) -> Result<Recovered, LogError> {
    let j = open_journal(journal)?;
    let (t, m, n, p) = (j.records, j.layout.m, j.layout.n, j.layout.p);
    let l = j.layout;
    let dir = log
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = log
        .file_name()
        .map_or_else(|| "log".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| -> Result<(), LogError> {
        let mut out = NpzOut::create(&tmp, false)?;
        let col = |off: usize, len: usize| column(journal, &j, off, len);
        out.f64("time", &[t], floats(col(1, 1)?))?;
        out.f64(
            "position",
            &[t, 3, n + 1],
            component_major(&floats(col(l.position(), 3 * (n + 1))?), t, n + 1),
        )?;
        out.f64(
            "director",
            &[t, 3, 3, n],
            row_form(&floats(col(l.director(), 9 * n)?), t, n, true),
        )?;
        out.f64(
            "kappa",
            &[t, 3, n - 1],
            component_major(&floats(col(l.kappa(), 3 * (n - 1))?), t, n - 1),
        )?;
        out.f64(
            "nu",
            &[t, 3, n],
            component_major(&floats(col(l.nu(), 3 * n)?), t, n),
        )?;
        out.f64("coefficients", &[t, p], floats(col(l.coefficients(), p)?))?;
        out.f64("J", &[t], floats(col(8, 1)?))?;
        out.f64("error", &[t], floats(col(9, 1)?))?;
        out.f64("latency_s", &[t], floats(col(3, 1)?))?;
        out.i64(
            "iterations",
            &[t],
            col(6, 1)?.into_iter().map(|w| w as i64).collect(),
        )?;
        out.bool(
            "flagged",
            &[t],
            col(7, 1)?.into_iter().map(|w| w != 0).collect(),
        )?;
        out.f64("normalized_loss", &[t], floats(col(10, 1)?))?;
        out.bool(
            "converged",
            &[t],
            col(11, 1)?.into_iter().map(|w| w != 0).collect(),
        )?;
        out.bool(
            "beyond_prior",
            &[t],
            col(12, 1)?.into_iter().map(|w| w != 0).collect(),
        )?;
        // a stream has no future frames: nothing is smoothed
        out.bool("smoothed", &[t], vec![false; t])?;
        out.bool(
            "rejected",
            &[t, m],
            col(l.rejected(), m)?.into_iter().map(|w| w != 0).collect(),
        )?;
        out.string("solver", &j.header.solver)?;
        fastrod_io::write_rod(&mut out, &j.arm)?;
        // the live extras
        out.i64(
            "frame",
            &[t],
            col(0, 1)?.into_iter().map(|w| w as i64).collect(),
        )?;
        out.f64("receipt_s", &[t], floats(col(2, 1)?))?;
        out.f64("solve_latency_s", &[t], floats(col(4, 1)?))?;
        out.i64(
            "dropped_before",
            &[t],
            col(5, 1)?.into_iter().map(|w| w as i64).collect(),
        )?;
        out.f64("marker_s", &[m], j.arm.marker_arc_lengths().to_vec())?;
        out.string(
            "marker_names",
            &serde_json::to_string(&j.header.marker_names).expect("names serialise"),
        )?;
        out.bool(
            "valid",
            &[t, m],
            col(l.valid(), m)?.into_iter().map(|w| w != 0).collect(),
        )?;
        for (prefix, offset) in [("raw_", l.raw()), ("", l.filtered())] {
            let words = floats(col(offset, 12 * m)?);
            let (mut x, mut r) = (Vec::with_capacity(t * m * 3), Vec::with_capacity(t * m * 9));
            for rec in words.chunks_exact(12) {
                x.extend_from_slice(&rec[..3]);
                r.extend_from_slice(&rec[3..]);
            }
            out.f64(&format!("{prefix}marker_position"), &[t, m, 3], x)?;
            out.f64(
                &format!("{prefix}marker_director"),
                &[t, m, 3, 3],
                row_form(&r, t, m, false),
            )?;
        }
        let mut live = serde_json::json!({ "settings": j.header.settings });
        if let Some(s) = stats {
            live["statistics"] = s.clone();
        } else {
            live["recovered"] = serde_json::json!({
                "frames": t,
                "discarded_bytes": j.discarded,
            });
        }
        out.string("live", &live.to_string())?;
        out.finish()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, log).map_err(io(log))?;
    Ok(Recovered {
        log: log.to_path_buf(),
        frames: t,
        discarded_bytes: j.discarded,
    })
}
