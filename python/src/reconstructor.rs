//! `fastrod.Reconstructor`: the library's one-frame reconstructor
//! (`fastrod_solve::Reconstructor`), frame by frame from NumPy arrays, and over whole
//! recordings with the GIL released.

use std::sync::{Arc, Mutex, MutexGuard};

use fastrod_core::{InitialGuess, Posture};
use fastrod_io::MarkerRecording;
use fastrod_solve::{
    FrameResult, FrameStatus, Reconstructor, ReconstructorOptions, RecordingOptions, SolverKind,
    Temporal,
};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::arm::PyArm;
use crate::arrays::{new_bool, new_f64, path_of, write_directors, write_positions, write_vectors};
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
/// fb_step=None, fb_tolerance=None, temporal=None, noise_position=None, noise_angle=None,
/// trust_prior=False)``
///
/// ``source`` is a ``Model`` (or the path of a model file): ``nn+lm`` by default, also
/// ``nn``, ``nn+map`` (the MAP refinement of docs/estimation.md: markers weighed by the
/// stated noise ``noise_position`` (fraction of L) and ``noise_angle`` (rad), default the
/// model's training noise, with the model's coefficient prior; an answer beyond the
/// prior's χ² threshold is served by ``nn+lm`` unless ``trust_prior``), ``lm`` (in the model's
/// basis), ``lm-full``, ``fb``; ``temporal='filter'`` tracks frames with the Kalman filter in
/// coefficient space on ``nn+map`` (give each frame's ``time=``); a ``Basis``: ``lm`` by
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
/// ``status`` (``"reconstructed"``, ``"no_valid_markers"``, ``"occluded"``),
/// ``flagged``, and for ``nn+map`` ``prior_distance`` (``d²`` of its answer from the prior)
/// and ``beyond_prior`` (the answer lay beyond the prior's χ² threshold and ``nn+lm``
/// served the frame). ``covariance (P, P)`` and ``information (P, P)`` (solvers in a basis) or
/// ``strain_variance (N,)`` (``lm-full``) when asked for with ``covariance=True``, else
/// None. A flagged frame holds the rest posture and NaN for everything computed.
///
/// The arrays are made on first access (a call that reads only a few of them allocates
/// only those) and are the result's own: a FrameResult passed back as ``out=`` is
/// overwritten in place, arrays already handed out included.
#[pyclass(name = "FrameResult", module = "fastrod")]
pub struct PyFrameResult {
    /// Elements, markers, coefficients.
    n: usize,
    m: usize,
    p: usize,
    /// The float fields (`POSITION` … `MISFIT`), each in its array layout, one after the
    /// other; field `f` at `offsets[f]..offsets[f + 1]`.
    values: Vec<f64>,
    offsets: [usize; FIELDS + 1],
    /// The uncertainty fields (sized when a solver first reports one).
    uncertainty: [Vec<f64>; 3],
    present: [bool; 3],
    fitted: Vec<bool>,
    /// The NumPy arrays handed out so far, per field (kept in step with `values`).
    arrays: [Option<Py<PyArrayDyn<f64>>>; FIELDS + 3],
    fitted_array: Option<Py<PyArrayDyn<bool>>>,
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
    /// ``nn+map`` without the filter: the squared Mahalanobis distance of its MAP answer
    /// from the prior (NaN otherwise).
    #[pyo3(get)]
    prior_distance: f64,
    /// Whether that answer lay beyond the prior's χ² threshold, so that ``nn+lm`` served the
    /// frame (a posture outside the training motions; docs/estimation.md).
    #[pyo3(get)]
    beyond_prior: bool,
}

/// The float fields of a [`PyFrameResult`] in `values`: position, director, kappa, nu,
/// coefficients, marker misfit.
const FIELDS: usize = 6;
const POSITION: usize = 0;
const DIRECTOR: usize = 1;
const KAPPA: usize = 2;
const NU: usize = 3;
const COEFFICIENTS: usize = 4;
const MISFIT: usize = 5;
/// The uncertainty fields (after the float fields in `arrays`).
const COVARIANCE: usize = 0;
const INFORMATION: usize = 1;
const VARIANCE: usize = 2;

/// Overwrites `a` (an array handed out by a result) with `src`.
fn overwrite<T: numpy::Element + Copy>(a: &Bound<'_, PyArrayDyn<T>>, src: &[T]) -> PyResult<()> {
    if a.len() != src.len() || !a.is_c_contiguous() {
        return Err(invalid(
            "an array of this FrameResult was resized: pass a FrameResult as returned to `out=`",
        ));
    }
    // SAFETY: the GIL is held and the bindings keep no Rust borrow of the array; no Python
    // code runs while the slice lives.
    let s = unsafe { a.as_slice_mut() }.map_err(|e| invalid(e.to_string()))?;
    s.copy_from_slice(src);
    Ok(())
}

