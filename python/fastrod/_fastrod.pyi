"""Type stubs of fastrod's compiled module (see fastrod/__init__.py for the conventions)."""

import os
from typing import Any, Callable, Literal, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
PRESETS: list[str]
SOLVERS: list[str]

F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]
ArrayLike = npt.ArrayLike
PathLike = Union[str, "os.PathLike[str]"]
Solver = Literal["nn", "nn+lm", "lm", "lm-full", "fb"]

class FastrodError(ValueError):
    """Bad input to fastrod or a computation it cannot finish; the message names the field
    and the fix."""

class ObjectiveTerms:
    """``J = U + η/2·Φ`` and its parts at a strain field (``Arm.objective``)."""

    J: float
    U: float
    Phi: float
    error: float
    normalized_loss: float
    valid_markers: int
    eta: float
    gradient_kappa: Optional[F64]
    gradient_nu: Optional[F64]

class Arm:
    """A soft arm as a discrete Cosserat rod: grid, stiffness, base pose, markers."""

    @staticmethod
    def preset(name: str) -> Arm: ...
    @staticmethod
    def load(path: PathLike) -> Arm: ...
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
    def marker_arc_lengths(self) -> F64: ...
    @property
    def eta(self) -> float: ...
    @property
    def free_strains(self) -> list[str]: ...
    @property
    def rest_lengths(self) -> F64: ...
    @property
    def node_arc_lengths(self) -> F64: ...
    @property
    def element_centres(self) -> F64: ...
    @property
    def element_radius(self) -> F64: ...
    def rest_strain(self) -> tuple[F64, F64]:
        """``(kappa (3, n-1), nu (3, n))`` at rest."""
    def integrate(self, kappa: ArrayLike, nu: Optional[ArrayLike] = None) -> tuple[F64, F64]:
        """Strains → ``(position (3, n+1), director (3, 3, n))`` (row form)."""
    def marker_poses(
        self, kappa: ArrayLike, nu: Optional[ArrayLike] = None
    ) -> tuple[F64, F64]:
        """Strains → exact ``(marker_position (M, 3), marker_director (M, 3, 3))`` (row form)."""
    def objective(
        self,
        kappa: ArrayLike,
        nu: Optional[ArrayLike],
        marker_position: ArrayLike,
        marker_director: ArrayLike,
        valid: Optional[ArrayLike] = None,
        *,
        eta: Optional[float] = None,
        gradient: bool = False,
    ) -> ObjectiveTerms:
        """``J = U + η/2·Φ`` of a strain field against one frame (and its gradient)."""

class Basis:
    """A PCA strain basis (``fastrod reduce``)."""

    @staticmethod
    def load(path: PathLike) -> Basis: ...
    def save(self, path: PathLike) -> None: ...
    @property
    def arm(self) -> Arm: ...
    @property
    def parameters(self) -> int: ...
    @property
    def explained_variance(self) -> list[tuple[str, list[float]]]: ...
    @property
    def coefficient_mean(self) -> F64: ...
    def strain(self, alpha: ArrayLike) -> tuple[F64, F64]: ...
    def project(self, kappa: ArrayLike, nu: Optional[ArrayLike] = None) -> F64: ...

class Model:
    """A trained model (``fastrod train``): network, basis and arm."""

    @staticmethod
    def load(path: PathLike) -> Model: ...
    def save(self, path: PathLike) -> None: ...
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
    def coefficients(self, marker_position: ArrayLike, marker_director: ArrayLike) -> F64: ...

class Recording:
    """A marker recording: ``marker_position (T, M, 3)``, ``marker_director (T, M, 3, 3)``
    (row form), ``valid (T, M)``, ``time (T,)``, ``marker_s (M,)``."""

    time: F64
    marker_s: F64
    marker_position: F64
    marker_director: F64
    valid: Bool
    def __init__(
        self,
        marker_position: ArrayLike,
        marker_director: ArrayLike,
        valid: Optional[ArrayLike] = None,
        *,
        time: Optional[ArrayLike] = None,
        arm: Optional[Arm] = None,
        marker_s: Optional[ArrayLike] = None,
    ) -> None: ...
    @staticmethod
    def load(path: PathLike) -> Recording: ...
    def save(self, path: PathLike) -> None: ...
    @property
    def arm(self) -> Optional[Arm]: ...
    @property
    def has_truth(self) -> bool: ...
    def __len__(self) -> int: ...

