"""Type stubs of fastrod's compiled module (see fastrod/__init__.py for the conventions)."""

import os
from typing import Any, Callable, Literal, Optional, Sequence, Union, final

import numpy as np
import numpy.typing as npt

__version__: str
PRESETS: list[str]
SOLVERS: list[str]

__all__ = [
    "Arm",
    "Basis",
    "FastrodError",
    "FrameResult",
    "Model",
    "ObjectiveTerms",
    "PRESETS",
    "Reconstruction",
    "Reconstructor",
    "Recording",
    "SOLVERS",
    "TrainingSet",
    "__version__",
    "markers",
    "reduce",
    "sample",
    "simulate",
    "train",
]

# aliases of the stubs only (private: not in the module)
_F64 = npt.NDArray[np.float64]
_Bool = npt.NDArray[np.bool_]
_ArrayLike = npt.ArrayLike
_PathLike = Union[str, "os.PathLike[str]"]
_Solver = Literal["nn", "nn+lm", "nn+map", "lm", "lm-full", "fb"]
_Temporal = Literal["none", "filter"]

class FastrodError(ValueError):
    """Bad input to fastrod or a computation it cannot finish; the message names the field
    and the fix."""

@final
class ObjectiveTerms:
    """``J = U + η/2·Φ`` and its parts at a strain field (``Arm.objective``)."""

    J: float
    U: float
    Phi: float
    error: float
    normalized_loss: float
    valid_markers: int
    eta: float
    gradient_kappa: Optional[_F64]
    gradient_nu: Optional[_F64]