impl PyFrameResult {
    fn new(n: usize, m: usize, p: usize) -> PyFrameResult {
        let sizes = [3 * (n + 1), 9 * n, 3 * (n - 1), 3 * n, p, m];
        let mut offsets = [0; FIELDS + 1];
        for (f, size) in sizes.into_iter().enumerate() {
            offsets[f + 1] = offsets[f] + size;
        }
        PyFrameResult {
            n,
            m,
            p,
            values: vec![f64::NAN; offsets[FIELDS]],
            offsets,
            uncertainty: [Vec::new(), Vec::new(), Vec::new()],
            present: [false; 3],
            fitted: vec![false; m],
            arrays: Default::default(),
            fitted_array: None,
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
            prior_distance: f64::NAN,
            beyond_prior: false,
        }
    }

    /// The shape of float field `f`.
    fn shape(&self, f: usize) -> Vec<usize> {
        let (n, m, p) = (self.n, self.m, self.p);
        match f {
            POSITION => vec![3, n + 1],
            DIRECTOR => vec![3, 3, n],
            KAPPA => vec![3, n - 1],
            NU => vec![3, n],
            COEFFICIENTS => vec![p],
            MISFIT => vec![m],
            _ => unreachable!("a float field"),
        }
    }

    /// The range of float field `f` in `values`.
    fn range(&self, f: usize) -> std::ops::Range<usize> {
        self.offsets[f]..self.offsets[f + 1]
    }

    /// The values of field `i` of `arrays` (a float field or an uncertainty), if present.
    fn field(&self, i: usize) -> Option<&[f64]> {
        if i < FIELDS {
            Some(&self.values[self.range(i)])
        } else {
            self.present[i - FIELDS].then(|| &self.uncertainty[i - FIELDS][..])
        }
    }

    /// The NumPy array of field `i` (made on first access, then kept), or None for an
    /// uncertainty the frame does not have.
    fn array(&mut self, py: Python<'_>, i: usize) -> PyResult<Option<Py<PyArrayDyn<f64>>>> {
        let Some(values) = self.field(i) else {
            return Ok(None);
        };
        if let Some(a) = &self.arrays[i] {
            return Ok(Some(a.clone_ref(py)));
        }
        let shape = if i < FIELDS {
            self.shape(i)
        } else if i - FIELDS == VARIANCE {
            vec![values.len()]
        } else {
            vec![self.p, self.p]
        };
        let a = new_f64(py, &shape, |s| s.copy_from_slice(values)).unbind();
        self.arrays[i] = Some(a.clone_ref(py));
        Ok(Some(a))
    }

    /// Copies `r` into the result (and into the arrays handed out so far).
    fn fill(&mut self, py: Python<'_>, r: &FrameResult) -> PyResult<()> {
        let p: &Posture = &r.posture;
        if p.lab_from_material.len() != self.n
            || r.coefficients.len() != self.p
            || r.markers.len() != self.m
        {
            return Err(invalid(format!(
                "`out` is a FrameResult of another reconstructor ({} elements, {} markers, {} coefficients; this one: {}, {}, {}): pass one of this reconstructor's results",
                self.n,
                self.m,
                self.p,
                p.lab_from_material.len(),
                r.markers.len(),
                r.coefficients.len()
            )));
        }
        let ranges = [
            self.range(POSITION),
            self.range(DIRECTOR),
            self.range(KAPPA),
            self.range(NU),
            self.range(COEFFICIENTS),
            self.range(MISFIT),
        ];
        let v = &mut self.values;
        write_positions(&mut v[ranges[POSITION].clone()], p);
        write_directors(&mut v[ranges[DIRECTOR].clone()], p);
        write_vectors(&mut v[ranges[KAPPA].clone()], &r.strain.kappa);
        write_vectors(&mut v[ranges[NU].clone()], &r.strain.nu);
        v[ranges[COEFFICIENTS].clone()].copy_from_slice(&r.coefficients);
        v[ranges[MISFIT].clone()].copy_from_slice(&r.marker_misfit);
        for (o, s) in self.fitted.iter_mut().zip(&r.markers) {
            *o = *s == fastrod_solve::MarkerStatus::Fitted;
        }
        let reported = [r.covariance(), r.information(), r.strain_variance()];
        for (k, values) in reported.into_iter().enumerate() {
            self.present[k] = values.is_some();
            if let Some(values) = values {
                let u = &mut self.uncertainty[k];
                if u.len() != values.len() {
                    u.clear();
                    u.extend_from_slice(values);
                    self.arrays[FIELDS + k] = None;
                } else {
                    u.copy_from_slice(values);
                }
            }
        }
        for i in 0..FIELDS + 3 {
            if let (Some(a), Some(values)) = (&self.arrays[i], self.field(i)) {
                overwrite(a.bind(py), values)?;
            }
        }
        if let Some(a) = &self.fitted_array {
            overwrite(a.bind(py), &self.fitted)?;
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
        self.prior_distance = r.prior_distance;
        self.beyond_prior = r.beyond_prior;
        Ok(())
    }

    fn get(&mut self, py: Python<'_>, i: usize) -> PyResult<Py<PyArrayDyn<f64>>> {
        Ok(self.array(py, i)?.expect("a float field is always present"))
    }
}

#[pymethods]
impl PyFrameResult {
    /// Node positions (3, n+1) [m].
    #[getter]
    fn position(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, POSITION)
    }

