//! `fastrod.Reconstructor`: the library's one-frame reconstructor
//! (`fastrod_solve::Reconstructor`), frame by frame from NumPy arrays, and over whole
//! recordings with the GIL released.

use std::sync::{Arc, Mutex, MutexGuard};

use fastrod_core::{InitialGuess, Posture};
use fastrod_io::MarkerRecording;
use fastrod_solve::{
    FrameResult, FrameStatus, Reconstructor, ReconstructorOptions, RecordingOptions, SolverKind,
};
use numpy::{PyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arm::PyArm;
use crate::arrays::{path_of, write_directors, write_positions, write_vectors};
use crate::errors::{OrRaise, OrRaiseAt, invalid};
use crate::model::{PyBasis, PyModel};
use crate::recording::{ArrayScratch, PyReconstruction, PyRecording};

/// A non-negative count from Python (an `int`), as the library's `u32`.
fn count(value: Option<i64>, name: &str) -> PyResult<Option<u32>> {
    value
        .map(|v| {
            u32::try_from(v).map_err(|_| {
                invalid(format!(
                    "{name} = {v} is out of range: a count of iterations, 0 to {}",
                    u32::MAX
                ))
            })
        })
        .transpose()
}

/// The fields of a status.
fn status_name(s: FrameStatus) -> &'static str {
    match s {
        FrameStatus::Reconstructed => "reconstructed",
        FrameStatus::NoValidMarkers => "no_valid_markers",
        FrameStatus::Occluded => "occluded",
        _ => "flagged",
    }
}

/// Turns marker poses into the posture and strains of the arm, frame after frame
/// (docs/conventions.md §4: it minimises ``J = U + η/2·Φ``).
///
/// ``Reconstructor(source, solver=None, *, refine_steps=None, warm_start=True, huber=None,
/// covariance=False, eta=None, lm_iterations=None, lm_tolerance=None, fb_iterations=None,
/// fb_step=None, fb_tolerance=None)``
///
/// ``source`` is a ``Model`` (or the path of a model file): ``nn+lm`` by default, also
/// ``nn``, ``lm`` (in the model's basis), ``lm-full``, ``fb``; a ``Basis``: ``lm`` by
/// default, also ``lm-full``, ``fb``; an ``Arm``: ``lm-full`` by default, or ``fb``.
/// ``refine_steps`` caps the Levenberg–Marquardt steps after the network (``nn+lm``,
/// default 2); ``warm_start`` starts ``lm``, ``lm-full``, ``fb`` from the previous frame's
/// answer; ``huber`` is the Huber threshold on a marker's misfit ``√Φ_m`` (robust weights);
/// ``covariance`` asks for the posterior uncertainty; ``eta`` overrides the arm's weight of
/// the marker mismatch. The rest are the solvers' iteration caps and tolerances (the
/// command line's ``--lm-iterations`` …).
///
/// One reconstructor serves one stream: ``reconstruct`` takes one frame, warm-started from
/// the previous one; ``reset()`` forgets it. ``reconstruct_recording`` reconstructs a
/// whole recording (as ``fastrod reconstruct`` does, from a fresh start) with the GIL
/// released.
#[pyclass(name = "Reconstructor", module = "fastrod")]
pub struct PyReconstructor {
    /// (a `Mutex` only to make the class `Sync`, as PyO3 asks: a reconstructor's network
    /// session is `Send`, not `Sync`; the per-frame path reaches it through `get_mut`, with
    /// no locking, since PyO3 already hands out `&mut self` exclusively)
    inner: Mutex<Reconstructor>,
    scratch: ArrayScratch,
}

