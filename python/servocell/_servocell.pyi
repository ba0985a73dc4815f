"""Type stubs of servocell's Rust extension (see each function's docstring
at run time for the full text)."""

import os
from typing import Any, Callable, Literal, Mapping, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike
PathLike = Union[str, os.PathLike[str]]
Overrides = Union[Mapping[str, Any], Sequence[str], str, None]
Frame = Literal["world", "effector"]

class ServocellError(RuntimeError):
    """An error of the simulator (rendering, physics, a robot model, an output), with servocell's message."""

class ScenarioError(ValueError):
    """A scenario that cannot be used (unknown key, value out of range, malformed TOML, a URDF that does not load)."""

class TrueErrorDict(TypedDict):
    position_m: float
    rotation_rad: float

class CameraDict(TypedDict, total=False):
    K: FloatArray  # (3, 3)
    world_from_camera: FloatArray  # (4, 4)
    effector_from_camera: FloatArray  # (4, 4), the wrist camera's hand-eye
    distortion: FloatArray  # (5,) zeros: the camera model has no distortion yet
    width: int
    height: int

class ResolutionDict(TypedDict):
    velocities: FloatArray  # (dof,)
    statuses: list[dict[str, Any]]  # [{"status": "no_warning" | "halt_for_singularity" | ..., ...}]
    condition_number: float
    halted: bool

class Observation(TypedDict, total=False):
    t: float
    q: FloatArray
    q_dot: FloatArray
    true_error: TrueErrorDict
    within_tolerance: bool
    converged: bool
    status: str
    detail: str
    delivery: str
    image_error_px: float
    features: Optional[dict[str, np.ndarray]]
    by_camera: Optional[dict[str, dict[str, np.ndarray]]]
    belief: Optional[dict[str, Any]]
    law_twist: Optional[FloatArray]
    law_frame: Optional[Frame]
    resolve: Optional[ResolutionDict]
    images: dict[str, npt.NDArray[np.uint8]]  # name -> read-only (H, W, 4) RGBA view, no copy

class FrameBuffer:
    """A rendered frame kept alive for the numpy arrays viewing it (their ``base``)."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def stride_bytes(self) -> int: ...
    def array(self) -> npt.NDArray[np.uint8]:
        """The frame as a read-only (H, W, 4) uint8 array viewing this buffer."""

class Cell:
    """One scenario's workcell, stepped a camera period at a time.

    ``Cell(scenario=None, overrides=None, seed=None)``: the scenario file (None:
    the built-in default) with overrides (``{"kim.error_angle_deg": 8}`` or
    ``["key=value"]``) and seed; the first frames are captured at t = 0.
    """

    def __init__(self, scenario: Optional[PathLike] = None, overrides: Overrides = None, seed: Optional[int] = None) -> None: ...
    def reset(self, seed: Optional[int] = None, overrides: Overrides = None, images: bool = True) -> Observation:
        """Rebuilds the loop (t = 0) and returns the first observation."""
    def step(
        self,
        joint_velocities: Optional[ArrayLike] = None,
        twist: Optional[ArrayLike] = None,
        frame: Frame = "world",
        images: bool = True,
    ) -> Observation:
        """Commands the arm (joint velocities (dof,) rad/s, or a twist (6,) (v, ω)
        in ``frame``, resolved at the measured joints), runs one camera period of
        physics, captures and perceives; returns the observation."""
    def step_many(
        self,
        n: int,
        joint_velocities: Optional[ArrayLike] = None,
        twist: Optional[ArrayLike] = None,
        frame: Frame = "world",
    ) -> float:
        """Runs ``n`` steps in Rust with the same action; returns the wall time, s."""
    def observation(self, images: bool = True) -> Observation:
        """The observation now."""
    def images(self) -> dict[str, npt.NDArray[np.uint8]]:
        """Camera name -> the latest frame perception got, (H, W, 4) uint8 RGBA, no copy."""
    def cameras(self) -> dict[Literal["true", "believed"], dict[str, CameraDict]]:
        """The TRUE and BELIEVED cameras' K, pose and (zero) distortion."""
    @property
    def scenario(self) -> dict[str, Any]: ...
    @property
    def task(self) -> Literal["stereo", "wrist"]: ...
    @property
    def camera_names(self) -> list[str]: ...
    @property
    def joints(self) -> dict[str, Any]: ...
    @property
    def dof(self) -> int: ...
    @property
    def period(self) -> float: ...
    @property
    def t(self) -> float: ...

Law = Callable[[dict[str, Any], dict[str, Any], float], Union[None, ArrayLike, Tuple[ArrayLike, Frame], Tuple[ArrayLike, Frame, ArrayLike]]]