@final
class Arm:
    """A soft arm as a discrete Cosserat rod: grid, stiffness, base pose, markers."""

    @staticmethod
    def preset(name: str) -> Arm: ...
    @staticmethod
    def load(path: _PathLike) -> Arm: ...
    @staticmethod
    def from_toml(text: str) -> Arm: ...
    @staticmethod
    def from_json(text: str) -> Arm: ...
    def to_toml(self) -> str: ...
    def to_json(self) -> str: ...
    def with_markers(self, arc_lengths: Sequence[float]) -> Arm: ...
    def with_eta(self, eta: float) -> Arm: ...
    def difference(self, other: Arm) -> Optional[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def length(self) -> float: ...
    @property
    def elements(self) -> int: ...
    @property
    def marker_count(self) -> int: ...
    @property
    def marker_arc_lengths(self) -> _F64: ...
    @property
    def eta(self) -> float: ...
    @property
    def free_strains(self) -> list[str]: ...
    @property
    def rest_lengths(self) -> _F64: ...
    @property
    def node_arc_lengths(self) -> _F64: ...
    @property
    def element_centres(self) -> _F64: ...
    @property
    def element_radius(self) -> _F64: ...
    def rest_strain(self) -> tuple[_F64, _F64]:
        """``(kappa (3, n-1), nu (3, n))`` at rest."""
    def integrate(self, kappa: _ArrayLike, nu: Optional[_ArrayLike] = None) -> tuple[_F64, _F64]:
        """Strains → ``(position (3, n+1), director (3, 3, n))`` (row form)."""
    def marker_poses(
        self, kappa: _ArrayLike, nu: Optional[_ArrayLike] = None
    ) -> tuple[_F64, _F64]:
        """Strains → exact ``(marker_position (M, 3), marker_director (M, 3, 3))`` (row form)."""
    def objective(
        self,
        kappa: _ArrayLike,
        nu: Optional[_ArrayLike],
        marker_position: _ArrayLike,
        marker_director: _ArrayLike,
        valid: Optional[_ArrayLike] = None,
        *,
        eta: Optional[float] = None,
        gradient: bool = False,
    ) -> ObjectiveTerms:
        """``J = U + η/2·Φ`` of a strain field against one frame (and its gradient)."""

@final
class Basis:
    """A PCA strain basis (``fastrod reduce``)."""

    @staticmethod
    def load(path: _PathLike) -> Basis: ...
    def save(self, path: _PathLike) -> None: ...
    @property
    def arm(self) -> Arm: ...
    @property
    def parameters(self) -> int: ...
    @property
    def explained_variance(self) -> list[tuple[str, list[float]]]: ...
    @property
    def coefficient_mean(self) -> _F64: ...
    def strain(self, alpha: _ArrayLike) -> tuple[_F64, _F64]: ...
    def project(self, kappa: _ArrayLike, nu: Optional[_ArrayLike] = None) -> _F64: ...

@final
class Model:
    """A trained model (``fastrod train``): network, basis and arm."""

    @staticmethod
    def load(path: _PathLike) -> Model: ...
    def save(self, path: _PathLike) -> None: ...
    @property
    def arm(self) -> Arm: ...
    @property
    def basis(self) -> Basis: ...
    @property
    def parameters(self) -> int: ...
    @property
    def inputs(self) -> int: ...
    @property
    def training(self) -> dict[str, Any]: ...
    def coefficients(self, marker_position: _ArrayLike, marker_director: _ArrayLike) -> _F64: ...

@final
class Recording:
    """A marker recording: ``marker_position (T, M, 3)``, ``marker_director (T, M, 3, 3)``
    (row form), ``valid (T, M)``, ``time (T,)``, ``marker_s (M,)``."""

    time: _F64
    marker_s: _F64
    marker_position: _F64
    marker_director: _F64
    valid: _Bool
    def __new__(
        cls,
        marker_position: _ArrayLike,
        marker_director: _ArrayLike,
        valid: Optional[_ArrayLike] = None,
        *,
        time: Optional[_ArrayLike] = None,
        arm: Optional[Arm] = None,
        marker_s: Optional[_ArrayLike] = None,
    ) -> Recording: ...
    @staticmethod
    def load(path: _PathLike) -> Recording: ...
    def save(self, path: _PathLike) -> None: ...
    @property
    def arm(self) -> Optional[Arm]: ...
    @property
    def has_truth(self) -> bool: ...
    def __len__(self) -> int: ...

@final
class Reconstruction:
    """A reconstructed recording: the arrays of a reconstruction file (frames on axis 0)."""

    time: _F64
    position: _F64
    director: _F64
    kappa: _F64
    nu: _F64
    coefficients: _F64
    J: _F64
    error: _F64
    normalized_loss: _F64
    latency_s: _F64
    iterations: npt.NDArray[np.int64]
    flagged: _Bool
    beyond_prior: _Bool
    smoothed: _Bool
    covariance: Optional[_F64]
    strain_variance: Optional[_F64]
    solver: str
    summary: str
    def save(self, path: _PathLike) -> None: ...
    @property
    def arm(self) -> Arm: ...
    def __len__(self) -> int: ...

@final
class FrameResult:
    """One reconstructed frame (``Reconstructor.reconstruct``)."""

    position: _F64
    director: _F64
    kappa: _F64
    nu: _F64
    coefficients: _F64
    marker_misfit: _F64
    fitted: _Bool
    covariance: Optional[_F64]
    information: Optional[_F64]
    strain_variance: Optional[_F64]
    J: float
    U: float
    Phi: float
    error: float
    normalized_loss: float
    network_J: float
    iterations: int
    converged: bool
    latency: float
    status: Literal["reconstructed", "no_valid_markers", "occluded"]
    flagged: bool
    prior_distance: float
    beyond_prior: bool
    @property
    def tip(self) -> _F64: ...

@final
class Reconstructor:
    """Marker poses → posture and strains, frame after frame (warm-started)."""

    def __new__(
        cls,
        source: Union[Model, Basis, Arm, _PathLike],
        solver: Optional[_Solver] = None,
        *,
        refine_steps: Optional[int] = None,
        warm_start: bool = True,
        huber: Optional[float] = None,
        covariance: bool = False,
        eta: Optional[float] = None,
        lm_iterations: Optional[int] = None,
        lm_tolerance: Optional[float] = None,
        fb_iterations: Optional[int] = None,
        fb_step: Optional[float] = None,
        fb_tolerance: Optional[float] = None,
        temporal: Optional[_Temporal] = None,
        noise_position: Optional[float] = None,
        noise_angle: Optional[float] = None,
        trust_prior: bool = False,
    ) -> Reconstructor: ...
    def reconstruct(
        self,
        marker_position: _ArrayLike,
        marker_director: _ArrayLike,
        valid: Optional[_ArrayLike] = None,
        *,
        out: Optional[FrameResult] = None,
        time: Optional[float] = None,
    ) -> FrameResult:
        """One frame: ``marker_position (M, 3)``, ``marker_director (M, 3, 3)`` (row form),
        ``valid (M,)``; ``time`` [s] for the temporal filter."""
    def reconstruct_recording(
        self,
        recording: Union[Recording, _PathLike, _ArrayLike],
        marker_director: Optional[_ArrayLike] = None,
        valid: Optional[_ArrayLike] = None,
        *,
        time: Optional[_ArrayLike] = None,
        parallel: bool = True,
        chunk: int = 0,
    ) -> Reconstruction:
        """A whole recording with the GIL released, as ``fastrod reconstruct``."""
    def reset(self) -> None: ...
    def fork(self) -> Reconstructor: ...
    def result(self) -> FrameResult: ...
    @property
    def arm(self) -> Arm: ...
    @property
    def solver(self) -> _Solver: ...
    @property
    def parameters(self) -> int: ...
    @property
    def sequential(self) -> bool: ...

@final
class TrainingSet:
    """A training set (``fastrod sample``): ``coefficients (N, P)``, ``features (N, 9·M)``."""

    @staticmethod
    def load(path: _PathLike) -> TrainingSet: ...
    def save(self, path: _PathLike) -> None: ...
    @property
    def coefficients(self) -> _F64: ...
    @property
    def features(self) -> _F64: ...
    @property
    def basis(self) -> Basis: ...
    def __len__(self) -> int: ...

def simulate(
    arm: Optional[_PathLike] = None,
    *,
    out: Optional[_PathLike] = None,
    protocol: Optional[str] = None,
    schedule: Optional[_PathLike] = None,
    duration: Optional[float] = None,
    dt: float = 1e-5,
    fps: float = 30.0,
    exact: bool = False,
    progress: Optional[Callable[[int, int], object]] = None,
) -> dict[str, Any]: ...
def reduce(
    dataset: _PathLike,
    *,
    out: Optional[_PathLike] = None,
    components: Union[int, Sequence[int], None] = None,
    variance: Optional[float] = None,
    every: int = 1,
    arm: Union[Arm, _PathLike, None] = None,
) -> Basis: ...
def sample(
    basis: Union[Basis, _PathLike],
    *,
    out: Optional[_PathLike] = None,
    count: int = 100_000,
    seed: int = 0,
    noise_position: float = 0.02,
    noise_angle: float = 0.02,
    full_covariance: bool = False,
    progress: bool = False,
) -> TrainingSet: ...
def train(
    training: Union[TrainingSet, _PathLike],
    *,
    out: Optional[_PathLike] = None,
    epochs: int = 100,
    batch_size: int = 128,
    learning_rate: float = 1e-3,
    lr_schedule: Literal["constant", "cosine"] = "constant",
    validation: float = 0.2,
    eta: Optional[float] = None,
    seed: int = 0,
    seeds: int = 1,
    hidden: Optional[Sequence[int]] = None,
    progress: bool = False,
) -> Model: ...
def markers(
    dataset: _PathLike,
    *,
    out: Optional[_PathLike] = None,
    arm: Union[Arm, _PathLike, None] = None,
    noise_position: float = 0.02,
    noise_angle: float = 0.02,
    seed: int = 0,
) -> Recording: ...