/// The reconstruction of one frame (``Reconstructor.reconstruct``).
///
/// Arrays (NumPy, float64) in the layout of a reconstruction file without the frame axis
/// (docs/conventions.md §6): ``position (3, n+1)`` [m], ``director (3, 3, n)`` in row form
/// (``director[i, :, k]`` = ``d_(i+1)`` of element ``k``), ``kappa (3, n-1)``,
/// ``nu (3, n)``, ``coefficients (P,)``, ``marker_misfit (M,)`` (``Φ_m``; NaN for occluded
/// markers), ``fitted (M,)`` bool. Scalars: ``J``, ``U``, ``Phi``, ``error``
/// (``e_t = Φ/N_m``), ``normalized_loss`` (``J/(η·N_m)``), ``network_J`` (``J`` at the
/// network's answer before refinement), ``iterations``, ``converged``, ``latency`` [s],
/// ``status`` (``"reconstructed"``, ``"no_valid_markers"``, ``"occluded"``) and
/// ``flagged``. ``covariance (P, P)`` and ``information (P, P)`` (solvers in a basis) or
/// ``strain_variance (N,)`` (``lm-full``) when asked for with ``covariance=True``, else
/// None. A flagged frame holds the rest posture and NaN for everything computed.
#[pyclass(name = "FrameResult", module = "fastrod")]
pub struct PyFrameResult {
    /// Node positions (3, n+1) [m].
    #[pyo3(get)]
    position: Py<PyArrayDyn<f64>>,
    /// Element directors (3, 3, n), row form.
    #[pyo3(get)]
    director: Py<PyArrayDyn<f64>>,
    /// Curvature and twist (3, n−1) [1/m].
    #[pyo3(get)]
    kappa: Py<PyArrayDyn<f64>>,
    /// Shear and stretch (3, n).
    #[pyo3(get)]
    nu: Py<PyArrayDyn<f64>>,
    /// Basis coefficients (P,).
    #[pyo3(get)]
    coefficients: Py<PyArrayDyn<f64>>,
    /// Per marker ``Φ_m`` at the answer (M,) (NaN for occluded markers).
    #[pyo3(get)]
    marker_misfit: Py<PyArrayDyn<f64>>,
    /// Per marker whether it entered the fit (M,).
    #[pyo3(get)]
    fitted: Py<PyArrayDyn<bool>>,
    /// Posterior covariance of the coefficients (P, P), or None.
    #[pyo3(get)]
    covariance: Option<Py<PyArrayDyn<f64>>>,
    /// Gauss–Newton information matrix (P, P), or None.
    #[pyo3(get)]
    information: Option<Py<PyArrayDyn<f64>>>,
    /// Posterior variance of each free strain (lm-full), or None.
    #[pyo3(get)]
    strain_variance: Option<Py<PyArrayDyn<f64>>>,
    /// ``J = U + η/2·Φ``.
    #[pyo3(get, name = "J")]
    objective: f64,
    /// ``U`` [J].
    #[pyo3(get, name = "U")]
    energy: f64,
    /// ``Φ``.
    #[pyo3(get, name = "Phi")]
    mismatch: f64,
    /// ``e_t = Φ/N_m``.
    #[pyo3(get)]
    error: f64,
    /// ``J/(η·N_m)``.
    #[pyo3(get)]
    normalized_loss: f64,
    /// ``J`` at the network's answer before refinement (NaN without a network).
    #[pyo3(get, name = "network_J")]
    network_objective: f64,
    /// Solver iterations.
    #[pyo3(get)]
    iterations: u32,
    /// Whether a convergence test stopped the solver.
    #[pyo3(get)]
    converged: bool,
    /// Time of the library call [s].
    #[pyo3(get)]
    latency: f64,
    /// ``"reconstructed"``, ``"no_valid_markers"`` or ``"occluded"``.
    #[pyo3(get)]
    status: &'static str,
    /// Whether the frame was flagged (not reconstructed).
    #[pyo3(get)]
    flagged: bool,
    /// Spare uncertainty buffers (kept for reuse with ``out=``).
    spare: [Option<Py<PyArrayDyn<f64>>>; 3],
}

/// Overwrites `a` (a result array of ours) with `fill`, after checking its size.
fn overwrite<T: numpy::Element>(
    a: &Bound<'_, PyArrayDyn<T>>,
    len: usize,
    fill: impl FnOnce(&mut [T]),
) -> PyResult<()> {
    if a.len() != len || !a.is_c_contiguous() {
        return Err(invalid(
            "`out` was resized or replaced: pass a FrameResult of this reconstructor, as returned",
        ));
    }
    // SAFETY: the GIL is held and no Rust borrow of this array exists (the bindings never
    // keep one); Python code cannot run while the slice lives.
    let s = unsafe { a.as_slice_mut() }.map_err(|e| invalid(e.to_string()))?;
    fill(s);
    Ok(())
}

impl PyFrameResult {
    fn new(py: Python<'_>, n: usize, m: usize, p: usize) -> PyFrameResult {
        let f = |shape: &[usize]| PyArray::<f64, _>::zeros(py, shape, false).unbind();
        PyFrameResult {
            position: f(&[3, n + 1]),
            director: f(&[3, 3, n]),
            kappa: f(&[3, n - 1]),
            nu: f(&[3, n]),
            coefficients: f(&[p]),
            marker_misfit: f(&[m]),
            fitted: PyArray::<bool, _>::zeros(py, [m].as_slice(), false).unbind(),
            covariance: None,
            information: None,
            strain_variance: None,
            objective: f64::NAN,
            energy: f64::NAN,
            mismatch: f64::NAN,
            error: f64::NAN,
            normalized_loss: f64::NAN,
            network_objective: f64::NAN,
            iterations: 0,
            converged: false,
            latency: 0.0,
            status: "no_valid_markers",
            flagged: true,
            spare: [None, None, None],
        }
    }

