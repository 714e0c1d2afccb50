//! `fastrod.Model` (a trained network with its basis and arm) and `fastrod.Basis` (a PCA
//! strain basis).

use std::sync::Arc;

use fastrod_core::{MarkerFrame, Strain};
use fastrod_learn::{Model, StrainBasis};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::arm::{PyArm, vectors_array};
use crate::arrays::{ArrayPair, path_of, read_f64, read_strain};
use crate::errors::{OrRaiseAt, folder_of, invalid};
use crate::recording::{ArrayScratch, frame_from_arrays};

/// A trained model (``fastrod train``): the network, its basis and the arm it was trained
/// for, in one self-describing file. It refuses recordings and frames of another arm.
#[pyclass(name = "Model", module = "fastrod", frozen)]
pub struct PyModel {
    pub model: Arc<Model>,
}

/// A JSON text as a Python object (dicts, lists, numbers).
fn json_value<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl PyModel {
    /// Reads a model file (from ``fastrod train`` or ``fastrod.train``).
    ///
    /// Raises FileNotFoundError when the file is missing, FastrodError when it is not a
    /// fastrod model.
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<PyModel> {
        let path = path_of(path, "path")?;
        let model = py.detach(|| Model::load(&path)).or_raise_at(&path)?;
        Ok(PyModel {
            model: Arc::new(model),
        })
    }

    /// Writes the model file (safetensors with its metadata), atomically.
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let path = path_of(path, "path")?;
        py.detach(|| self.model.save(&path))
            .or_raise_at(&folder_of(&path))
    }

    /// The arm the model was trained for.
    #[getter]
    fn arm(&self) -> PyArm {
        PyArm {
            arm: self.model.arm().clone(),
        }
    }

    /// The model's strain basis.
    #[getter]
    fn basis(&self) -> PyBasis {
        PyBasis {
            basis: Arc::new(self.model.basis().clone()),
        }
    }

    /// The number of basis coefficients ``P`` the network predicts.
    #[getter]
    fn parameters(&self) -> usize {
        self.model.parameters()
    }

    /// The number of network inputs (9 per marker).
    #[getter]
    fn inputs(&self) -> usize {
        self.model.inputs()
    }

    /// The training run's settings and results (epochs, learning rate, validation loss, …).
    #[getter]
    fn training<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text =
            serde_json::to_string(self.model.training()).map_err(|e| invalid(e.to_string()))?;
        json_value(py, &text)
    }

    /// The network's coefficients ``α`` (P,) for one frame with every marker seen:
    /// ``marker_position (M, 3)``, ``marker_director (M, 3, 3)`` in row form.
    fn coefficients<'py>(
        &self,
        py: Python<'py>,
        marker_position: &Bound<'py, PyAny>,
        marker_director: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let arm = self.model.arm();
        let mut frame = MarkerFrame::empty(arm.marker_count());
        frame_from_arrays(
            arm,
            marker_position,
            marker_director,
            None,
            &mut frame,
            &mut ArrayScratch::default(),
        )?;
        if frame.valid_count() != frame.len() {
            return Err(invalid(
                "the network needs every marker: a marker holds NaN; use a Reconstructor with solver='nn+lm' for frames with occluded markers",
            ));
        }
        let mut scratch = self.model.scratch();
        let mut out = vec![0.0; self.model.parameters()];
        self.model.coefficients_into(&frame, &mut scratch, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(arm={:?}, parameters={}, inputs={})",
            self.model.arm().name(),
            self.model.parameters(),
            self.model.inputs()
        )
    }
}

/// A PCA strain basis (``fastrod reduce``): ``ε_i(s) = mean_i(s) + std_i(s)·Σ_j α_ij
/// φ_ij(s)`` per free strain component, on its arm.
#[pyclass(name = "Basis", module = "fastrod", frozen)]
pub struct PyBasis {
    pub basis: Arc<StrainBasis>,
}

#[pymethods]
impl PyBasis {
    /// Reads a basis file (``.npz`` from ``fastrod reduce`` or ``fastrod.reduce``).
    ///
    /// Raises FileNotFoundError when the file is missing, FastrodError when it is invalid.
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<PyBasis> {
        let path = path_of(path, "path")?;
        let basis = py
            .detach(|| StrainBasis::read_npz(&path))
            .or_raise_at(&path)?;
        Ok(PyBasis {
            basis: Arc::new(basis),
        })
    }

    /// Writes the basis file (``.npz``), atomically.
    fn save(&self, py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<()> {
        let path = path_of(path, "path")?;
        py.detach(|| self.basis.write_npz(&path))
            .or_raise_at(&folder_of(&path))
    }

    /// The arm of the basis.
    #[getter]
    fn arm(&self) -> PyArm {
        PyArm {
            arm: self.basis.arm().clone(),
        }
    }

    /// The number of coefficients ``P``.
    #[getter]
    fn parameters(&self) -> usize {
        self.basis.parameters()
    }

    /// Per component, the fraction of variance each kept function explains, e.g.
    /// ``{"kappa1": [0.91, 0.07, 0.01], …}``.
    #[getter]
    fn explained_variance(&self) -> Vec<(&'static str, Vec<f64>)> {
        self.basis
            .explained_variance()
            .into_iter()
            .map(|(c, v)| (c.name(), v))
            .collect()
    }

    /// The mean of the dataset's coefficients (P,) (the sampler's Gaussian).
    #[getter]
    fn coefficient_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.basis.coefficient_mean())
    }

    /// The strain field of coefficients ``alpha (P,)``: ``(kappa (3, n-1), nu (3, n))``.
    fn strain<'py>(&self, py: Python<'py>, alpha: &Bound<'py, PyAny>) -> PyResult<ArrayPair<'py>> {
        let p = self.basis.parameters();
        let mut a = Vec::new();
        read_f64(
            alpha,
            "alpha",
            &[Some(p)],
            &format!("one coefficient per basis function ({p})"),
            &mut a,
        )?;
        if a.iter().any(|x| !x.is_finite()) {
            return Err(invalid("`alpha` holds NaN or infinity"));
        }
        let s: Strain = self.basis.strain(&a);
        Ok((vectors_array(py, &s.kappa), vectors_array(py, &s.nu)))
    }

    /// The coefficients ``α (P,)`` of a strain field, its projection onto the basis:
    /// ``kappa (3, n-1)``, ``nu (3, n)`` (default: the rest ``ν``).
    #[pyo3(signature = (kappa, nu = None))]
    fn project<'py>(
        &self,
        py: Python<'py>,
        kappa: &Bound<'py, PyAny>,
        nu: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let arm = self.basis.arm();
        let s = read_strain(kappa, nu, arm.rest_strain(), arm.name())?;
        Ok(PyArray1::from_vec(py, self.basis.project(&s)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Basis(arm={:?}, parameters={}, frames={})",
            self.basis.arm().name(),
            self.basis.parameters(),
            self.basis.frames()
        )
    }
}