def run(
    scenario: Optional[PathLike] = None,
    overrides: Overrides = None,
    *,
    out: PathLike,
    law: Optional[Law] = None,
    seed: Optional[int] = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Runs a scenario through the closed loop into ``out`` (frames, log.csv,
    summary.json, plots) with its built-in law or the Python ``law(features,
    belief, t)``; returns summary.json as a dict. ``out`` is locked while the
    run lasts; a folder holding servocell outputs raises FileExistsError
    unless ``overwrite=True``, which removes them first."""

def benchmark(
    suite: str = "quick",
    *,
    out: PathLike,
    law: Optional[Law] = None,
    law_name: Optional[str] = None,
    law_task: str = "wrist",
    laws: Optional[Sequence[str]] = None,
    tasks: Optional[Sequence[str]] = None,
    mode: str = "loop",
    overwrite: bool = False,
) -> dict[str, Any]:
    """Runs a benchmark suite (``"quick"``, ``"default"`` or a suite file)
    into ``out`` (results.csv, results.json, summary.md, index.html, plots),
    the built-in ``laws`` (all when None) and the Python ``law`` (for the
    ``law_task`` tasks: ``"wrist"`` or ``"stereo"``) as rows of one table;
    ``mode`` is ``"loop"`` or ``"kinematic"``. A law that raises, returns
    NaN or is slower than the camera period fails its own runs
    (``law_error``). Returns ``{"runs", "successes", "files", "out"}``."""

def load_scenario(scenario: Optional[PathLike] = None, overrides: Overrides = None, seed: Optional[int] = None) -> dict[str, Any]:
    """Reads and validates a scenario; returns it as a dict."""

def sweep_stereo(
    *,
    points: int = 1000,
    laws: Optional[Sequence[str]] = None,
    types: Optional[Sequence[str]] = None,
    angles_deg: Optional[Sequence[float]] = None,
    seed: int = 1,
    dt: float = 0.02,
    t_max: float = 90.0,
    vmax: Optional[float] = None,
    focal_px: float = 800.0,
    early_exit: bool = True,
) -> dict[str, Any]:
    """Kim's Section V, kinematic: columns per (law, type, angle)."""

def sweep_stereo_offset(
    *,
    points: int = 1000,
    laws: Optional[Sequence[str]] = None,
    offsets_cm: Optional[Sequence[float]] = None,
    directions: int = 8,
    seed: int = 1,
    dt: float = 0.02,
    t_max: float = 90.0,
    vmax: Optional[float] = None,
    focal_px: float = 800.0,
    early_exit: bool = True,
) -> dict[str, Any]:
    """Kim's Section V with errors of the believed camera centres."""

def sweep_stereo_physics(
    *,
    starts: int = 24,
    laws: Optional[Sequence[str]] = None,
    types: Optional[Sequence[str]] = None,
    angles_deg: Optional[Sequence[float]] = None,
    seed: int = 1,
    dt: float = 0.02,
    t_max: float = 90.0,
    vmax: Optional[float] = None,
    scenario: Optional[PathLike] = None,
) -> dict[str, Any]:
    """Kim's Section V sample through the full loop, next to the kinematic outcomes."""

def sweep_hybrid(
    *,
    trials: int = 500,
    levels: Optional[Sequence[float]] = None,
    laws: Optional[Sequence[str]] = None,
    seed: int = 1,
    dt: float = 0.02,
    ibvs_depth: Literal["current", "desired", "mean"] = "current",
    delta_ramp: float = 0.0,
    early_exit: bool = True,
    motion_estimate: Literal["resection", "resection-depths", "two-view"] = "resection",
) -> dict[str, Any]:
    """Malis's Section 4 Monte Carlo: columns per (law, level)."""

def point_interaction_matrix(points: ArrayLike, depths: Union[ArrayLike, float]) -> FloatArray:
    """The (2n, 6) interaction matrix of normalised points (n, 2) at depths (n,)."""

CameraPair = Union[Sequence[Mapping[str, ArrayLike]], Mapping[str, Any]]

def kim_g(cameras: CameraPair, point: ArrayLike) -> FloatArray:
    """Kim's g (eq. 1): θ (4,) of a world point."""

def kim_dg(cameras: CameraPair, point: ArrayLike) -> FloatArray:
    """Kim's Dg (eq. 2): ∂θ/∂r (4, 3)."""

def kim_a(cameras: CameraPair, theta: ArrayLike) -> FloatArray:
    """Kim's A(θ) (eq. 3), (4, 3)."""

def kim_b(cameras: CameraPair, theta: ArrayLike) -> FloatArray:
    """Kim's b(θ) (eq. 3), (4,)."""

def triangulate(cameras: CameraPair, theta: ArrayLike) -> Optional[FloatArray]:
    """Kim's g† (eq. 4): the point (3,) of θ, or None for parallel rays."""

def two_view(current_px: ArrayLike, reference_px: ArrayLike, K: ArrayLike, reference_depths: Optional[ArrayLike] = None) -> dict[str, Any]:
    """The hybrid laws' motion estimate: rotation, θu, e_ω, depth ratios, source.

    With the believed reference depths (n,), the rotation and the depth
    ratios come from the resection the laws use (unbiased under intrinsic
    error); without them, from the two-view estimate."""

def effector_twist(effector_from_camera: ArrayLike, camera_twist: ArrayLike) -> FloatArray:
    """v_e = W⁻¹ v_c: an end-effector twist (6,) from a camera twist."""

def camera_twist(effector_from_camera: ArrayLike, effector_twist: ArrayLike) -> FloatArray:
    """v_c = W v_e: a camera twist (6,) from an end-effector twist."""

def resolve_twist(cell: Cell, twist: ArrayLike, frame: Frame = "world", q: Optional[ArrayLike] = None) -> ResolutionDict:
    """The loop's twist resolution on a cell's arm at ``q`` (default: measured)."""