    /// Copies `r` into the arrays (sizes checked) and the scalars.
    fn fill(&mut self, py: Python<'_>, r: &FrameResult) -> PyResult<()> {
        let p: &Posture = &r.posture;
        let n = p.lab_from_material.len();
        overwrite(self.position.bind(py), 3 * (n + 1), |s| write_positions(s, p))?;
        overwrite(self.director.bind(py), 9 * n, |s| write_directors(s, p))?;
        overwrite(self.kappa.bind(py), 3 * (n - 1), |s| {
            write_vectors(s, &r.strain.kappa);
        })?;
        overwrite(self.nu.bind(py), 3 * n, |s| write_vectors(s, &r.strain.nu))?;
        overwrite(self.coefficients.bind(py), r.coefficients.len(), |s| {
            s.copy_from_slice(&r.coefficients);
        })?;
        overwrite(self.marker_misfit.bind(py), r.marker_misfit.len(), |s| {
            s.copy_from_slice(&r.marker_misfit);
        })?;
        overwrite(self.fitted.bind(py), r.markers.len(), |s| {
            for (o, m) in s.iter_mut().zip(&r.markers) {
                *o = *m == fastrod_solve::MarkerStatus::Fitted;
            }
        })?;
        let p = r.coefficients.len();
        let uncertainty = [
            (r.covariance(), true),
            (r.information(), true),
            (r.strain_variance(), false),
        ];
        let slots = [
            &mut self.covariance,
            &mut self.information,
            &mut self.strain_variance,
        ];
        for ((slot, spare), (values, square)) in
            slots.into_iter().zip(&mut self.spare).zip(uncertainty)
        {
            if let Some(a) = slot.take() {
                *spare = Some(a);
            }
            if let Some(v) = values {
                let shape = if square { vec![p, p] } else { vec![v.len()] };
                let a = match spare.take() {
                    Some(a) if a.bind(py).len() == v.len() => a,
                    _ => PyArray::<f64, _>::zeros(py, shape.as_slice(), false).unbind(),
                };
                overwrite(a.bind(py), v.len(), |s| s.copy_from_slice(v))?;
                *slot = Some(a);
            }
        }
        self.objective = r.objective();
        self.energy = r.energy();
        self.mismatch = r.mismatch();
        self.error = r.error();
        self.normalized_loss = r.normalized_loss();
        self.network_objective = r.network_objective;
        self.iterations = r.iterations;
        self.converged = r.converged;
        self.latency = r.latency.as_secs_f64();
        self.status = status_name(r.status);
        self.flagged = r.flagged();
        Ok(())
    }
}

#[pymethods]
impl PyFrameResult {
    /// The tip node ``x_n`` (3,) [m] (``position[:, -1]``).
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = self.position.bind(py);
        let cols = a.shape()[1];
        let tip: Vec<f64> = {
            let ro = a.readonly();
            let v = ro.as_array();
            (0..3).map(|i| v[[i, cols - 1]]).collect()
        };
        Ok(numpy::PyArray1::from_vec(py, tip).into_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "FrameResult(status={:?}, J={:.6e}, normalized_loss={:.3e}, iterations={}, latency={:.2e} s)",
            self.status, self.objective, self.normalized_loss, self.iterations, self.latency
        )
    }
}

impl PyReconstructor {
    fn wrap(inner: Reconstructor) -> PyReconstructor {
        PyReconstructor {
            inner: Mutex::new(inner),
            scratch: ArrayScratch::default(),
        }
    }

