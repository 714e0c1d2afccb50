//! The pipeline's stages as thin calls over the library, file in and file out as the
//! commands do (`simulate`, `reduce`, `sample`, `train`, `markers`), each with the GIL
//! released while it computes.

use std::path::PathBuf;
use std::sync::Mutex;

use fastrod_core::{Arm, MarkerNoise};
use fastrod_io::{MarkerRecording, StrainDataset};
use fastrod_learn::{
    BasisOptions, ComponentCount, Covariance, LrSchedule, SampleOptions, StrainBasis, TrainOptions,
    TrainingSet,
};
use fastrod_sim::{Fidelity, ProgressEvent, Protocol, RunOptions, SimulationSetup};
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arm::PyArm;
use crate::arrays::{new_f64, path_of};
use crate::errors::{OrRaise, OrRaiseAt, folder_of, invalid};
use crate::model::{PyBasis, PyModel};
use crate::recording::PyRecording;

/// An arm argument: an `Arm`, a preset name or the path of an arm file.
fn arm_of(obj: &Bound<'_, PyAny>) -> PyResult<Arm> {
    if let Ok(a) = obj.cast::<PyArm>() {
        return Ok(a.get().arm.clone());
    }
    let path = path_of(obj, "arm")
        .map_err(|_| invalid("`arm` must be an Arm, a preset name or the path of an arm file"))?;
    Arm::resolve(&path.to_string_lossy()).or_raise()
}

/// A strain dataset file, read on the arm when one is given (then it may hold strains
/// only).
fn dataset_of(
    py: Python<'_>,
    dataset: &Bound<'_, PyAny>,
    arm: Option<&Bound<'_, PyAny>>,
) -> PyResult<StrainDataset> {
    let path = path_of(dataset, "dataset")?;
    let arm = arm.map(arm_of).transpose()?;
    py.detach(|| StrainDataset::read_npz(&path, arm.as_ref()))
        .or_raise_at(&path)
}