    /// Element directors (3, 3, n), row form.
    #[getter]
    fn director(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, DIRECTOR)
    }

    /// Curvature and twist (3, n−1) [1/m].
    #[getter]
    fn kappa(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, KAPPA)
    }

    /// Shear and stretch (3, n).
    #[getter]
    fn nu(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, NU)
    }

    /// Basis coefficients (P,) (empty for lm-full and fb; NaN when flagged).
    #[getter]
    fn coefficients(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, COEFFICIENTS)
    }

    /// Per marker ``Φ_m`` at the answer (M,) (NaN for occluded markers).
    #[getter]
    fn marker_misfit(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.get(py, MISFIT)
    }

    /// Posterior covariance of the coefficients (P, P), or None.
    #[getter]
    fn covariance(&mut self, py: Python<'_>) -> PyResult<Option<Py<PyArrayDyn<f64>>>> {
        self.array(py, FIELDS + COVARIANCE)
    }

    /// Gauss–Newton information matrix (P, P), or None.
    #[getter]
    fn information(&mut self, py: Python<'_>) -> PyResult<Option<Py<PyArrayDyn<f64>>>> {
        self.array(py, FIELDS + INFORMATION)
    }

    /// Posterior variance of each free strain (lm-full), or None.
    #[getter]
    fn strain_variance(&mut self, py: Python<'_>) -> PyResult<Option<Py<PyArrayDyn<f64>>>> {
        self.array(py, FIELDS + VARIANCE)
    }

    /// Per marker whether it entered the fit (M,).
    #[getter]
    fn fitted(&mut self, py: Python<'_>) -> Py<PyArrayDyn<bool>> {
        if let Some(a) = &self.fitted_array {
            return a.clone_ref(py);
        }
        let a = new_bool(py, &[self.m], &self.fitted).unbind();
        self.fitted_array = Some(a.clone_ref(py));
        a
    }

    /// The tip node ``x_n`` (3,) [m] (``position[:, -1]``; a new array).
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        let x = &self.values[self.range(POSITION)];
        let c = self.n + 1;
        numpy::PyArray1::from_slice(py, &[x[c - 1], x[2 * c - 1], x[3 * c - 1]])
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
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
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
        temporal = None,
        noise_position = None,
        noise_angle = None,
        trust_prior = false,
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
        temporal: Option<&str>,
        noise_position: Option<f64>,
        noise_angle: Option<f64>,
        trust_prior: bool,
    ) -> PyResult<PyReconstructor> {
        let mut options = ReconstructorOptions::default()
            .with_trust_prior(trust_prior)
            .with_warm_start(warm_start)
            .with_huber(huber)
            .with_covariance(covariance)
            .with_eta(eta);
        if let Some(s) = solver {
            options = options.with_solver(s.parse::<SolverKind>().map_err(invalid)?);
        }
        if let Some(t) = temporal {
            let temporal = t.parse::<Temporal>().map_err(invalid)?;
            if temporal == Temporal::Smoother {
                return Err(invalid(
                    "temporal='smoother' needs the whole recording, which a Reconstructor serving frames as they come never has: use temporal='filter', or smooth a recording with `fastrod reconstruct --temporal smoother`",
                ));
            }
            // the filter runs on the MAP refinement, which it implies
            if temporal == Temporal::Filter && solver.is_none() {
                options = options.with_solver(SolverKind::NnMap);
            }
            options = options.with_temporal(temporal);
        }
        let noise = match (noise_position, noise_angle) {
            (None, None) => None,
            (Some(position), Some(angle)) => Some(fastrod_core::MarkerNoise { position, angle }),
            _ => {
                return Err(invalid(
                    "give both noise_position and noise_angle (the stated marker noise of solver='nn+map'), or neither for the model's training noise",
                ));
            }
        };
        if let Some(n) = &noise {
            fastrod_solve::check_noise(n)
                .map_err(|e| invalid(format!("noise_position / noise_angle: {e}")))?;
        }
        options = options.with_noise(noise);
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
            // the model's noise, coefficient prior and process noise, for nn+map and the
            // filter (as `fastrod reconstruct` resolves them)
            let options = fastrod::with_model_statistics(&m.get().model, options).or_raise()?;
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
            let model = py
                .detach(|| fastrod::Model::load(&path))
                .or_raise_at(&path)?;
            let options = fastrod::with_model_statistics(&model, options).or_raise()?;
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
    /// ``time=`` [s]: when the frame was taken; the temporal filter (``temporal='filter'``)
    /// predicts over the time since the previous frame (None: one frame interval of the
    /// model's dataset); other solvers ignore it.
    ///
    /// Warm-started from the previous frame (see ``reset``). A frame without any valid
    /// marker (or, for ``nn``, with an occluded one) is flagged, not refused. With
    /// ``out=`` a FrameResult of this reconstructor, its arrays are overwritten in place
    /// and it is returned (no allocation); else a new FrameResult.
    ///
    /// Raises FastrodError for arrays of the wrong shape or dtype, NaN or infinity in a
    /// valid marker, directors that are not orthonormal, or a solver that failed.
    #[pyo3(signature = (marker_position, marker_director, valid = None, *, out = None, time = None))]
    fn reconstruct<'py>(
        &mut self,
        py: Python<'py>,
        marker_position: &Bound<'py, PyAny>,
        marker_director: &Bound<'py, PyAny>,
        valid: Option<&Bound<'py, PyAny>>,
        out: Option<Bound<'py, PyFrameResult>>,
        time: Option<f64>,
    ) -> PyResult<Bound<'py, PyFrameResult>> {
        if let Some(t) = time
            && !t.is_finite()
        {
            return Err(invalid(format!(
                "time = {t}: a frame's time must be finite (seconds)"
            )));
        }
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
            .reconstruct_arrays_at(
                &s.position,
                &s.director,
                has_valid.then_some(&s.valid[..]),
                time,
            )
            .or_raise()?;
        let out = match out {
            Some(o) => o,
            None => Bound::new(py, PyFrameResult::new(n, m, p))?,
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
        let options = RecordingOptions {
            chunk,
            parallel,
            ..RecordingOptions::default()
        };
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
            let rec = PyRecording::from_arrays(recording, director, valid, time, Some(&arm), None)?;
            run(&rec)?
        } else {
            let path = path_of(recording, "recording").map_err(|_| {
                invalid(
                    "`recording` must be a Recording, the path of a recording file, or marker_position (T, M, 3) with marker_director",
                )
            })?;
            let rec = py
                .detach(|| MarkerRecording::read_npz(&path))
                .or_raise_at(&path)?;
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

    /// The solver: ``"nn"``, ``"nn+lm"``, ``"nn+map"``, ``"lm"``, ``"lm-full"`` or ``"fb"``.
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
            PyFrameResult::new(arm.elements(), arm.marker_count(), inner.parameters()),
        )?;
        out.borrow_mut().fill(py, inner.result())?;
        Ok(out)
    }

    /// (For python/bench: the library's per-frame call alone, looped in Rust over the same
    /// frames as a Python loop would pass them, `rounds` times; returns the seconds per
    /// call. Not part of the API.)
    #[pyo3(signature = (marker_position, marker_director, valid, rounds))]
    fn _time_library_calls(
        &mut self,
        marker_position: &Bound<'_, PyAny>,
        marker_director: &Bound<'_, PyAny>,
        valid: &Bound<'_, PyAny>,
        rounds: usize,
    ) -> PyResult<f64> {
        let inner = self
            .inner
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let m = inner.arm().marker_count();
        let (mut x, mut d, mut v) = (Vec::new(), Vec::new(), Vec::new());
        let shape = crate::arrays::read_f64(
            marker_position,
            "marker_position",
            &[None, Some(m), Some(3)],
            "(T, M, 3)",
            &mut x,
        )?;
        let t = shape[0];
        crate::arrays::read_f64(
            marker_director,
            "marker_director",
            &[Some(t), Some(m), Some(3), Some(3)],
            "(T, M, 3, 3)",
            &mut d,
        )?;
        crate::arrays::read_bool(valid, "valid", &[Some(t), Some(m)], "(T, M)", &mut v)?;
        let start = std::time::Instant::now();
        let mut sink = 0.0;
        for _ in 0..rounds {
            for i in 0..t {
                let r = inner
                    .reconstruct_arrays(
                        std::hint::black_box(&x[i * 3 * m..(i + 1) * 3 * m]),
                        &d[i * 9 * m..(i + 1) * 9 * m],
                        Some(&v[i * m..(i + 1) * m]),
                    )
                    .or_raise()?;
                sink += r.terms.value;
            }
        }
        std::hint::black_box(sink);
        Ok(start.elapsed().as_secs_f64() / (rounds * t).max(1) as f64)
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
