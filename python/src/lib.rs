//! `fastrod._fastrod`: the Python bindings of fastrod (PyO3 + NumPy), a thin layer over
//! the `fastrod` facade and the public types of its layer crates. The Python package
//! `fastrod` (python/fastrod/__init__.py) re-exports everything here; the docstrings and
//! the type stubs (`_fastrod.pyi`) are the user-facing documentation.
//!
//! Array conventions (docs/conventions.md §1, §6): marker poses come as in a marker
//! recording file, `marker_position (M, 3)` and `marker_director (M, 3, 3)` in row form
//! (`[m, i, :]` = `d_(i+1)` of marker `m`, i.e. `Q_m = R_mᵀ`); postures and strains go out
//! as in a reconstruction file, PyElastica's layout: `position (3, n+1)`,
//! `director (3, 3, n)` (row form), `kappa (3, n−1)`, `nu (3, n)`, with a leading frame axis
//! for recordings.
//!
//! Errors: every library error becomes a `fastrod.FastrodError` (a `ValueError`) with the
//! library's message, a missing file a `FileNotFoundError`; inputs are checked before they
//! reach the library, which never sees an array of the wrong shape.

mod arm;
mod arrays;
mod errors;
mod model;
mod pipeline;
mod reconstructor;
mod recording;

use pyo3::prelude::*;

/// The module `fastrod._fastrod`.
#[pymodule]
fn _fastrod(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FastrodError", py.get_type::<errors::FastrodError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PRESETS", fastrod_core::arm::PRESETS.to_vec())?;
    m.add(
        "SOLVERS",
        fastrod_solve::SolverKind::ALL
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>(),
    )?;
    m.add_class::<arm::PyArm>()?;
    m.add_class::<arm::PyObjectiveTerms>()?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<model::PyBasis>()?;
    m.add_class::<recording::PyRecording>()?;
    m.add_class::<recording::PyReconstruction>()?;
    m.add_class::<reconstructor::PyReconstructor>()?;
    m.add_class::<reconstructor::PyFrameResult>()?;
    m.add_class::<pipeline::PyTrainingSet>()?;
    m.add_function(wrap_pyfunction!(pipeline::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::reduce, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::sample, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::train, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::markers, m)?)?;
    Ok(())
}