/// Simulates an arm with PyElastica's Cosserat rod scheme and writes a strain dataset
/// (``.npz``, docs/conventions.md §6), as ``fastrod simulate`` does.
///
/// ``arm``: a preset (``"br2"``), a simulation-setup TOML or an arm file. ``protocol``: a
/// built-in protocol (``"br2"``, ``"br2-cw"``, ``"br2-ccw"``, ``"rest"``; default ``br2``
/// for an arm with the BR2 chambers, else ``rest``) or ``schedule``, a CSV or TOML
/// schedule file. ``duration`` overrides every run's [s]; ``dt`` the time step [s]; ``fps``
/// the recording rate [Hz]; ``exact`` reproduces PyElastica's floating-point operations.
/// ``progress(done, total)`` is called with the steps done (from worker threads, with the
/// GIL taken for it). Returns a dict: ``path``, ``runs``, ``frames``, ``simulated_seconds``,
/// ``steps``, ``warnings``.
#[pyfunction]
#[pyo3(signature = (arm = None, *, out = None, protocol = None, schedule = None, duration = None, dt = 1e-5, fps = 30.0, exact = false, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    arm: Option<&Bound<'py, PyAny>>,
    out: Option<&Bound<'py, PyAny>>,
    protocol: Option<&str>,
    schedule: Option<&Bound<'py, PyAny>>,
    duration: Option<f64>,
    dt: f64,
    fps: f64,
    exact: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let name = match arm {
        None => "br2".to_string(),
        Some(a) => path_of(a, "arm")?.to_string_lossy().into_owned(),
    };
    let out: PathBuf = match out {
        Some(o) => path_of(o, "out")?,
        None => "dataset.npz".into(),
    };
    let setup = SimulationSetup::resolve(&name).or_raise()?;
    let protocol = match schedule {
        Some(s) => Protocol::from_path(&path_of(s, "schedule")?, duration).or_raise()?,
        None => {
            let default = if setup.actuator_names() == ["bend", "twist_cw", "twist_ccw"] {
                "br2"
            } else {
                "rest"
            };
            let p =
                Protocol::named(protocol.unwrap_or(default), duration.unwrap_or(1.0)).or_raise()?;
            match duration {
                Some(d) => p.with_duration(d),
                None => p,
            }
        }
    };
    let options = RunOptions {
        dt,
        fps,
        fidelity: if exact {
            Fidelity::Exact
        } else {
            Fidelity::Fast
        },
        ..RunOptions::default()
    };
    options.validate().or_raise()?;
    let total: u64 = protocol
        .runs
        .iter()
        .map(|r| options.steps(r.duration))
        .sum();
    let done = std::sync::atomic::AtomicU64::new(0);
    let failure: Mutex<Option<PyErr>> = Mutex::new(None);
    let callback = |e: ProgressEvent| {
        if let (ProgressEvent::Steps(s), Some(cb)) = (e, &progress) {
            let d = done.fetch_add(s, std::sync::atomic::Ordering::Relaxed) + s;
            Python::attach(|py| {
                if let Err(err) = cb.call1(py, (d, total)) {
                    failure.lock().expect("not poisoned").get_or_insert(err);
                }
            });
        }
    };
    let outcome = py
        .detach(|| {
            let outcome =
                fastrod_sim::simulate_protocol(&setup, &protocol, &options, Some(&callback))?;
            Ok::<_, Box<dyn std::error::Error + Send + Sync>>(outcome)
        })
        .map_err(|e| crate::errors::to_py(&*e))?;
    if let Some(err) = failure.into_inner().expect("not poisoned") {
        return Err(err);
    }
    let dataset = fastrod::dataset_of_protocol(&setup.arm, &outcome);
    py.detach(|| dataset.write_npz(&out))
        .or_raise_at(&folder_of(&out))?;
    let d = PyDict::new(py);
    d.set_item("path", out.to_string_lossy().into_owned())?;
    d.set_item("runs", outcome.runs.len())?;
    d.set_item("frames", outcome.frame_count())?;
    d.set_item("simulated_seconds", outcome.simulated_seconds())?;
    d.set_item("steps", outcome.steps())?;
    d.set_item(
        "warnings",
        outcome
            .warnings
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// Reduces a strain dataset (``.npz``) to a PCA basis per free strain component, as
/// ``fastrod reduce`` does: ``components`` functions each (an int, or one per free
/// component; default: the arm's recommended basis, its strains and sizes, as
/// ``fastrod reduce``), or as many as explain ``variance`` (e.g. 0.999);
/// ``every``: use every N-th frame; ``arm``: the arm when the dataset holds strains only.
/// Writes ``out`` when given; returns the Basis.
#[pyfunction]
#[pyo3(signature = (dataset, *, out = None, components = None, variance = None, every = 1, arm = None))]
pub fn reduce(
    py: Python<'_>,
    dataset: &Bound<'_, PyAny>,
    out: Option<&Bound<'_, PyAny>>,
    components: Option<&Bound<'_, PyAny>>,
    variance: Option<f64>,
    every: i64,
    arm: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyBasis> {
    let stride = usize::try_from(every)
        .ok()
        .filter(|&e| e >= 1)
        .ok_or_else(|| invalid(format!("every = {every} is out of range: 1 or more")))?;
    let dataset = dataset_of(py, dataset, arm)?;
    let components = match (components, variance) {
        (Some(_), Some(_)) => {
            return Err(invalid("give `components` or `variance`, not both"));
        }
        (None, Some(v)) => ComponentCount::ExplainedVariance(v),
        (Some(c), None) => {
            if let Ok(k) = c.extract::<usize>() {
                ComponentCount::Each(k)
            } else if let Ok(ks) = c.extract::<Vec<usize>>() {
                ComponentCount::PerComponent(ks)
            } else {
                return Err(invalid(
                    "`components` must be a count (3) or counts per free component ([3, 3, 2])",
                ));
            }
        }
        (None, None) => BasisOptions::recommended(&dataset.arm).components,
    };
    // as `fastrod reduce`: the arm's recommended basis (its strains and sizes), the counts
    // replaced when given
    let opts = BasisOptions {
        components,
        frame_stride: stride,
        ..BasisOptions::recommended(&dataset.arm)
    };
    let basis = py
        .detach(|| StrainBasis::fit_dataset(&dataset, &opts))
        .or_raise()?;
    if let Some(o) = out {
        let path = path_of(o, "out")?;
        py.detach(|| basis.write_npz(&path))
            .or_raise_at(&folder_of(&path))?;
    }
    Ok(PyBasis {
        basis: std::sync::Arc::new(basis),
    })
}

/// A training set (``fastrod sample``): true coefficients and the features of noisy
/// marker frames. ``coefficients (N, P)``, ``features (N, 9·M)`` (per marker: position
/// relative to the base, d1, d3; docs/conventions.md §5).
#[pyclass(name = "TrainingSet", module = "fastrod", frozen)]
pub struct PyTrainingSet {
    pub set: TrainingSet,
}

#[pymethods]
impl PyTrainingSet {
    /// Reads a training-set file (``.npz`` from ``fastrod sample``).
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<PyTrainingSet> {
        let path = path_of(path, "path")?;
        let set = py
            .detach(|| TrainingSet::read_npz(&path))
            .or_raise_at(&path)?;
        Ok(PyTrainingSet { set })
    }

    /// Writes the training-set file (``.npz``).
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let path = path_of(path, "path")?;
        py.detach(|| self.set.write_npz(&path))
            .or_raise_at(&folder_of(&path))
    }

    /// True coefficients (N, P).
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let p = self.set.basis.parameters();
        new_f64(py, &[self.set.len(), p], |s| {
            s.copy_from_slice(&self.set.coefficients);
        })
    }

    /// Network inputs of the noisy frames (N, 9·M).
    #[getter]
    fn features<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let f = self.set.feature_count();
        new_f64(py, &[self.set.len(), f], |s| {
            for (i, o) in s
                .chunks_exact_mut(f.max(1))
                .enumerate()
                .take(self.set.len())
            {
                o.copy_from_slice(self.set.features_of(i));
            }
        })
    }

    /// The basis the coefficients belong to.
    #[getter]
    fn basis(&self) -> PyBasis {
        PyBasis {
            basis: std::sync::Arc::new(self.set.basis.clone()),
        }
    }

    fn __len__(&self) -> usize {
        self.set.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "TrainingSet(samples={}, arm={:?}, parameters={})",
            self.set.len(),
            self.set.basis.arm().name(),
            self.set.basis.parameters()
        )
    }
}

