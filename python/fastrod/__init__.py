"""fastrod: real-time reconstruction of soft continuum arms (Cosserat rods) from a few
noisy marker poses, from Python.

A thin layer over the Rust library (PyO3 + NumPy): every number is the library's, the same
that the ``fastrod`` command line writes.

Array conventions (the repository's docs/conventions.md §1, §6):

- marker poses go in as in a marker recording file: ``marker_position (M, 3)`` [m] and
  ``marker_director (M, 3, 3)`` in *row form*, ``marker_director[m, i, :]`` = ``d_(i+1)`` of
  marker ``m`` in lab coordinates (``Q_m = R_m.T``; the rotation ``R_m = [d1 d2 d3]`` is
  ``marker_director[m].T``), with a leading frame axis ``T`` for recordings;
- postures and strains come out as in a reconstruction file, PyElastica's layout:
  ``position (3, n+1)``, ``director (3, 3, n)`` (row form, ``director[i, :, k]`` =
  ``d_(i+1)`` of element ``k``), ``kappa (3, n-1)``, ``nu (3, n)``.

Errors are ``fastrod.FastrodError`` (a ``ValueError``) with the library's message, or
``FileNotFoundError`` for a missing file.

>>> import fastrod
>>> arm = fastrod.Arm.preset("br2")
>>> kappa, nu = arm.rest_strain()
>>> position, director = arm.integrate(kappa, nu)
>>> round(float(position[2, -1]), 3)  # hangs L = 0.288 m along -z
-0.288
"""

from ._fastrod import (
    PRESETS,
    SOLVERS,
    Arm,
    Basis,
    FastrodError,
    FrameResult,
    Model,
    ObjectiveTerms,
    Reconstruction,
    Reconstructor,
    Recording,
    TrainingSet,
    __version__,
    markers,
    reduce,
    sample,
    simulate,
    train,
)

__all__ = [
    "PRESETS",
    "SOLVERS",
    "Arm",
    "Basis",
    "FastrodError",
    "FrameResult",
    "Model",
    "ObjectiveTerms",
    "Reconstruction",
    "Reconstructor",
    "Recording",
    "TrainingSet",
    "__version__",
    "markers",
    "reduce",
    "sample",
    "simulate",
    "train",
]
