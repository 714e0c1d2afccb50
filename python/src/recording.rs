//! `fastrod.Recording` (a marker recording, docs/conventions.md §6) and
//! `fastrod.Reconstruction` (the reconstruction of one, as `fastrod reconstruct` writes it).

use fastrod_core::{Arm, MarkerFrame};
use fastrod_io::{MarkerRecording, Reconstruction};
use fastrod_solve::ReconstructionOutput;
use numpy::{PyArray1, PyArrayDyn};
use pyo3::prelude::*;

use crate::arm::PyArm;
use crate::arrays::{
    new_bool, new_f64, new_f64_unfilled, path_of, read_bool, read_f64, write_directors,
    write_points, write_positions, write_row_forms, write_vectors,
};
use crate::errors::{OrRaise, OrRaiseAt, folder_of, invalid};

/// Buffers for reading one frame's arrays.
#[derive(Default)]
pub struct ArrayScratch {
    pub position: Vec<f64>,
    pub director: Vec<f64>,
    pub valid: Vec<bool>,
}

impl ArrayScratch {
    /// Reads `marker_position (M, 3)`, `marker_director (M, 3, 3)` and `valid (M,)` (checked
    /// shapes and dtypes) for `arm`; whether `valid` was given.
    pub fn read(
        &mut self,
        arm: &Arm,
        marker_position: &Bound<'_, PyAny>,
        marker_director: &Bound<'_, PyAny>,
        valid: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let m = arm.marker_count();
        let name = arm.name();
        read_f64(
            marker_position,
            "marker_position",
            &[Some(m), Some(3)],
            &format!("one row `x y z` [m] per marker of the arm `{name}` ({m} markers)"),
            &mut self.position,
        )?;
        read_f64(
            marker_director,
            "marker_director",
            &[Some(m), Some(3), Some(3)],
            &format!(
                "per marker of the arm `{name}` ({m} markers) its directors d1, d2, d3 as rows (row form, docs/conventions.md §6)"
            ),
            &mut self.director,
        )?;
        match valid {
            Some(v) => {
                read_bool(
                    v,
                    "valid",
                    &[Some(m)],
                    &format!("one flag per marker of the arm `{name}` ({m} markers)"),
                    &mut self.valid,
                )?;
                Ok(true)
            }
            None => Ok(false),
        }
    }
}

/// Fills `frame` from the arrays of one frame (checked as [`ArrayScratch::read`], then as
/// the library checks frames: finite, orthonormal valid markers).
pub fn frame_from_arrays(
    arm: &Arm,
    marker_position: &Bound<'_, PyAny>,
    marker_director: &Bound<'_, PyAny>,
    valid: Option<&Bound<'_, PyAny>>,
    frame: &mut MarkerFrame,
    scratch: &mut ArrayScratch,
) -> PyResult<()> {
    let has_valid = scratch.read(arm, marker_position, marker_director, valid)?;
    frame
        .fill_from_arrays(
            &scratch.position,
            &scratch.director,
            has_valid.then_some(&scratch.valid[..]),
        )
        .or_raise()
}

/// A marker recording (docs/conventions.md §6): per frame the measured marker poses of an
/// arm, and which markers were seen.
///
/// ``Recording.load(path)`` reads a recording file (``.npz`` from ``fastrod markers``,
/// ``fastrod import`` or NumPy); ``Recording(marker_position, marker_director, valid=None,
/// *, time=None, arm=None, marker_s=None)`` makes one from arrays: ``marker_position
/// (T, M, 3)`` [m], ``marker_director (T, M, 3, 3)`` in row form
/// (``marker_director[t, m, i, :]`` = ``d_(i+1)`` of marker ``m``), ``valid (T, M)`` bool
/// (None: a marker holding NaN is occluded), ``time (T,)`` [s] (default ``0, 1, …``), and
/// the arm it was recorded on or the marker arc lengths ``marker_s (M,)``.
#[pyclass(name = "Recording", module = "fastrod", frozen)]
pub struct PyRecording {
    pub recording: MarkerRecording,
    /// Frame times (T,) [s].
    #[pyo3(get)]
    time: Py<PyArrayDyn<f64>>,
    /// Marker arc lengths (M,) [m].
    #[pyo3(get)]
    marker_s: Py<PyArrayDyn<f64>>,
    /// Measured marker positions (T, M, 3) [m].
    #[pyo3(get)]
    marker_position: Py<PyArrayDyn<f64>>,
    /// Measured marker directors (T, M, 3, 3), row form.
    #[pyo3(get)]
    marker_director: Py<PyArrayDyn<f64>>,
    /// Which markers were seen (T, M).
    #[pyo3(get)]
    valid: Py<PyArrayDyn<bool>>,
}