/// Draws a training set from a basis (a Basis or a basis file), as ``fastrod sample``
/// does: ``count`` coefficient vectors from the Gaussian of the dataset's coefficients
/// (``full_covariance``: the full covariance, else independent), their postures, and
/// marker poses with noise (``noise_position`` [fraction of L], ``noise_angle`` [rad]).
/// ``progress=True`` shows the library's progress bar on stderr (in a terminal). Writes
/// ``out`` when given; returns the TrainingSet.
#[pyfunction]
#[pyo3(signature = (basis, *, out = None, count = 100_000, seed = 0, noise_position = 0.02, noise_angle = 0.02, full_covariance = false, progress = false))]
#[allow(clippy::too_many_arguments)]
pub fn sample(
    py: Python<'_>,
    basis: &Bound<'_, PyAny>,
    out: Option<&Bound<'_, PyAny>>,
    count: usize,
    seed: u64,
    noise_position: f64,
    noise_angle: f64,
    full_covariance: bool,
    progress: bool,
) -> PyResult<PyTrainingSet> {
    let basis = basis_arg(py, basis)?;
    let opts = SampleOptions {
        count,
        seed,
        noise: MarkerNoise {
            position: noise_position,
            angle: noise_angle,
        },
        covariance: if full_covariance {
            Covariance::Full
        } else {
            Covariance::Diagonal
        },
    };
    let bar = fastrod::progress::LearnBar::new(progress);
    let set = py
        .detach(|| fastrod_learn::sample_with_progress(&basis, &opts, Some(&|e| bar.event(e))))
        .or_raise()?;
    if let Some(o) = out {
        let path = path_of(o, "out")?;
        py.detach(|| set.write_npz(&path))
            .or_raise_at(&folder_of(&path))?;
    }
    Ok(PyTrainingSet { set })
}