    /// The reconstructor, for the `&self` methods (a lock that is never contended: PyO3
    /// borrows the object for each call).
    fn lock(&self) -> MutexGuard<'_, Reconstructor> {
        self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[pymethods]
impl PyReconstructor {
    #[new]
    #[pyo3(signature = (
        source,
        solver = None,
        *,
        refine_steps = None,
        warm_start = true,
        huber = None,
        covariance = false,
        eta = None,
        lm_iterations = None,
        lm_tolerance = None,
        fb_iterations = None,
        fb_step = None,
        fb_tolerance = None,
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        source: &Bound<'_, PyAny>,
        solver: Option<&str>,
        refine_steps: Option<i64>,
        warm_start: bool,
        huber: Option<f64>,
        covariance: bool,
        eta: Option<f64>,
        lm_iterations: Option<i64>,
        lm_tolerance: Option<f64>,
        fb_iterations: Option<i64>,
        fb_step: Option<f64>,
        fb_tolerance: Option<f64>,
    ) -> PyResult<PyReconstructor> {
        let mut options = ReconstructorOptions::default()
            .with_warm_start(warm_start)
            .with_huber(huber)
            .with_covariance(covariance)
            .with_eta(eta);
        if let Some(s) = solver {
            options = options.with_solver(s.parse::<SolverKind>().map_err(invalid)?);
        }
        if let Some(k) = count(refine_steps, "refine_steps")? {
            options = options.with_refine_steps(k);
        }
        if let Some(k) = count(lm_iterations, "lm_iterations")? {
            options.lm.max_iterations = k;
        }
        if let Some(t) = lm_tolerance {
            options.lm.tolerance = t;
        }
        if let Some(k) = count(fb_iterations, "fb_iterations")? {
            options.fb.max_iterations = k;
        }
        if let Some(s) = fb_step {
            options.fb.step = s;
        }
        if let Some(t) = fb_tolerance {
            options.fb.tolerance = t;
        }
        let inner = if let Ok(m) = source.cast::<PyModel>() {
            let guess: Arc<dyn InitialGuess> = m.get().model.clone();
            Reconstructor::with_guess(guess, options).or_raise()?
        } else if let Ok(b) = source.cast::<PyBasis>() {
            let basis = fastrod::basis_of(&b.get().basis).or_raise()?;
            Reconstructor::with_basis(basis, options).or_raise()?
        } else if let Ok(a) = source.cast::<PyArm>() {
            Reconstructor::with_arm(a.get().arm.clone(), options).or_raise()?
        } else {
            let path = path_of(source, "source").map_err(|_| {
                invalid(
                    "`source` must be a Model, a Basis, an Arm or the path of a model file (.fastrod)",
                )
            })?;
            let model = py.detach(|| fastrod::Model::load(&path)).or_raise_at(&path)?;
            Reconstructor::with_guess(Arc::new(model), options).or_raise()?
        };
        Ok(PyReconstructor::wrap(inner))
    }