impl PyRecording {
    /// The Python object of a recording (its arrays built once).
    pub fn wrap(py: Python<'_>, recording: MarkerRecording) -> PyRecording {
        let t = recording.len();
        let m = recording.marker_s.len();
        let time = new_f64(py, &[t], |s| s.copy_from_slice(&recording.time)).unbind();
        let marker_s = new_f64(py, &[m], |s| s.copy_from_slice(&recording.marker_s)).unbind();
        let marker_position = new_f64(py, &[t, m, 3], |s| {
            for (o, f) in s.chunks_exact_mut(3 * m.max(1)).zip(&recording.frames) {
                write_points(o, &f.position);
            }
        })
        .unbind();
        let marker_director = new_f64(py, &[t, m, 3, 3], |s| {
            for (o, f) in s.chunks_exact_mut(9 * m.max(1)).zip(&recording.frames) {
                write_row_forms(o, &f.lab_from_material);
            }
        })
        .unbind();
        let flags: Vec<bool> = recording
            .frames
            .iter()
            .flat_map(|f| f.valid.iter().copied())
            .collect();
        let valid = new_bool(py, &[t, m], &flags).unbind();
        PyRecording {
            recording,
            time,
            marker_s,
            marker_position,
            marker_director,
            valid,
        }
    }

    /// A recording from arrays (see the class documentation); `arm` gives the marker arc
    /// lengths when `marker_s` is absent.
    pub fn from_arrays(
        marker_position: &Bound<'_, PyAny>,
        marker_director: &Bound<'_, PyAny>,
        valid: Option<&Bound<'_, PyAny>>,
        time: Option<&Bound<'_, PyAny>>,
        arm: Option<&Arm>,
        marker_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<MarkerRecording> {
        let mut position = Vec::new();
        let shape = read_f64(
            marker_position,
            "marker_position",
            &[None, None, Some(3)],
            "per frame one row `x y z` [m] per marker: (T, M, 3)",
            &mut position,
        )?;
        let (t, m) = (shape[0], shape[1]);
        let mut director = Vec::new();
        read_f64(
            marker_director,
            "marker_director",
            &[Some(t), Some(m), Some(3), Some(3)],
            "per frame and marker the directors d1, d2, d3 as rows (row form): (T, M, 3, 3), T and M as in `marker_position`",
            &mut director,
        )?;
        let mut flags = Vec::new();
        if let Some(v) = valid {
            read_bool(
                v,
                "valid",
                &[Some(t), Some(m)],
                "one flag per frame and marker: (T, M), T and M as in `marker_position`",
                &mut flags,
            )?;
        }
        let times = match time {
            Some(obj) => {
                let mut buf = Vec::new();
                read_f64(obj, "time", &[Some(t)], "one time [s] per frame", &mut buf)?;
                if buf.iter().any(|x| !x.is_finite()) {
                    return Err(invalid(
                        "`time` holds NaN or infinity; times must be finite",
                    ));
                }
                buf
            }
            None => (0..t).map(|i| i as f64).collect(),
        };
        let marker_s = match (marker_s, arm) {
            (Some(obj), _) => {
                let mut buf = Vec::new();
                read_f64(
                    obj,
                    "marker_s",
                    &[Some(m)],
                    "one arc length [m] per marker, as in `marker_position`",
                    &mut buf,
                )?;
                buf
            }
            (None, Some(arm)) => arm.marker_arc_lengths().to_vec(),
            (None, None) => {
                return Err(invalid(
                    "a recording needs its markers' arc lengths: pass `arm=` (the arm it was recorded on) or `marker_s=`",
                ));
            }
        };
        if let Some(arm) = arm
            && marker_s.len() != arm.marker_count()
        {
            return Err(invalid(format!(
                "`marker_position` has {m} markers per frame but the arm `{}` has {}: record every marker of the arm (mark missing ones invalid)",
                arm.name(),
                arm.marker_count()
            )));
        }
        let mut frames = Vec::with_capacity(t);
        for i in 0..t {
            let mut f = MarkerFrame::empty(m);
            f.fill_from_arrays(
                &position[i * 3 * m..(i + 1) * 3 * m],
                &director[i * 9 * m..(i + 1) * 9 * m],
                valid.map(|_| &flags[i * m..(i + 1) * m]),
            )
            .map_err(|e| invalid(format!("frame {i}: {e}")))?;
            frames.push(f);
        }
        Ok(MarkerRecording {
            arm: arm.cloned(),
            time: times,
            marker_s,
            frames,
            truth: None,
            input: Default::default(),
        })
    }
}

#[pymethods]
impl PyRecording {
    #[new]
    #[pyo3(signature = (marker_position, marker_director, valid = None, *, time = None, arm = None, marker_s = None))]
    fn new(
        py: Python<'_>,
        marker_position: &Bound<'_, PyAny>,
        marker_director: &Bound<'_, PyAny>,
        valid: Option<&Bound<'_, PyAny>>,
        time: Option<&Bound<'_, PyAny>>,
        arm: Option<PyRef<'_, PyArm>>,
        marker_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyRecording> {
        let recording = PyRecording::from_arrays(
            marker_position,
            marker_director,
            valid,
            time,
            arm.as_ref().map(|a| &a.arm),
            marker_s,
        )?;
        Ok(PyRecording::wrap(py, recording))
    }

    /// Reads a marker recording file (``.npz``, docs/conventions.md §6; plain or compressed).
    ///
    /// Raises FileNotFoundError when the file is missing, FastrodError when it is not a
    /// valid recording (the message names the array).
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<PyRecording> {
        let path = path_of(path, "path")?;
        let recording = py
            .detach(|| MarkerRecording::read_npz(&path))
            .or_raise_at(&path)?;
        Ok(PyRecording::wrap(py, recording))
    }

    /// Writes the recording as ``.npz`` (docs/conventions.md §6), atomically.
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let path = path_of(path, "path")?;
        py.detach(|| self.recording.write_npz(&path))
            .or_raise_at(&folder_of(&path))
    }

