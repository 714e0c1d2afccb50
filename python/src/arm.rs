//! `fastrod.Arm`: an arm description (preset or TOML/JSON), its grid and markers, strains →
//! posture, and the objective `J = U + η/2·Φ` with its exact gradient.

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{Arm, MarkerFrame, Objective, Pose, Strain, Workspace, integrate};
use numpy::{PyArray1, PyArrayDyn};
use pyo3::prelude::*;

use crate::arrays::{
    ArrayPair, new_f64, path_of, read_strain, write_directors, write_points, write_positions,
    write_row_forms, write_vectors,
};
use crate::errors::{OrRaise, OrRaiseAt, invalid};
use crate::recording::frame_from_arrays;

/// A soft arm as a discrete Cosserat rod (docs/conventions.md §1–§3): grid, stiffness, base
/// pose, marker arc lengths and the free strains of its reconstruction.
///
/// Build one from a preset (``Arm.preset("br2")``, ``"octopus"``), an arm file
/// (``Arm.load("arm.toml")``, ``.json``) or text (``Arm.from_toml(text)``). Arrays follow
/// PyElastica's per-frame layout: strains ``kappa (3, n-1)`` (per rest length, material
/// frame) and ``nu (3, n)``; postures ``position (3, n+1)`` and ``director (3, 3, n)`` in
/// row form (``director[i, :, k]`` is ``d_(i+1)`` of element ``k`` in lab coordinates).
#[pyclass(name = "Arm", module = "fastrod", frozen)]
#[derive(Clone)]
pub struct PyArm {
    pub arm: Arm,
}

/// The value of the objective and its parts at a strain field.
#[pyclass(name = "ObjectiveTerms", module = "fastrod", frozen, get_all)]
pub struct PyObjectiveTerms {
    /// ``J = U + η/2·Φ``.
    #[pyo3(name = "J")]
    pub value: f64,
    /// The elastic energy ``U`` [J].
    #[pyo3(name = "U")]
    pub energy: f64,
    /// The marker mismatch ``Φ = Σ_m |x(s_m) − x_m|²/L² + ‖R(s_m) − R_m‖²_F/8``.
    #[pyo3(name = "Phi")]
    pub mismatch: f64,
    /// The reconstruction error ``e = Φ/N_m`` over the valid markers (the publication's e_t).
    pub error: f64,
    /// The normalised loss ``J/(η·N_m)``.
    pub normalized_loss: f64,
    /// Markers that entered ``Φ``.
    pub valid_markers: usize,
    /// The weight ``η``.
    pub eta: f64,
    /// ``∂J/∂κ`` (3, n−1) when the gradient was asked for, else None (zero for strains the arm
    /// holds fixed).
    pub gradient_kappa: Option<Py<PyArrayDyn<f64>>>,
    /// ``∂J/∂ν`` (3, n) when the gradient was asked for, else None.
    pub gradient_nu: Option<Py<PyArrayDyn<f64>>>,
}

#[pymethods]
impl PyObjectiveTerms {
    fn __repr__(&self) -> String {
        format!(
            "ObjectiveTerms(J={:.6e}, U={:.6e}, Phi={:.6e}, valid_markers={}, eta={})",
            self.value, self.energy, self.mismatch, self.valid_markers, self.eta
        )
    }
}

impl PyArm {
    fn rest(&self) -> &Strain {
        self.arm.rest_strain()
    }

    fn strain(&self, kappa: &Bound<'_, PyAny>, nu: Option<&Bound<'_, PyAny>>) -> PyResult<Strain> {
        read_strain(kappa, nu, self.rest(), self.arm.name())
    }
}

/// `(3, m)` array of a vector field.
pub fn vectors_array<'py>(
    py: Python<'py>,
    v: &[fastrod_core::Vec3],
) -> Bound<'py, PyArrayDyn<f64>> {
    new_f64(py, &[3, v.len()], |s| write_vectors(s, v))
}