    /// Reconstructs one frame: ``marker_position (M, 3)`` [m], ``marker_director
    /// (M, 3, 3)`` in row form (``marker_director[m, i, :]`` = ``d_(i+1)`` of marker ``m``,
    /// as in a recording file; ``R_m = marker_director[m].T``), ``valid (M,)`` bool (None: a
    /// marker holding NaN is occluded, every other one valid). Float64 arrays are read as
    /// they are; float32 and integer arrays and nested lists are converted.
    ///
    /// Warm-started from the previous frame (see ``reset``). A frame without any valid
    /// marker (or, for ``nn``, with an occluded one) is flagged, not refused. With
    /// ``out=`` a FrameResult of this reconstructor, its arrays are overwritten in place
    /// and it is returned (no allocation); else a new FrameResult.
    ///
    /// Raises FastrodError for arrays of the wrong shape or dtype, NaN or infinity in a
    /// valid marker, directors that are not orthonormal, or a solver that failed.
    #[pyo3(signature = (marker_position, marker_director, valid = None, *, out = None))]
    fn reconstruct<'py>(
        &mut self,
        py: Python<'py>,
        marker_position: &Bound<'py, PyAny>,
        marker_director: &Bound<'py, PyAny>,
        valid: Option<&Bound<'py, PyAny>>,
        out: Option<Bound<'py, PyFrameResult>>,
    ) -> PyResult<Bound<'py, PyFrameResult>> {
        let inner = self
            .inner
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let has_valid = self
            .scratch
            .read(inner.arm(), marker_position, marker_director, valid)?;
        let (n, m, p) = (
            inner.arm().elements(),
            inner.arm().marker_count(),
            inner.parameters(),
        );
        let s = &self.scratch;
        let result = inner
            .reconstruct_arrays(&s.position, &s.director, has_valid.then_some(&s.valid[..]))
            .or_raise()?;
        let out = match out {
            Some(o) => o,
            None => Bound::new(py, PyFrameResult::new(py, n, m, p))?,
        };
        out.borrow_mut().fill(py, result)?;
        Ok(out)
    }

    /// Reconstructs a whole recording with the GIL released, as ``fastrod reconstruct``
    /// does (the same numbers): from a fresh start (this reconstructor's history is
    /// neither used nor changed), sequential solvers frame after frame, cold ones in
    /// parallel on all cores (``parallel=False``: one thread); ``chunk=K`` runs sequential
    /// solvers in parallel chunks of K frames, each starting afresh.
    ///
    /// ``recording`` is a ``Recording``, the path of a recording file, or the array
    /// ``marker_position (T, M, 3)`` with ``marker_director (T, M, 3, 3)`` (row form),
    /// ``valid (T, M)`` and ``time (T,)``.
    ///
    /// Raises FastrodError when the recording was made for another arm (marker count or arc
    /// lengths) or a frame is unusable (naming the frame), FileNotFoundError for a missing
    /// file.
    #[pyo3(signature = (recording, marker_director = None, valid = None, *, time = None, parallel = true, chunk = 0))]
    #[allow(clippy::too_many_arguments)]
    fn reconstruct_recording(
        slf: &Bound<'_, Self>,
        py: Python<'_>,
        recording: &Bound<'_, PyAny>,
        marker_director: Option<&Bound<'_, PyAny>>,
        valid: Option<&Bound<'_, PyAny>>,
        time: Option<&Bound<'_, PyAny>>,
        parallel: bool,
        chunk: i64,
    ) -> PyResult<PyReconstruction> {
        let chunk = usize::try_from(chunk)
            .map_err(|_| invalid(format!("chunk = {chunk} is out of range: 0 or more frames")))?;
        let options = RecordingOptions { chunk, parallel };
        // a fork: this object stays usable from other threads while the GIL is released
        let reconstructor = slf.borrow().lock().fork();
        let arm = reconstructor.arm().clone();
        let run = |rec: &MarkerRecording| {
            py.detach(move || reconstructor.reconstruct_recording(rec, &options))
                .or_raise()
        };
        let out = if let Ok(r) = recording.cast::<PyRecording>() {
            run(&r.get().recording)?
        } else if let Some(director) = marker_director {
            let rec = PyRecording::from_arrays(
                recording,
                director,
                valid,
                time,
                Some(&arm),
                None,
            )?;
            run(&rec)?
        } else {
            let path = path_of(recording, "recording").map_err(|_| {
                invalid(
                    "`recording` must be a Recording, the path of a recording file, or marker_position (T, M, 3) with marker_director",
                )
            })?;
            let rec = py
                .detach(|| MarkerRecording::read_npz(&path)).or_raise_at(&path)?;
            run(&rec)?
        };
        Ok(PyReconstruction::wrap(py, out))
    }

    /// Forgets the previous frame: the next one starts cold (and ``nn+lm`` fills occluded
    /// markers from the rest posture). Call it between independent sequences.
    fn reset(&mut self) {
        self.inner
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .reset();
    }

    /// Another reconstructor with the same setup (network and basis shared) and no
    /// history: for another stream or thread.
    fn fork(&self) -> PyReconstructor {
        PyReconstructor::wrap(self.lock().fork())
    }

    /// The arm (with the ``eta`` in use).
    #[getter(arm)]
    fn py_arm(&self) -> PyArm {
        PyArm {
            arm: self.lock().arm().clone(),
        }
    }

    /// The solver: ``"nn"``, ``"nn+lm"``, ``"lm"``, ``"lm-full"`` or ``"fb"``.
    #[getter]
    fn solver(&self) -> &'static str {
        self.lock().solver().name()
    }

    /// Coefficients per frame ``P`` (0 for ``lm-full`` and ``fb``).
    #[getter]
    fn parameters(&self) -> usize {
        self.lock().parameters()
    }

    /// Whether a frame's answer depends on the frames before it (then frames must come in
    /// order).
    #[getter]
    fn sequential(&self) -> bool {
        self.lock().sequential()
    }

    /// The last frame's result as a new FrameResult (a flagged placeholder before the
    /// first frame).
    fn result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyFrameResult>> {
        let inner = self.lock();
        let arm = inner.arm();
        let out = Bound::new(
            py,
            PyFrameResult::new(py, arm.elements(), arm.marker_count(), inner.parameters()),
        )?;
        out.borrow_mut().fill(py, inner.result())?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        let inner = self.lock();
        format!(
            "Reconstructor(arm={:?}, solver={:?}, parameters={})",
            inner.arm().name(),
            inner.solver().name(),
            inner.parameters()
        )
    }
}