class Reconstruction:
    """A reconstructed recording: the arrays of a reconstruction file (frames on axis 0)."""

    time: F64
    position: F64
    director: F64
    kappa: F64
    nu: F64
    coefficients: F64
    J: F64
    error: F64
    normalized_loss: F64
    latency_s: F64
    iterations: npt.NDArray[np.int64]
    flagged: Bool
    covariance: Optional[F64]
    strain_variance: Optional[F64]
    solver: str
    summary: str
    def save(self, path: PathLike) -> None: ...
    @property
    def arm(self) -> Arm: ...
    def __len__(self) -> int: ...

class FrameResult:
    """One reconstructed frame (``Reconstructor.reconstruct``)."""

    position: F64
    director: F64
    kappa: F64
    nu: F64
    coefficients: F64
    marker_misfit: F64
    fitted: Bool
    covariance: Optional[F64]
    information: Optional[F64]
    strain_variance: Optional[F64]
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
    @property
    def tip(self) -> F64: ...

class Reconstructor:
    """Marker poses → posture and strains, frame after frame (warm-started)."""

    def __init__(
        self,
        source: Union[Model, Basis, Arm, PathLike],
        solver: Optional[Solver] = None,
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
    ) -> None: ...
    def reconstruct(
        self,
        marker_position: ArrayLike,
        marker_director: ArrayLike,
        valid: Optional[ArrayLike] = None,
        *,
        out: Optional[FrameResult] = None,
    ) -> FrameResult:
        """One frame: ``marker_position (M, 3)``, ``marker_director (M, 3, 3)`` (row form),
        ``valid (M,)``."""
    def reconstruct_recording(
        self,
        recording: Union[Recording, PathLike, ArrayLike],
        marker_director: Optional[ArrayLike] = None,
        valid: Optional[ArrayLike] = None,
        *,
        time: Optional[ArrayLike] = None,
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
    def solver(self) -> Solver: ...
    @property
    def parameters(self) -> int: ...
    @property
    def sequential(self) -> bool: ...

class TrainingSet:
    """A training set (``fastrod sample``): ``coefficients (N, P)``, ``features (N, 9·M)``."""

    @staticmethod
    def load(path: PathLike) -> TrainingSet: ...
    def save(self, path: PathLike) -> None: ...
    @property
    def coefficients(self) -> F64: ...
    @property
    def features(self) -> F64: ...
    @property
    def basis(self) -> Basis: ...
    def __len__(self) -> int: ...

def simulate(
    arm: Optional[PathLike] = None,
    *,
    out: Optional[PathLike] = None,
    protocol: Optional[str] = None,
    schedule: Optional[PathLike] = None,
    duration: Optional[float] = None,
    dt: float = 1e-5,
    fps: float = 30.0,
    exact: bool = False,
    progress: Optional[Callable[[int, int], object]] = None,
) -> dict[str, Any]: ...
def reduce(
    dataset: PathLike,
    *,
    out: Optional[PathLike] = None,
    components: Union[int, Sequence[int], None] = None,
    variance: Optional[float] = None,
    every: int = 1,
    arm: Union[Arm, PathLike, None] = None,
) -> Basis: ...
def sample(
    basis: Union[Basis, PathLike],
    *,
    out: Optional[PathLike] = None,
    count: int = 100_000,
    seed: int = 0,
    noise_position: float = 0.02,
    noise_angle: float = 0.02,
    full_covariance: bool = False,
) -> TrainingSet: ...
def train(
    training: Union[TrainingSet, PathLike],
    *,
    out: Optional[PathLike] = None,
    epochs: int = 100,
    batch_size: int = 128,
    learning_rate: float = 1e-3,
    lr_schedule: Literal["constant", "cosine"] = "constant",
    validation: float = 0.2,
    eta: Optional[float] = None,
    seed: int = 0,
    seeds: int = 1,
    hidden: Optional[Sequence[int]] = None,
) -> Model: ...
def markers(
    dataset: PathLike,
    *,
    out: Optional[PathLike] = None,
    arm: Union[Arm, PathLike, None] = None,
    noise_position: float = 0.02,
    noise_angle: float = 0.02,
    seed: int = 0,
) -> Recording: ...