fn basis_arg(py: Python<'_>, basis: &Bound<'_, PyAny>) -> PyResult<StrainBasis> {
    if let Ok(b) = basis.cast::<PyBasis>() {
        return Ok((*b.get().basis).clone());
    }
    let path = path_of(basis, "basis")
        .map_err(|_| invalid("`basis` must be a Basis or the path of a basis file"))?;
    py.detach(|| StrainBasis::read_npz(&path))
        .or_raise_at(&path)
}

/// Trains a model on a training set (a TrainingSet or its file) without labels, on
/// ``J`` itself, as ``fastrod train`` does: ``epochs``, ``batch_size``, Adam
/// ``learning_rate`` with ``lr_schedule`` (``"constant"`` or ``"cosine"``), the
/// ``validation`` fraction, ``eta`` (default: the arm's), ``seed``, ``seeds`` networks (the
/// best is kept), ``hidden`` layer widths (default: the arm's); ``progress=True`` shows the
/// library's progress bar with the losses on stderr (in a terminal). Writes ``out`` when
/// given; returns the Model.
#[pyfunction]
#[pyo3(signature = (training, *, out = None, epochs = 100, batch_size = 128, learning_rate = 1e-3, lr_schedule = "constant", validation = 0.2, eta = None, seed = 0, seeds = 1, hidden = None, progress = false))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    training: &Bound<'_, PyAny>,
    out: Option<&Bound<'_, PyAny>>,
    epochs: usize,
    batch_size: usize,
    learning_rate: f64,
    lr_schedule: &str,
    validation: f64,
    eta: Option<f64>,
    seed: u64,
    seeds: usize,
    hidden: Option<Vec<usize>>,
    progress: bool,
) -> PyResult<PyModel> {
    let opts = TrainOptions {
        hidden,
        epochs,
        batch_size,
        learning_rate,
        lr_schedule: lr_schedule.parse::<LrSchedule>().map_err(invalid)?,
        validation_fraction: validation,
        eta,
        seed,
        seeds,
    };
    let bar = fastrod::progress::LearnBar::new(progress);
    let report = |e| bar.event(e);
    let outcome = if let Ok(t) = training.cast::<PyTrainingSet>() {
        let set = &t.get().set;
        py.detach(|| fastrod_learn::train_with_progress(set, &opts, Some(&report)))
            .or_raise()?
    } else {
        let path = path_of(training, "training").map_err(|_| {
            invalid("`training` must be a TrainingSet or the path of a training-set file")
        })?;
        let set = py
            .detach(|| TrainingSet::read_npz(&path))
            .or_raise_at(&path)?;
        py.detach(|| fastrod_learn::train_with_progress(&set, &opts, Some(&report)))
            .or_raise()?
    };
    if let Some(o) = out {
        let path = path_of(o, "out")?;
        py.detach(|| outcome.model.save(&path))
            .or_raise_at(&folder_of(&path))?;
    }
    Ok(PyModel {
        model: std::sync::Arc::new(outcome.model),
    })
}

/// A marker recording from a strain dataset, as ``fastrod markers`` does: the marker
/// poses of every frame with noise (``noise_position`` [fraction of L], ``noise_angle``
/// [rad]) and the dataset as ground truth. ``arm``: the arm when the dataset holds strains
/// only. Writes ``out`` when given; returns the Recording.
#[pyfunction]
#[pyo3(signature = (dataset, *, out = None, arm = None, noise_position = 0.02, noise_angle = 0.02, seed = 0))]
pub fn markers(
    py: Python<'_>,
    dataset: &Bound<'_, PyAny>,
    out: Option<&Bound<'_, PyAny>>,
    arm: Option<&Bound<'_, PyAny>>,
    noise_position: f64,
    noise_angle: f64,
    seed: u64,
) -> PyResult<PyRecording> {
    let noise = MarkerNoise {
        position: noise_position,
        angle: noise_angle,
    };
    if !noise.is_valid() {
        return Err(invalid(
            "noise_position and noise_angle must be finite and non-negative",
        ));
    }
    let dataset = dataset_of(py, dataset, arm)?;
    let recording = py.detach(|| MarkerRecording::from_dataset(&dataset, &noise, seed));
    if let Some(o) = out {
        let path = path_of(o, "out")?;
        py.detach(|| recording.write_npz(&path))
            .or_raise_at(&folder_of(&path))?;
    }
    Ok(PyRecording::wrap(py, recording))
}