    /// The arm the file names (embedded in it), if any.
    #[getter]
    fn arm(&self) -> Option<PyArm> {
        self.recording.arm.clone().map(|arm| PyArm { arm })
    }

    /// Whether the file carries ground truth (``true_position``, …).
    #[getter]
    fn has_truth(&self) -> bool {
        self.recording.truth.is_some()
    }

    fn __len__(&self) -> usize {
        self.recording.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording(frames={}, markers={}, arm={})",
            self.recording.len(),
            self.recording.marker_s.len(),
            self.recording
                .arm
                .as_ref()
                .map_or("None".to_string(), |a| format!("{:?}", a.name()))
        )
    }
}

/// The reconstruction of a recording (``Reconstructor.reconstruct_recording``): the arrays
/// of a reconstruction file (docs/conventions.md §6), the same numbers that
/// ``fastrod reconstruct`` writes, frames along axis 0.
///
/// ``position (T, 3, n+1)``, ``director (T, 3, 3, n)`` (row form), ``kappa (T, 3, n-1)``,
/// ``nu (T, 3, n)``, ``coefficients (T, P)``, ``J``, ``error`` (``e_t = Φ/N_m``),
/// ``normalized_loss``, ``latency_s`` (T,), ``iterations`` (T,) int64, ``flagged``,
/// ``beyond_prior``, ``smoothed`` (T,) bool; ``covariance (T, P, P)`` (``lm``, ``nn+lm`` with ``covariance=True``) or
/// ``strain_variance (T, N)`` (``lm-full`` with ``covariance=True``), else None.
#[pyclass(name = "Reconstruction", module = "fastrod", frozen)]
pub struct PyReconstruction {
    /// Frame times (T,) [s].
    #[pyo3(get)]
    time: Py<PyArrayDyn<f64>>,
    /// Node positions (T, 3, n+1) [m].
    #[pyo3(get)]
    position: Py<PyArrayDyn<f64>>,
    /// Element directors (T, 3, 3, n), row form.
    #[pyo3(get)]
    director: Py<PyArrayDyn<f64>>,
    /// Curvature and twist (T, 3, n−1) [1/m].
    #[pyo3(get)]
    kappa: Py<PyArrayDyn<f64>>,
    /// Shear and stretch (T, 3, n).
    #[pyo3(get)]
    nu: Py<PyArrayDyn<f64>>,
    /// Basis coefficients (T, P) (P = 0 for lm-full and fb).
    #[pyo3(get)]
    coefficients: Py<PyArrayDyn<f64>>,
    /// ``J`` per frame (T,) (NaN when flagged).
    #[pyo3(get, name = "J")]
    objective: Py<PyArrayDyn<f64>>,
    /// ``e_t = Φ/N_m`` per frame (T,).
    #[pyo3(get)]
    error: Py<PyArrayDyn<f64>>,
    /// ``J/(η·N_m)`` per frame (T,).
    #[pyo3(get)]
    normalized_loss: Py<PyArrayDyn<f64>>,
    /// Wall time per frame (T,) [s].
    #[pyo3(get)]
    latency_s: Py<PyArrayDyn<f64>>,
    /// Solver iterations per frame (T,).
    #[pyo3(get)]
    iterations: Py<PyArray1<i64>>,
    /// Whether each frame was flagged (no valid marker; or an occluded one for ``nn``).
    #[pyo3(get)]
    flagged: Py<PyArrayDyn<bool>>,
    /// Whether each frame's ``nn+map`` answer lay beyond the prior's χ² threshold.
    #[pyo3(get)]
    beyond_prior: Py<PyArrayDyn<bool>>,
    /// Whether the smoother served each frame (``temporal="smoother"``, or ``nn+map``'s
    /// takes with a frame beyond the prior; docs/estimation.md).
    #[pyo3(get)]
    smoothed: Py<PyArrayDyn<bool>>,
    /// Posterior covariance of the coefficients (T, P, P), or None.
    #[pyo3(get)]
    covariance: Option<Py<PyArrayDyn<f64>>>,
    /// Posterior variance of each free strain of lm-full (T, N), or None.
    #[pyo3(get)]
    strain_variance: Option<Py<PyArrayDyn<f64>>>,
    /// The solver's name.
    #[pyo3(get)]
    solver: String,
    /// The summary ``fastrod reconstruct`` prints (statistics of J, the errors, timing).
    #[pyo3(get)]
    summary: String,
    reconstruction: Reconstruction,
}