#[pymethods]
impl PyArm {
    /// A built-in arm by name: ``"br2"`` (the BR2 pneumatic arm) or ``"octopus"``.
    ///
    /// Raises FastrodError for an unknown name.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<PyArm> {
        Ok(PyArm {
            arm: Arm::preset(name).or_raise()?,
        })
    }

    /// Reads an arm file: ``.json`` is JSON, anything else TOML (the schema of
    /// ``fastrod arm show``).
    ///
    /// Raises FileNotFoundError when the file is missing, FastrodError when it is invalid.
    #[staticmethod]
    fn load(path: &Bound<'_, PyAny>) -> PyResult<PyArm> {
        let path = path_of(path, "path")?;
        Ok(PyArm {
            arm: Arm::load(&path).or_raise_at(&path)?,
        })
    }

    /// Parses an arm description in TOML.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<PyArm> {
        Ok(PyArm {
            arm: Arm::from_toml_str(text).or_raise()?,
        })
    }

    /// Parses an arm description in JSON.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<PyArm> {
        Ok(PyArm {
            arm: Arm::from_json_str(text).or_raise()?,
        })
    }

    /// The description as TOML (readable by ``Arm.from_toml`` and ``fastrod --arm``).
    fn to_toml(&self) -> String {
        self.arm.to_toml_string()
    }

    /// The description as JSON (one line).
    fn to_json(&self) -> String {
        self.arm.to_json_string()
    }

    /// The same arm with other marker arc lengths ``s_m`` in (0, L], increasing [m].
    fn with_markers(&self, arc_lengths: Vec<f64>) -> PyResult<PyArm> {
        Ok(PyArm {
            arm: self.arm.with_markers(arc_lengths).or_raise()?,
        })
    }

    /// The same arm with another weight ``η`` of the marker mismatch in ``J = U + η/2·Φ``.
    fn with_eta(&self, eta: f64) -> PyResult<PyArm> {
        Ok(PyArm {
            arm: self.arm.with_eta(eta).or_raise()?,
        })
    }

    /// The first difference of rod or marker layout to ``other`` (names aside), or None
    /// when they describe the same arm.
    fn difference(&self, other: &PyArm) -> Option<String> {
        self.arm.difference(&other.arm)
    }

    /// The name.
    #[getter]
    fn name(&self) -> &str {
        self.arm.name()
    }

    /// The rest length ``L`` [m].
    #[getter]
    fn length(&self) -> f64 {
        self.arm.length()
    }

    /// The number of elements ``n``.
    #[getter]
    fn elements(&self) -> usize {
        self.arm.elements()
    }

    /// The number of markers ``M``.
    #[getter]
    fn marker_count(&self) -> usize {
        self.arm.marker_count()
    }

    /// The marker arc lengths ``s_m`` (M,) [m], base to tip.
    #[getter]
    fn marker_arc_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.arm.marker_arc_lengths())
    }

    /// The default weight ``η`` of the marker mismatch.
    #[getter]
    fn eta(&self) -> f64 {
        self.arm.eta()
    }

    /// The free strain components, e.g. ``["kappa1", "kappa2", "kappa3"]`` for BR2.
    #[getter]
    fn free_strains(&self) -> Vec<&'static str> {
        self.arm
            .free_strains()
            .components()
            .map(|c| c.name())
            .collect()
    }

    /// Rest element lengths ``l0`` (n,) [m].
    #[getter]
    fn rest_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.arm.rest_lengths())
    }

    /// Node arc lengths (n+1,) [m].
    #[getter]
    fn node_arc_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.arm.node_arc_lengths())
    }

    /// Element centres (n,) [m].
    #[getter]
    fn element_centres<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.arm.element_centres())
    }

    /// Element radii (n,) [m].
    #[getter]
    fn element_radius<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.arm.element_radius())
    }

    /// The rest strains ``(kappa (3, n-1), nu (3, n))``.
    fn rest_strain<'py>(&self, py: Python<'py>) -> ArrayPair<'py> {
        let r = self.rest();
        (vectors_array(py, &r.kappa), vectors_array(py, &r.nu))
    }

    /// The posture of a strain field (docs/conventions.md §2): ``kappa (3, n-1)`` and
    /// ``nu (3, n)`` (default: the rest ``ν``) → ``(position (3, n+1), director (3, 3, n))``,
    /// the directors in row form (``director[i, :, k]`` = ``d_(i+1)`` of element ``k``).
    #[pyo3(signature = (kappa, nu = None))]
    fn integrate<'py>(
        &self,
        py: Python<'py>,
        kappa: &Bound<'py, PyAny>,
        nu: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<ArrayPair<'py>> {
        let strain = self.strain(kappa, nu)?;
        let p = integrate(&self.arm, &strain);
        let n = self.arm.elements();
        Ok((
            new_f64(py, &[3, n + 1], |s| write_positions(s, &p)),
            new_f64(py, &[3, 3, n], |s| write_directors(s, &p)),
        ))
    }

    /// The exact marker poses of a strain field (docs/conventions.md §3), in the layout of
    /// a recording frame: ``(marker_position (M, 3), marker_director (M, 3, 3))``, the
    /// directors in row form (``marker_director[m, i, :]`` = ``d_(i+1)`` of marker ``m``).
    #[pyo3(signature = (kappa, nu = None))]
    fn marker_poses<'py>(
        &self,
        py: Python<'py>,
        kappa: &Bound<'py, PyAny>,
        nu: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<ArrayPair<'py>> {
        let strain = self.strain(kappa, nu)?;
        let p = integrate(&self.arm, &strain);
        let m = self.arm.marker_count();
        let mut poses = vec![Pose::IDENTITY; m];
        marker_poses_into(&self.arm, &strain, &p, &mut poses);
        let x: Vec<_> = poses.iter().map(|p| p.position).collect();
        let r: Vec<_> = poses.iter().map(|p| p.lab_from_material).collect();
        Ok((
            new_f64(py, &[m, 3], |s| write_points(s, &x)),
            new_f64(py, &[m, 3, 3], |s| write_row_forms(s, &r)),
        ))
    }

    /// The objective ``J = U + η/2·Φ`` (docs/conventions.md §4) of a strain field against
    /// one frame of marker poses: ``kappa (3, n-1)``, ``nu (3, n)`` (None: the rest ``ν``),
    /// ``marker_position (M, 3)``, ``marker_director (M, 3, 3)`` in row form, ``valid (M,)``
    /// (None: a marker holding NaN is occluded), ``eta`` (None: the arm's). With
    /// ``gradient=True`` also the exact gradient ``∂J/∂κ``, ``∂J/∂ν`` (one reverse sweep).
    #[pyo3(signature = (kappa, nu, marker_position, marker_director, valid = None, *, eta = None, gradient = false))]
    #[allow(clippy::too_many_arguments)]
    fn objective(
        &self,
        py: Python<'_>,
        kappa: &Bound<'_, PyAny>,
        nu: Option<&Bound<'_, PyAny>>,
        marker_position: &Bound<'_, PyAny>,
        marker_director: &Bound<'_, PyAny>,
        valid: Option<&Bound<'_, PyAny>>,
        eta: Option<f64>,
        gradient: bool,
    ) -> PyResult<PyObjectiveTerms> {
        let strain = self.strain(kappa, nu)?;
        let mut frame = MarkerFrame::empty(self.arm.marker_count());
        frame_from_arrays(
            &self.arm,
            marker_position,
            marker_director,
            valid,
            &mut frame,
            &mut Default::default(),
        )?;
        let eta = eta.unwrap_or(self.arm.eta());
        if !(eta.is_finite() && eta > 0.0) {
            return Err(invalid(format!(
                "eta = {eta} is out of range: a positive weight of the marker mismatch, e.g. 1e4"
            )));
        }
        let objective = Objective::with_eta(&self.arm, eta);
        let mut ws = Workspace::new(&self.arm);
        let (terms, grad) = if gradient {
            let mut g = Strain::zeros(self.arm.elements());
            let t = objective.value_and_gradient(&self.arm, &strain, &frame, &mut ws, &mut g);
            (t, Some(g))
        } else {
            (objective.value(&self.arm, &strain, &frame, &mut ws), None)
        };
        Ok(PyObjectiveTerms {
            value: terms.value,
            energy: terms.energy,
            mismatch: terms.mismatch,
            error: terms.error(),
            normalized_loss: terms.normalized_loss(),
            valid_markers: terms.valid_markers,
            eta: terms.eta,
            gradient_kappa: grad.as_ref().map(|g| vectors_array(py, &g.kappa).unbind()),
            gradient_nu: grad.as_ref().map(|g| vectors_array(py, &g.nu).unbind()),
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Arm(name={:?}, length={}, elements={}, markers={:?})",
            self.arm.name(),
            self.arm.length(),
            self.arm.elements(),
            self.arm.marker_arc_lengths()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyArm>().is_ok_and(|o| {
            self.arm.difference(&o.get().arm).is_none() && self.arm.name() == o.get().arm.name()
        })
    }

    fn __hash__(&self) -> PyResult<isize> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "an Arm is not hashable",
        ))
    }

    fn __reduce__(slf: &Bound<'_, Self>) -> PyResult<(Py<PyAny>, (String,))> {
        let py = slf.py();
        let cls = py.get_type::<PyArm>().getattr("from_json")?.unbind();
        Ok((cls, (slf.get().arm.to_json_string(),)))
    }
}