/// Fills `out` frame by frame (`len` values a frame) by `fill`.
fn per_frame(
    out: &mut [f64],
    len: usize,
    frames: &[fastrod_io::ReconstructedFrame],
    fill: impl Fn(&mut [f64], &fastrod_io::ReconstructedFrame),
) {
    if len > 0 {
        for (o, f) in out.chunks_exact_mut(len).zip(frames) {
            fill(o, f);
        }
    }
}

/// Rows of equal length one after the other into `out`.
fn stack_rows(out: &mut [f64], rows: &[Vec<f64>]) {
    let len = rows.first().map_or(0, Vec::len);
    if len > 0 {
        for (o, row) in out.chunks_exact_mut(len).zip(rows) {
            o.copy_from_slice(row);
        }
    }
}

impl PyReconstruction {
    /// The Python object of a reconstructed recording. The arrays are made with the GIL
    /// and filled without it (12 kB a frame for BR2: 0.1 s for 20 000 frames that other
    /// Python threads would otherwise wait through).
    pub fn wrap(py: Python<'_>, out: ReconstructionOutput) -> PyReconstruction {
        let r = out.reconstruction;
        let t = r.frames.len();
        let n = r.arm.elements();
        let p = r.frames.first().map_or(0, |f| f.coefficients.len());
        let (position, mut position_buf) = new_f64_unfilled(py, &[t, 3, n + 1]);
        let (director, mut director_buf) = new_f64_unfilled(py, &[t, 3, 3, n]);
        let (kappa, mut kappa_buf) = new_f64_unfilled(py, &[t, 3, n - 1]);
        let (nu, mut nu_buf) = new_f64_unfilled(py, &[t, 3, n]);
        let (coefficients, mut coefficients_buf) = new_f64_unfilled(py, &[t, p]);
        let (time, mut time_buf) = new_f64_unfilled(py, &[t]);
        let (objective, mut objective_buf) = new_f64_unfilled(py, &[t]);
        let (error, mut error_buf) = new_f64_unfilled(py, &[t]);
        let (normalized_loss, mut loss_buf) = new_f64_unfilled(py, &[t]);
        let (latency_s, mut latency_buf) = new_f64_unfilled(py, &[t]);
        // (array, (its buffer, the rows to stack)): the arrays stay here, the buffers go
        let (covariance, mut covariance_buf) = match out.covariance.as_deref() {
            Some(rows) => {
                let (a, b) = new_f64_unfilled(py, &[t, p, p]);
                (Some(a), Some((b, rows)))
            }
            None => (None, None),
        };
        let (strain_variance, mut variance_buf) = match out.variance.as_deref() {
            Some(rows) => {
                let len = rows.first().map_or(0, Vec::len);
                let (a, b) = new_f64_unfilled(py, &[t, len]);
                (Some(a), Some((b, rows)))
            }
            None => (None, None),
        };
        let frames = &r.frames[..];
        py.detach(|| {
            per_frame(position_buf.slice(), 3 * (n + 1), frames, |o, f| {
                write_positions(o, &f.posture);
            });
            per_frame(director_buf.slice(), 9 * n, frames, |o, f| {
                write_directors(o, &f.posture);
            });
            per_frame(kappa_buf.slice(), 3 * (n - 1), frames, |o, f| {
                write_vectors(o, &f.strain.kappa);
            });
            per_frame(nu_buf.slice(), 3 * n, frames, |o, f| {
                write_vectors(o, &f.strain.nu);
            });
            per_frame(coefficients_buf.slice(), p, frames, |o, f| {
                o.copy_from_slice(&f.coefficients);
            });
            time_buf.slice().copy_from_slice(&r.time);
            for (buf, g) in [
                (
                    &mut objective_buf,
                    (|f| f.objective) as fn(&fastrod_io::ReconstructedFrame) -> f64,
                ),
                (&mut error_buf, |f| f.error),
                (&mut loss_buf, |f| f.normalized_loss),
                (&mut latency_buf, |f| f.latency_s),
            ] {
                per_frame(buf.slice(), 1, frames, |o, f| o[0] = g(f));
            }
            for (buf, rows) in covariance_buf.iter_mut().chain(variance_buf.iter_mut()) {
                stack_rows(buf.slice(), rows);
            }
        });
        let iterations: Vec<i64> = r.frames.iter().map(|f| i64::from(f.iterations)).collect();
        let flagged: Vec<bool> = r.frames.iter().map(|f| f.flagged).collect();
        let beyond_prior: Vec<bool> = r.frames.iter().map(|f| f.beyond_prior).collect();
        let smoothed: Vec<bool> = r.frames.iter().map(|f| f.smoothed).collect();
        PyReconstruction {
            time: time.unbind(),
            position: position.unbind(),
            director: director.unbind(),
            kappa: kappa.unbind(),
            nu: nu.unbind(),
            coefficients: coefficients.unbind(),
            objective: objective.unbind(),
            error: error.unbind(),
            normalized_loss: normalized_loss.unbind(),
            latency_s: latency_s.unbind(),
            iterations: PyArray1::from_vec(py, iterations).unbind(),
            flagged: new_bool(py, &[t], &flagged).unbind(),
            beyond_prior: new_bool(py, &[t], &beyond_prior).unbind(),
            smoothed: new_bool(py, &[t], &smoothed).unbind(),
            covariance: covariance.map(Bound::unbind),
            strain_variance: strain_variance.map(Bound::unbind),
            solver: r.solver.clone(),
            summary: out.summary.report(),
            reconstruction: r,
        }
    }
}

#[pymethods]
impl PyReconstruction {
    /// Writes the reconstruction file (``.npz``, docs/conventions.md §6) exactly as
    /// ``fastrod reconstruct --out`` does, atomically.
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let path = path_of(path, "path")?;
        py.detach(|| self.reconstruction.write_npz(&path))
            .or_raise_at(&folder_of(&path))
    }

    /// The arm.
    #[getter]
    fn arm(&self) -> PyArm {
        PyArm {
            arm: self.reconstruction.arm.clone(),
        }
    }

    fn __len__(&self) -> usize {
        self.reconstruction.frames.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Reconstruction(frames={}, solver={:?}, arm={:?})",
            self.reconstruction.frames.len(),
            self.solver,
            self.reconstruction.arm.name()
        )
    }
}
