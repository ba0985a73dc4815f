"""Type stubs of servocell's Rust extension, ``servocell._servocell``.

Every function and class carries its full documentation here: arguments with
their units and defaults, what it returns and what it raises. The dicts that
cross the boundary are ``TypedDict`` classes (``Observation``,
``StereoFeaturesDict``, ``EyeInHandBeliefDict``, ``CameraDict``, ``RunSummary``,
...). They exist for type checkers only (``@type_check_only``): import them
under ``typing.TYPE_CHECKING`` (``from servocell import Observation`` works
there too); at run time every one of them is a plain ``dict``.

Conventions, everywhere:

- lengths in metres, angles in radians unless the key says ``_deg``, times in
  seconds, image coordinates in pixels; every float array is a new float64
  numpy array (the images alone are views, read-only and uint8);
- a twist is ``(vx, vy, vz, wx, wy, wz)``: linear velocity, m/s, then angular
  velocity, rad/s, of a named point in named axes (see ``frame``);
- a pose ``a_from_b`` is a 4×4 homogeneous matrix that maps coordinates in
  frame b to frame a (``world_from_camera @ [X, Y, Z, 1]`` is a camera-frame
  point in the world);
- the camera frame is x right, y down, z forward along the optical axis; a
  pixel (u, v) has u right, v down, (0, 0) the centre of the top-left pixel,
  ``u = fx X/Z + skew Y/Z + cx``, ``v = fy Y/Z + cy``;
- TRUE values are what the simulator knows and no law sees; BELIEVED values
  carry the scenario's injected calibration errors and are all a law gets.
"""

import os
from typing import (
    Any,
    Callable,
    Literal,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    TypedDict,
    Union,
    final,
    type_check_only,
)

import numpy as np
import numpy.typing as npt
from typing_extensions import NotRequired

__all__ = [
    "ServocellError",
    "ScenarioError",
    "__version__",
    "Cell",
    "FrameBuffer",
    "run",
    "benchmark",
    "load_scenario",
    "sweep_stereo",
    "sweep_stereo_offset",
    "sweep_stereo_physics",
    "sweep_eye_in_hand",
    "point_interaction_matrix",
    "kim_g",
    "kim_dg",
    "kim_a",
    "kim_b",
    "triangulate",
    "two_view",
    "effector_twist",
    "camera_twist",
    "resolve_twist",
]

__version__: str
"""The version of the servocell crate this extension was built from."""

_FloatArray = npt.NDArray[np.float64]
_IntArray = npt.NDArray[np.int64]
_BoolArray = npt.NDArray[np.bool_]
_ImageArray = npt.NDArray[np.uint8]
_ArrayLike = npt.ArrayLike
_PathLike = Union[str, os.PathLike[str]]
# A dict {"dotted.key": value} (values written as TOML), a list of
# "key=value" strings (as `servocell run --set` takes them), one such string,
# or None.
_Overrides = Union[Mapping[str, Any], Sequence[str], str, None]
# "world": world axes, at the task's tool point (the stereo task's gripper
# marker, the eye-in-hand task's end-effector origin); "effector": the
# end-effector's own axes, at its origin.
_TwistFrame = Literal["world", "effector"]
_Task = Literal["stereo", "eye-in-hand"]

class ServocellError(RuntimeError):
    """An error of the simulator (rendering, physics, a robot model, an
    output), with servocell's message. A Rust panic, caught, is one too
    (its message starts "internal error in servocell")."""

class ScenarioError(ValueError):
    """A scenario that cannot be used: an unknown key, a value out of range,
    malformed TOML, a URDF that does not load. The message names the file,
    the key and the value. A missing scenario file is ``FileNotFoundError``
    instead."""

# ---------------------------------------------------------------------------
# The dicts that cross the boundary.
# ---------------------------------------------------------------------------

@type_check_only
class TrueErrorDict(TypedDict):
    """The TRUE error of the task now (the simulator's; no law sees it)."""

    position_m: float
    """Stereo task: distance from the gripper marker to the target, m.
    Eye-in-hand task: distance from the wrist camera to its goal pose, m."""
    rotation_rad: float
    """Eye-in-hand task: angle of the rotation from the camera's goal pose to its
    pose, rad. Always 0.0 for the stereo task."""

@type_check_only
class CameraDict(TypedDict):
    """A camera of ``Cell.cameras()``, TRUE or BELIEVED."""

    K: _FloatArray
    """(3, 3) intrinsics ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``, px."""
    world_from_camera: _FloatArray
    """(4, 4) the camera's pose in the world, m; the wrist camera's is at
    the arm's MEASURED pose when ``cameras()`` was called."""
    distortion: _FloatArray
    """(5,) the lens coefficients in OpenCV's order: k1 k2 p1 p2 k3 for
    ``"plumb_bob"``; k1 k2 k3 k4 then a 0 for ``"equidistant"``. All zeros
    for a pinhole lens."""
    distortion_model: Literal["plumb_bob", "equidistant"]
    """The lens model, as ROS's ``CameraInfo.distortion_model`` names it."""
    width: int
    """Image width, px."""
    height: int
    """Image height, px."""
    effector_from_camera: NotRequired[_FloatArray]
    """(4, 4) the wrist camera's hand-eye, TRUE or BELIEVED (only the camera
    the eye-in-hand task uses has it)."""

@type_check_only
class BeliefCameraDict(TypedDict):
    """A BELIEVED camera of a stereo belief (``StereoBeliefDict``)."""

    K: _FloatArray
    """(3, 3) believed intrinsics, px."""
    world_from_camera: _FloatArray
    """(4, 4) believed pose in the world, m."""
    distortion: _FloatArray
    """(5,) always zeros: the features a law gets are already undistorted
    with the believed lens, so the belief is a pinhole camera."""

@final
@type_check_only
class StereoFeaturesDict(TypedDict):
    """What the stereo task perceived: Kim's θ and θ_d, px, undistorted with
    the BELIEVED lenses. Camera 1 is ``stereo.cameras[0]`` (``stereo_left``),
    camera 2 ``stereo.cameras[1]`` (``stereo_right``)."""

    image: _FloatArray
    """(4,) θ = (u1, v1, u2, v2): the tool marker (``stereo.tool_marker``, the
    red gripper marker) in camera 1 then camera 2, px."""
    target: _FloatArray
    """(4,) θ_d = (u1, v1, u2, v2): the target marker (``stereo.target_marker``,
    green) in camera 1 then camera 2, px."""

@final
@type_check_only
class StereoCameraFeaturesDict(TypedDict):
    """One stereo camera's share of the features (``Observation["by_camera"]``)."""

    gripper: _FloatArray
    """(2,) the tool marker's pixel (u, v) in this camera, px."""
    target: _FloatArray
    """(2,) the target's pixel (u, v) in this camera, px."""

@final
@type_check_only
class StereoBeliefDict(TypedDict):
    """What a stereo law believes: the BELIEVED camera pair."""

    cameras: list[BeliefCameraDict]
    """[camera 1, camera 2]: the believed pair, i.e. the cell's belief with
    ``stereo.error_type`` rotated by ``stereo.error_angle_deg``. Pass this dict (or
    this list) to ``kim_g``, ``kim_a``, ``triangulate``, ..."""
    nominal: list[BeliefCameraDict]
    """[camera 1, camera 2]: the pair as designed, without the injected
    error (the built-in laws normalise their gains on it, so that a gain is
    a design constant)."""

@final
@type_check_only
class PointFeaturesDict(TypedDict):
    """What the eye-in-hand task perceived: the object's markers measured this
    cycle, in corresponding order (row i of each array is marker ids[i])."""

    ids: _IntArray
    """(n,) the marker id of each row: its index in the object model, 0 to
    ``object.markers - 1``. The reference marker (``eye_in_hand.reference_point``)
    comes first when it was measured, then the others in id order; a marker
    not found this cycle is absent."""
    current_px: _FloatArray
    """(n, 2) p: each marker's pixel (u, v) now, px, undistorted with the
    BELIEVED lens and intrinsics."""
    reference_px: _FloatArray
    """(n, 2) p*: the same markers in the reference image (rendered with the
    arm at the goal: teaching by showing), px, undistorted likewise."""

@final
@type_check_only
class EyeInHandBeliefDict(TypedDict):
    """What an eye-in-hand law believes: the BELIEVED wrist camera."""

    K: _FloatArray
    """(3, 3) the believed intrinsics Â (with ``eye_in_hand.fx_error``,
    ``eye_in_hand.fy_error``, ``eye_in_hand.principal_point_shift_px``), px."""
    effector_from_camera: _FloatArray
    """(4, 4) the believed hand-eye (with ``eye_in_hand.hand_eye_rotation_*`` and
    ``eye_in_hand.hand_eye_translation_m``), m."""
    distortion: _FloatArray
    """(5,) always zeros: the features are already undistorted."""
    reference_depths_m: _FloatArray
    """(object.markers,) Ẑ*: the believed depth of EVERY object marker in the
    reference view, m (with ``eye_in_hand.depth_error``), INDEXED BY MARKER ID, not
    by feature row: the depths of this cycle's rows are
    ``reference_depths_m[features["ids"]]``."""

_Features = Union[StereoFeaturesDict, PointFeaturesDict]
_Belief = Union[StereoBeliefDict, EyeInHandBeliefDict]

@type_check_only
class ResolveStatusDict(TypedDict):
    """One status of a twist resolution (MoveIt Servo's statuses)."""

    status: Literal[
        "no_warning",
        "decelerate_for_approaching_singularity",
        "halt_for_singularity",
        "halt_for_joint_limit",
        "scaled_for_velocity_limit",
    ]
    joint: NotRequired[int]
    """``halt_for_joint_limit``, ``scaled_for_velocity_limit``: the joint's
    configuration index."""
    scale: NotRequired[float]
    """``decelerate_for_approaching_singularity``,
    ``scaled_for_velocity_limit``: the scale applied to the command."""
    condition_number: NotRequired[float]
    """``decelerate_for_approaching_singularity``, ``halt_for_singularity``:
    the Jacobian's condition number."""

@type_check_only
class ResolutionDict(TypedDict):
    """A twist resolved into joint velocities (``robot::resolve::resolve_twist``)."""

    velocities: _FloatArray
    """(dof,) the joint velocities, rad/s (m/s for a prismatic joint)."""
    statuses: list[ResolveStatusDict]
    """What the resolution did, ``[{"status": "no_warning"}]`` when nothing."""
    condition_number: float
    """The Jacobian's condition number at the joints resolved at."""
    halted: bool
    """Whether a status halted the arm (the velocities are zero)."""

@type_check_only
class Observation(TypedDict):
    """``Cell.observation()``, ``Cell.step()`` and ``Cell.reset()``: one camera
    cycle, as the loop saw it."""

    t: float
    """Simulated time, s (0.0 after a reset)."""
    q: _FloatArray
    """(dof,) measured joint positions, rad (m for a prismatic joint)."""
    q_dot: _FloatArray
    """(dof,) measured joint velocities, rad/s (m/s)."""
    true_error: TrueErrorDict
    """The TRUE error (no law sees it)."""
    within_tolerance: bool
    """The TRUE error is within ``task.tolerance_m`` (and, for the wrist
    task, ``task.tolerance_deg``) now."""
    converged: bool
    """Within tolerance for ``task.settle_s`` (at once when it is 0)."""
    status: str
    """This cycle's status: ``"servoing"``, ``"waiting_for_target"``,
    ``"no_measurement"``, ``"law_halted"``, or the delivery's
    ``"frame_dropped"`` / ``"delaying"`` when no frames arrived."""
    detail: str
    """Why, when the status needs it (what was not measured, how each camera
    saw the target while waiting for it, why the law halted, what the law
    did: ``"rotation frozen (|e_nu| > delta)"``); else ''."""
    delivery: Literal["delivered", "frame_dropped", "delaying"]
    """What the scenario's faults did with this capture."""
    image_error_px: float
    """The task's image error, px: stereo ‖θ_d − θ‖, wrist the RMS distance
    between current and reference pixels; NaN when nothing was measured."""
    features: Optional[_Features]
    """What the task perceived this cycle, exactly as a Python law gets it
    (``StereoFeaturesDict`` or ``PointFeaturesDict``); None when it measured
    too little or no frames arrived (``status`` and ``detail`` say why)."""
    by_camera: Optional[dict[str, Union[StereoCameraFeaturesDict, PointFeaturesDict]]]
    """The features per camera name; None when ``features`` is."""
    belief: Optional[_Belief]
    """What the law believes, exactly as a Python law gets it
    (``StereoBeliefDict`` or ``EyeInHandBeliefDict``), kept from the last cycle
    the law ran; None before it first ran."""
    law_twist: Optional[_FloatArray]
    """(6,) the scenario's built-in law's twist on this cycle's features,
    in ``law_frame`` (it is reported, never applied: only your action moves
    the arm); None when the law did not run or halted."""
    law_frame: Optional[_TwistFrame]
    """The frame of ``law_twist`` (stereo laws ``"world"``, eye-in-hand laws
    ``"effector"``); None with it."""
    resolve: Optional[ResolutionDict]
    """The resolution of the last step's twist action; None after a
    joint-velocity action, a step with no action, or a reset."""
    images: NotRequired[dict[str, _ImageArray]]
    """Camera name → the frame perception got, a read-only (H, W, 4) uint8
    RGBA array viewing the rendered frame (no copy; its ``base`` is a
    ``FrameBuffer``), for the cameras the cell renders whole (``Cell``'s
    ``render``). ABSENT (not None) when called with ``images=False``."""

@type_check_only
class JointsDict(TypedDict):
    """``Cell.joints``: the arm's movable joints, in configuration order."""

    names: list[str]
    """The URDF joint names."""
    lower: _FloatArray
    """(dof,) lower position limits, rad (m); -inf when the URDF has none."""
    upper: _FloatArray
    """(dof,) upper position limits, rad (m); inf when the URDF has none."""
    velocity: _FloatArray
    """(dof,) velocity limits, rad/s (m/s)."""
    effort: _FloatArray
    """(dof,) effort limits, N·m (N)."""

@type_check_only
class LatencyDict(TypedDict):
    """A stage's wall-clock latency over a run (nearest-rank statistics)."""

    median: float
    """ms."""
    p99: float
    """ms."""
    max: float
    """ms."""
    samples: int
    """How many times the stage ran."""

@type_check_only
class RunSummary(TypedDict):
    """``summary.json`` of a run, as ``run()`` returns it."""

    name: str
    """The scenario's name."""
    task: _Task
    law: str
    """The law's name: the built-in one (``"local-newton"``, ``"malis-transpose"``,
    ...) or ``"python:"`` and a Python law's ``__name__``."""
    mode: Literal["lockstep", "realtime"]
    features: Literal["detected", "projected"]
    """Where the features came from (``runtime.features``): detected in the
    rendered images, or projected from the TRUE geometry."""
    seed: int
    converged: bool
    """The TRUE error ended within tolerance and had stayed there for
    ``task.settle_s``."""
    final_error_m: float
    """The TRUE position error at the end, m."""
    final_rotation_error_deg: Optional[float]
    """The TRUE rotation error at the end, DEGREES; None for the stereo task."""
    time_to_converge_s: Optional[float]
    """From when the error stayed within tolerance, s; None unless converged."""
    stop_reason: Literal["duration", "converged", "features_lost", "interrupted", "law_error"]
    stop_detail: str
    """What was missing when the features were lost, what the law did wrong
    (``law_error``: it raised, returned a twist that is not finite, or ran
    over ``runtime.law_budget_s`` 3 calls in a row); else ''."""
    interrupted: bool
    """Ctrl-C or an exception of the Python law stopped the run."""
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    """sim_time_s / wall_time_s."""
    deadline_misses: int
    deadline_misses_by_stage: dict[str, int]
    """``{"physics", "camera", "control", "law"}`` → missed deadlines (``law``:
    cycles whose law alone ran over its budget)."""
    frames_captured: int
    frames_dropped: int
    frames_saved: int
    """Frame sets written as PNG (``runtime.frame_stride``; 0 disables)."""
    frames_animated: int
    """Frames of ``animation.gif`` (0: none written)."""
    cycles: dict[str, int]
    """Camera cycles by status (``{"servoing": 140}``, ``"law_halted"``, ...)."""
    latency_ms: dict[str, LatencyDict]
    """Per stage: ``detection``, ``law``, ``resolution``, ``render``,
    ``readback``, ``physics``, ``perception_to_command`` (and its
    ``_acquisition`` / ``_steady`` parts), ``render_whole``; with a Python
    law also ``python_law`` (the Python call's own wall time: GIL,
    conversions and the call, inside ``law``)."""
    machine: str
    adapter: str
    """The graphics adapter that rendered (e.g. llvmpipe)."""
    robot_warnings: list[dict[str, Any]]
    inertia_repairs: list[dict[str, Any]]
    saturated_rows: list[int]
    """Per joint, the rows of log.csv at which its actuator saturated."""
    scenario: dict[str, Any]
    """The scenario exactly as run (every key filled in)."""

@type_check_only
class BenchmarkResult(TypedDict):
    """What ``benchmark()`` returns."""

    runs: int
    """Runs done (tasks × perturbations × laws)."""
    successes: int
    """Runs that succeeded."""
    files: list[str]
    """The files written into ``out``, relative to it."""
    out: os.PathLike[str]
    """The report's folder (a ``pathlib.Path``)."""

@type_check_only
class StereoSweepResult(TypedDict):
    """``sweep_stereo()``: one entry per (law, type, angle), law slowest."""

    law: list[str]
    type: list[str]
    """The miscalibration type, ``"AXIS1/AXIS2"`` (e.g. ``"-y/+y"``)."""
    angle_deg: _FloatArray
    """The rotation of both believed cameras, deg."""
    converged: _IntArray
    """Trajectories that converged."""
    left_view: _IntArray
    """Trajectories that left a TRUE camera's view."""
    halted: _IntArray
    """Trajectories on which the law halted (no finite command)."""
    diverged: _IntArray
    """Trajectories that ran away beyond the divergence radius."""
    total: _IntArray
    """Trajectories run (``points``)."""
    percent: _FloatArray
    """100 · converged / total."""
    stable_continuous: _BoolArray
    """The continuous loop ṙ = u is exponentially stable at the target."""
    stable_integrated: _BoolArray
    """One RK4 step of the law at ``dt`` is a contraction at the target: the
    loop as integrated is stable there."""
    wall_time_s: float
    """Wall-clock time of the sweep, s."""
    skipped: int
    """Cases not run (Ctrl-C stopped the sweep after the cases under way)."""
    interrupted: bool
    """skipped > 0."""

@type_check_only
class StereoOffsetSweepResult(TypedDict):
    """``sweep_stereo_offset()``: one entry per (law, offset)."""

    law: list[str]
    offset_cm: _FloatArray
    """The error of the believed camera centres, cm."""
    converged: _IntArray
    total: _IntArray
    """Trajectories run (``points`` × ``directions``)."""
    percent: _FloatArray
    wall_time_s: float
    """Wall-clock time of the sweep, s."""
    skipped: int
    """Cases not run (Ctrl-C stopped the sweep after the cases under way)."""
    interrupted: bool
    """skipped > 0."""

@type_check_only
class StereoPhysicsSweepResult(TypedDict):
    """``sweep_stereo_physics()``: one entry per run through the full loop."""

    law: list[str]
    type: list[str]
    angle_deg: _FloatArray
    start: _IntArray
    """The start's index."""
    start_offset_m: _FloatArray
    """(n, 3) the start (the gripper marker) relative to the target, world frame, m."""
    kinematic: list[Literal["converged", "left_view", "halted", "diverged", "not_converged"]]
    """The kinematic outcome from the same start."""
    kinematic_time_s: _FloatArray
    """When the kinematic outcome happened, s (NaN for not_converged)."""
    converged: _BoolArray
    """The full loop converged."""
    final_error_m: _FloatArray
    """The full loop's final TRUE error, m."""
    time_to_converge_s: _FloatArray
    """s; NaN when it did not converge."""
    stop_reason: list[str]
    summaries: list[RunSummary]
    """Each run's summary.json."""
    wall_time_s: float
    """Wall-clock time of the sweep, s."""
    skipped: int
    """Cases not run (Ctrl-C stopped the sweep after the cases under way)."""
    interrupted: bool
    """skipped > 0."""

@type_check_only
class EyeInHandSweepResult(TypedDict):
    """``sweep_eye_in_hand()``: one entry per (law, level), law slowest."""

    law: list[str]
    level: _FloatArray
    """The calibration error level in [0, 1]."""
    success: _IntArray
    total: _IntArray
    """Trials run."""
    percent: _FloatArray
    """100 · success / total."""
    in_front: _IntArray
    """Runs with every point in front of the camera throughout."""
    in_image: _IntArray
    """Runs with every point inside the image throughout."""
    failures: _IntArray
    failures_condition_held: _IntArray
    """Failed runs whose calibration satisfies the stability condition."""
    condition_held: _IntArray
    """Runs whose calibration satisfies the stability condition."""
    behind: _IntArray
    """Failures with a point behind the camera."""
    halted: _IntArray
    diverged: _IntArray
    away: _IntArray
    """Failures still away from the goal at the end."""
    wall_time_s: float
    """Wall-clock time of the sweep, s."""
    skipped: int
    """Cases not run (Ctrl-C stopped the sweep after the cases under way)."""
    interrupted: bool
    """skipped > 0."""

@type_check_only
class TwoViewDict(TypedDict):
    """``two_view()``: the hybrid laws' motion estimate."""

    rotation: _FloatArray
    """(3, 3) R̂, camera_from_reference."""
    theta_u: _FloatArray
    """(3,) θu of R̂, rad."""
    e_omega: _FloatArray
    """(3,) θu of R̂ᵀ (Malis's rotation error e_ω), rad."""
    depth_ratios: _FloatArray
    """(n,) Z/Z*, current over reference depth of each point."""
    current_normalised: _FloatArray
    """(n, 3) K⁻¹p of the current pixels."""
    reference_normalised: _FloatArray
    """(n, 3) K⁻¹p* of the reference pixels."""
    source: Literal["virtual_plane", "rotation_only", "resection"]
    estimate: Literal["resection", "two-view"]

# What a Python law returns: a bare twist (6,) in the task's natural frame,
# (twist, frame), (twist, frame, task_error), or None to issue no command.
_LawReturn = Union[
    None,
    _ArrayLike,
    Tuple[_ArrayLike, _TwistFrame],
    Tuple[_ArrayLike, _TwistFrame, _ArrayLike],
]

# A Python servo law: law(features, belief, t), called once per camera cycle
# that measured what the task needs (see run()'s docstring for every key):
# features a StereoFeaturesDict or PointFeaturesDict, belief a
# StereoBeliefDict or EyeInHandBeliefDict, t the simulated time, s.
_Law = Callable[[Any, Any, float], _LawReturn]

# ---------------------------------------------------------------------------
# Classes.
# ---------------------------------------------------------------------------

@final
class CellState:
    """A cell's state, from ``Cell.save()``, for ``Cell.restore()``: opaque."""

    @property
    def t(self) -> float:
        """The simulated time it was saved at, s."""

@final
class FrameBuffer:
    """A rendered frame kept alive for the numpy arrays viewing it: the
    ``base`` of every image array. Not constructible from Python."""

    @property
    def width(self) -> int:
        """Width, px."""
    @property
    def height(self) -> int:
        """Height, px."""
    @property
    def stride_bytes(self) -> int:
        """Bytes from one row to the next: 4 · width rounded up to 256 (so a
        640 px row is 2560 bytes, unpadded; a 100 px row 512 bytes, padded)."""
    def array(self) -> _ImageArray:
        """The frame as a read-only (H, W, 4) uint8 RGBA array viewing this
        buffer, strides (stride_bytes, 4, 1): no copy, and not C-contiguous
        when rows are padded."""

@final
class Cell:
    """One scenario's workcell, stepped a camera period at a time.

    ``Cell(scenario=None, overrides=None, seed=None, render=None)`` loads the
    scenario, applies ``overrides`` and ``seed``, and builds the loop: the Rapier arm
    at its start, the cameras, the task's perception and believed cameras.
    The first frames are captured and perceived at t = 0, so
    ``observation()`` has them at once.

    Args:
        scenario: a scenario TOML file, or the name of a shipped one
            (``"default"``, ``"stereo"``, ``"wrist"``, ``"two-pairs"``,
            ``"iiwa-stereo"``, ``"panda-wrist"``, ``"benchmark/NAME"``; a file
            of that name in the current folder wins), or None for the
            built-in default (the stereo task of assets/default.toml).
        overrides: ``{"stereo.error_angle_deg": 8}`` (values: bool, int, float,
            str, list, tuple, numpy array or scalar, dict; written as TOML) or
            ``["stereo.error_angle_deg=8", ...]`` (as ``servocell run --set``),
            or one ``"key=value"`` string.
        seed: the scenario's seed (an int ≥ 0: the object's markers, the
            faults), applied after the overrides.
        render: the cameras rendered whole on every capture, the ones
            ``images`` shows (None: every camera). The task's own cameras are
            rendered too, but only where it looks (as ``runtime.readout``
            says, as ``servocell run`` reads them: the features, the law and
            the arm are the same bit for bit), so ``render=[]`` is the
            cheapest cell for feature observations.

    Raises:
        ValueError: a camera in ``render`` that the scenario does not have.
        ScenarioError: an unknown key or a bad value (servocell's message).
        FileNotFoundError: a scenario file that does not exist.
        TypeError: overrides of another type; a value with no TOML form.
        ServocellError: the renderer or the physics could not start.

    ``step(...)`` commands the arm, runs the physics at its own rate
    (``runtime.physics_hz``) for one camera period (``1 / runtime.camera_hz``),
    captures the cameras, passes the frames through the scenario's faults
    and the task's perception, and returns the observation. The scenario's
    built-in law also runs on what was perceived (its twist is reported as
    ``law_twist``), but only your action moves the arm.
    """

    def __new__(
        cls,
        scenario: Optional[_PathLike] = None,
        overrides: _Overrides = None,
        seed: Optional[int] = None,
        render: Optional[Sequence[str]] = None,
    ) -> "Cell": ...
    def reset(
        self,
        seed: Optional[int] = None,
        overrides: _Overrides = None,
        images: bool = True,
    ) -> Observation:
        """Rebuilds the loop from the scenario (the arm back at its start,
        t = 0) and returns the first observation.

        Args:
            seed: replaces the scenario's seed from now on (every later reset
                keeps it); None keeps the current one.
            overrides: added to the cell's overrides FOR GOOD: later resets
                keep them too (a later override of the same key wins).
            images: include ``"images"`` in the observation.

        Raises:
            ScenarioError, FileNotFoundError, TypeError: as ``Cell(...)``. A
                scenario that does not load leaves the cell as it was (and
                adds none of the overrides); one that loads but cannot be
                built leaves the cell unbuilt (its other methods raise
                ServocellError), with the overrides already added.
        """
    def step(
        self,
        joint_velocities: Optional[_ArrayLike] = None,
        twist: Optional[_ArrayLike] = None,
        frame: _TwistFrame = "world",
        images: bool = True,
    ) -> Observation:
        """Commands the arm and advances one camera period (``period`` s:
        33 or 34 physics steps at 1 kHz for 30 Hz); returns the observation
        (see ``observation()``).

        Give at most one action; with neither, the joints are commanded to
        rest (zero velocity).

        Args:
            joint_velocities: (dof,) joint velocities, rad/s (m/s for a
                prismatic joint), in ``joints["names"]`` order, all finite.
            twist: (6,) (vx, vy, vz, wx, wy, wz), m/s and rad/s, all finite,
                in ``frame``. It is resolved into joint velocities at the
                MEASURED joints by the loop's resolution
                (``robot::resolve::resolve_twist``: damped least squares with
                singularity, joint-limit and velocity-limit handling); its
                statuses are ``observation["resolve"]``.
            frame: the twist's frame: ``"world"`` is world axes at the task's
                tool point (the gripper marker for the stereo task, the
                end-effector origin for the eye-in-hand task); ``"effector"`` the
                end-effector's own axes at its origin. The default is
                ``"world"`` for both tasks, whereas eye-in-hand laws answer
                in ``"effector"``: pass ``frame=obs["law_frame"]`` with
                ``obs["law_twist"]``.
            images: include ``"images"`` in the observation (False saves the
                arrays' construction; what is rendered is ``render``'s).

        Raises:
            ValueError: both actions given; a wrong length; a value not
                finite; an unknown frame.
            ServocellError: the resolution failed, or the cell is not built
                (an earlier reset failed).
        """
    def set_state(
        self,
        q: _ArrayLike,
        q_dot: Optional[_ArrayLike] = None,
        t: Optional[float] = None,
        images: bool = True,
    ) -> Observation:
        """Puts the arm at joint positions ``q`` (dof,) moving at ``q_dot``
        (dof,; default at rest) at simulated time ``t`` (s; default the
        cell's time now), then captures and perceives there, and returns
        the observation. The physics is rebuilt at ``q`` (the motors hold
        it, with no command); the task (its tracking, its law, the believed
        cameras), the faults and the scenario carry on, the task perceiving
        this one cycle more, and the settle timer starts again. The next
        ``step`` ends one camera period after ``t``.

        Raises:
            ValueError: a wrong length, a value that is not finite, a joint
                outside its limits, a time below 0 or past 3600 s (the
                longest run).
        """
    def save(self) -> CellState:
        """A copy of everything that changes as the cell steps: the physics
        world (the arm, its contacts, the time), the task's tracking, belief
        and law state, the faults' draws and delayed frames, the sensors'
        frame count, and the last observation with its images. ``restore``
        puts it back, and the steps after are those after the save, to the
        bit (MuJoCo's ``mj_getState`` with everything around the physics).
        A save copies the physics world and shares the last images (they
        are not copied): about 9-14 us, and a restore 14-25 us, on the
        project's 2-core machine (benches/cell_state.py); with ``faults.delay_frames`` the delayed
        frame sets are copied too.
        """
    def restore(self, state: CellState, images: bool = True) -> Observation:
        """Puts the cell back as it was when ``state`` was saved, from this
        cell or from another built from the same scenario and overrides
        with the same ``render`` (a copy of a cell: build one, restore the
        other's state), and returns the observation it had then. The state
        is kept: restore it as often as asked.

        Raises:
            ValueError: a state of a cell of another scenario (only the
                calibration errors may differ: they are the state's), or of
                one that renders other cameras whole (nothing changes).
        """
    def set_calibration_errors(self, overrides: _Overrides) -> None:
        """Changes the task's calibration errors now, without a rebuild:
        ``overrides`` of ``stereo.error_type`` and ``stereo.error_angle_deg``
        (the stereo task) or the ``eye_in_hand`` intrinsic, hand-eye and
        depth errors (the eye-in-hand task). The arm, the time, the tracking
        and the law's state carry on; until the next ``reset``.

        Raises:
            ValueError: a key that is not one of this task's calibration
                errors, or a bad value (nothing changes).
        """
    @property
    def scene_objects(self) -> List[str]:
        """What each instance of the rendered scene is, the labels of
        ``render(segmentation=True)``: ``link NAME`` for each visual of an
        arm link, ``marker NAME``, ``floor``, ``table``, ``plane NAME``, ``object point I``,
        ``tag FAMILY:ID``, ``tag post FAMILY:ID`` and ``card`` (the
        occluding card of the faults; ``render`` shows the scene without
        faults, so there it is parked under the floor)."""
        ...
    def render(
        self,
        camera: Optional[str] = None,
        *,
        world_from_camera: Optional[_ArrayLike] = None,
        K: Optional[_ArrayLike] = None,
        size: Optional[Tuple[int, int]] = None,
        lens: bool = True,
        depth: bool = True,
        segmentation: bool = False,
    ) -> "dict[str, npt.NDArray[Any]]":
        """The scene as it is now, seen by any camera: ``{"rgba": (H, W, 4)
        uint8, "depth": (H, W) float32}``, the depth metric along the
        optical axis (camera-frame Z, m; 0 where nothing is drawn), the
        TRUE scene with no sensor and no fault. ``camera`` names a cell
        camera (None: the first), whose TRUE pose, intrinsics, size and lens
        are the defaults; ``world_from_camera`` (4, 4; x right, y down, z
        forward), ``K`` (3, 3) and ``size`` (width, height) replace them,
        and ``lens=False`` drops the lens (a pinhole view). ``depth=False``
        skips the depth pass. ``segmentation=True`` adds
        ``"segmentation"``: (H, W) int32, the index into ``scene_objects``
        of what each pixel sees, -1 where nothing is drawn (PyBullet's
        convention), on exactly the pixels that have a depth. The cell is
        not changed.

        Raises:
            ValueError: an unknown camera, a matrix of the wrong shape, a
                pose that is not a rotation or whose last row is not
                [0, 0, 0, 1], a ``K`` not of the form [[fx, skew, cx],
                [0, fy, cy], [0, 0, 1]], a size outside 1-8192, depth or
                segmentation asked of a view with a lens.
            TypeError: ``camera`` neither a name nor None.
        """
    def step_many(
        self,
        n: int,
        joint_velocities: Optional[_ArrayLike] = None,
        twist: Optional[_ArrayLike] = None,
        frame: _TwistFrame = "world",
    ) -> float:
        """Runs ``n`` steps in Rust with the same action (a twist is
        re-resolved at every step's measured joints), without building
        observations; returns their wall time, s. For benchmarks (the cost
        of a Python ``step`` against the same step in Rust) and open-loop
        moves. The arguments are ``step``'s; ``observation()`` afterwards
        is the last step's.
        """
    def observation(self, images: bool = True) -> Observation:
        """The observation now (the last step's, or the reset's): a dict with

        - ``t`` (s), ``q``, ``q_dot`` (dof,) measured joint positions and
          velocities;
        - ``true_error``: ``{"position_m", "rotation_rad"}`` (the simulator's
          TRUE error, which no law sees; rotation 0 for the stereo task),
          ``within_tolerance``, ``converged`` (within tolerance for
          ``task.settle_s``, or now when it is 0);
        - ``features``: what the task perceived this cycle, exactly as a
          Python law gets it (stereo: ``image`` θ, ``target`` θ_d; wrist:
          ``ids``, ``current_px``, ``reference_px``), or None when it measured
          too little (``status``, ``detail`` say why); ``by_camera``: the same
          per camera;
        - ``belief``: what the law believes (as a Python law gets it), once
          known;
        - ``status``, ``detail``, ``delivery`` (``delivered``,
          ``frame_dropped``, ``delaying``), ``image_error_px``;
        - ``law_twist``: the built-in law's twist (6,) and ``law_frame``, or
          None;
        - ``resolve``: the last twist action's resolution (``velocities``,
          ``statuses``, ``condition_number``, ``halted``), or None;
        - ``images`` (only when ``images=True``; the key is ABSENT
          otherwise): for each camera the cell renders whole (``render``;
          every camera by default), its name → read-only (H, W, 4) uint8 RGBA array
          viewing the rendered frame without a copy (a strided view when
          rows are padded: 640 px rows are not).

        Every array but the images is a new copy. See ``Observation`` for
        each key's type and unit.
        """
    def images(self) -> dict[str, _ImageArray]:
        """Camera name → the latest frame perception got (a dropped or
        delayed capture leaves the previous one), as a read-only (H, W, 4)
        uint8 RGBA array viewing it (no copy)."""
    def cameras(self) -> dict[Literal["true", "believed"], dict[str, CameraDict]]:
        """The cameras' parameters, TRUE and BELIEVED:
        ``{"true": {name: cam}, "believed": {name: cam}}`` for every camera
        of the cell, each cam a ``CameraDict``: ``K`` (3, 3),
        ``world_from_camera`` (4, 4), ``distortion`` (5,) in OpenCV's order
        (k1 k2 p1 p2 k3 for ``plumb_bob``; k1..k4 padded to 5 for
        ``equidistant``), ``distortion_model``, ``width``, ``height``; the
        eye-in-hand task's camera also has ``effector_from_camera`` (the hand-eye,
        true or believed), and its ``world_from_camera`` is at the arm's
        measured pose now. The believed stereo pair is rotated by
        ``stereo.error_type`` and ``stereo.error_angle_deg`` (as the law's belief);
        the believed wrist camera carries the ``malis`` intrinsic and
        hand-eye errors.
        """
    @property
    def scenario(self) -> dict[str, Any]:
        """The scenario exactly as built (seed and overrides applied, every
        key filled in), as a dict (``scenario["task"]["duration_s"]``, ...)."""
    @property
    def task(self) -> _Task:
        """``"stereo"`` or ``"wrist"`` (``task.kind``)."""
    @property
    def camera_names(self) -> list[str]:
        """The camera names, in frame order (the keys of ``images()``)."""
    @property
    def joints(self) -> JointsDict:
        """The arm's movable joints: ``{"names", "lower", "upper",
        "velocity", "effort"}`` in configuration order (rad, rad/s, N·m; m,
        m/s, N for a prismatic joint)."""
    @property
    def dof(self) -> int:
        """Number of movable joints."""
    @property
    def period(self) -> float:
        """The camera period, s: one ``step`` (``1 / runtime.camera_hz``)."""
    @property
    def t(self) -> float:
        """Simulated time now, s."""

# ---------------------------------------------------------------------------
# Whole runs, the benchmark, scenarios.
# ---------------------------------------------------------------------------

def run(
    scenario: Optional[_PathLike] = None,
    overrides: _Overrides = None,
    *,
    out: _PathLike,
    law: Optional[_Law] = None,
    seed: Optional[int] = None,
    overwrite: bool = False,
) -> RunSummary:
    """Runs a scenario through the closed loop and writes the usual folder
    (``out/frames/<camera>/NNNNNN.png``, ``log.csv``, ``features.csv``,
    ``summary.json``, the plots, ``animation.gif``), exactly as
    ``servocell run SCENARIO --set ... --out OUT`` does (the same
    ``log.csv``, byte for byte).

    Args:
        scenario: a TOML file or a shipped scenario's name (as ``Cell``);
            None: the built-in default.
        overrides: ``{"stereo.error_angle_deg": 8}`` or ``["key=value", ...]``
            (``{"runtime.frame_stride": 0}`` saves no PNG frames).
        out: the output folder (keyword only). It is owned as the CLI owns
            its ``--out``: locked while the run lasts; a folder that already
            holds servocell outputs raises FileExistsError unless
            ``overwrite=True``.
        law: None runs the scenario's built-in law (``stereo.law`` or
            ``eye_in_hand.law``). Otherwise a callable ``law(features, belief, t)``
            called once per camera cycle that measured what the task needs,
            inside the Rust loop (through ``servo::ServoLaw``):

            - stereo task: features ``{"image": θ (4,), "target": θ_d (4,)}``
              (u1, v1, u2, v2 px, camera 1 = ``stereo.cameras[0]`` first:
              ``StereoFeaturesDict``); belief ``{"cameras": [c1, c2],
              "nominal": [c1, c2]}``, each ``{"K" (3, 3), "world_from_camera"
              (4, 4), "distortion" (5,) zeros}``, the BELIEVED pair and the
              pair as designed (``StereoBeliefDict``);
            - eye-in-hand task: features ``{"ids" (n,) int, "current_px" (n, 2),
              "reference_px" (n, 2)}`` px (``PointFeaturesDict``); belief
              ``{"K" (3, 3), "effector_from_camera" (4, 4), "distortion" (5,)
              zeros, "reference_depths_m" (object.markers,)}``: the believed
              intrinsics, hand-eye and Ẑ* of every marker, m, INDEXED BY
              MARKER ID (``reference_depths_m[features["ids"]]``;
              ``EyeInHandBeliefDict``);
            - t: simulated time, s.

            It returns the twist (vx, vy, vz, wx, wy, wz), m/s and rad/s, as
            6 finite numbers in the task's natural frame (stereo
            ``"world"``, wrist ``"effector"``); or a TUPLE ``(twist,
            frame)`` (a list is refused); or a tuple ``(twist, frame,
            task_error)``, ``task_error`` the law's own task function e in
            its own units, an array of numbers: it is type-checked and
            recorded nowhere (neither log.csv nor summary.json has it); or
            None: no command this cycle (logged ``law_halted``; the loop
            holds the last command for at most ``runtime.command_timeout_s``,
            then rests the joints, and stops the run as ``features_lost``
            after ``runtime.lost_timeout_s`` without a command).
        seed: overrides the scenario's seed.
        overwrite: remove the earlier run's outputs from ``out`` first (a
            shorter run into a used folder would otherwise leave the longer
            run's frames beside its own).

    Returns:
        summary.json as a dict (``RunSummary``). With a Python law,
        ``latency_ms["python_law"]`` is the Python call's own latency (GIL,
        conversions, the call), inside the ``law`` stage.

    Raises:
        ScenarioError, FileNotFoundError: a bad scenario.
        FileExistsError: ``out`` holds another run's outputs.
        OSError: ``out`` cannot be written or is locked by another run.
        TypeError: ``law`` is not callable; it returned what is not a twist.
        ValueError: its twist is not 6 finite numbers, or its frame unknown.
        Exception: whatever the law raised: the run stops at the end of that
            cycle, the folder is still written (``"interrupted": true``), and
            the exception is re-raised.
        KeyboardInterrupt: Ctrl-C, the same way.
    """

def benchmark(
    suite: str = "quick",
    *,
    out: _PathLike,
    law: Optional[_Law] = None,
    law_name: Optional[str] = None,
    law_task: _Task = "eye-in-hand",
    laws: Optional[Sequence[str]] = None,
    tasks: Optional[Sequence[str]] = None,
    mode: Literal["loop", "kinematic"] = "loop",
    overwrite: bool = False,
) -> BenchmarkResult:
    """Runs a benchmark suite and writes its report into ``out``
    (results.csv, results.json, summary.md, index.html, the plots, the
    journal), as ``servocell benchmark --suite SUITE --out OUT`` does.

    Args:
        suite: a shipped suite (``"quick"``, ``"default"``, ``"full"``) or a
            suite file.
        out: the report's folder (keyword only; owned as ``run``'s).
        law: a Python law ``law(features, belief, t)``, as ``run(...,
            law=...)`` takes it, added as a row of the same tables as the
            built-in laws. An exception it raises, a NaN twist or a call
            slower than the camera period fails the run it happened in
            (``law_error`` in its row), and the benchmark goes on.
        law_name: the law's row name (default ``"python:"`` and its
            ``__name__``).
        law_task: the tasks the Python law runs on: ``"eye-in-hand"`` (the
            eye-in-hand tasks) or ``"stereo"``.
        laws: the built-in laws to run, by name (``malis-transpose``,
            ``malis-decoupled``, ``malis-transpose-planned``, ``ibvs``, ``pbvs``,
            ``ibvs-current``, ``global-newton``, ``global-gradient``,
            ``local-newton``, ``local-gradient``); None: every one whose task
            kind the suite has; ``[]``: none.
        tasks: keep only the suite's tasks of these names.
        mode: ``"loop"`` (the full loop: Rapier, rendering, detection) or
            ``"kinematic"`` (projected features, an ideal plant).
        overwrite: replace an earlier report in ``out``.

    Returns:
        ``{"runs", "successes", "files", "out"}`` (``BenchmarkResult``).

    Raises:
        ValueError: an unknown suite, task, law or mode; a bad suite file.
        TypeError: ``law`` is not callable.
        FileExistsError, OSError: as ``run``.
        KeyboardInterrupt: Ctrl-C (it stops between runs).
    """

def load_scenario(
    scenario: Optional[_PathLike] = None,
    overrides: _Overrides = None,
    seed: Optional[int] = None,
) -> dict[str, Any]:
    """Reads and validates a scenario (None: the built-in default; a file or
    a shipped scenario's name, as ``Cell``) with ``overrides`` (a dict or a
    list of ``"key=value"``) and ``seed``, and returns it as a dict, every
    key filled in. Nothing is built.

    Raises:
        ScenarioError: an unknown key or a bad value, with servocell's message.
        FileNotFoundError: a missing file.
    """

def describe(
    scenario: Optional[_PathLike] = None,
    overrides: _Overrides = None,
) -> dict[str, Any]:
    """What a ``Cell`` of the scenario would be, without building it (the
    robot is read, nothing is rendered): ``{"task", "dof", "joints"`` (as
    ``Cell.joints``), ``"camera_names"`` (frame order), ``"image_shapes"``
    (name → (H, W, 4)), ``"period"`` (s), ``"scenario"`` (as
    ``load_scenario`` gives it)}. The Gymnasium env reads its
    spaces from it, so a process can fork workers after it.

    Raises:
        ScenarioError: an unknown key or a bad value, or a robot that does
            not load.
        FileNotFoundError: a missing file.
    """

def step_cells(
    cells: Sequence["Cell"],
    actions: Sequence[_ArrayLike],
    kind: Literal["twist", "joints"] = "twist",
    frame: _TwistFrame = "world",
) -> None:
    """Steps every cell one camera period, in parallel on Rust threads with
    the GIL released: cell i with ``actions[i]``, a twist (6,) in ``frame``
    (``kind="twist"``) or joint velocities (dof,) (``kind="joints"``), as
    ``Cell.step`` takes them. Read each cell's ``observation()`` after.

    Raises:
        ValueError: as ``Cell.step``; as many actions as cells are needed,
            and a cell may be in the list once.
        ServocellError: as ``Cell.step`` (the first cell's error; the others
            have stepped).
    """

# ---------------------------------------------------------------------------
# Sweeps (dicts of columns: numpy arrays for numbers, lists for names).
# ---------------------------------------------------------------------------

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
) -> StereoSweepResult:
    """Kim's Section V (``servocell sweep stereo``, kinematic): the laws
    under rotations of the believed cameras about their own axes.

    Args:
        points: start points per case (1 to 1000000).
        laws: any of ``global-newton``, ``global-gradient``,
            ``local-newton``, ``local-gradient``, each once (all four by
            default).
        types: ``"AXIS1/AXIS2"`` strings such as ``"-y/+y"`` (camera 1's
            rotation axis / camera 2's), each once, ``"all"`` for the 36
            pairs or ``"representatives"`` for the 21 mirror-distinct types
            (the default).
        angles_deg: the rotation angles, deg, each in [0, 90), at most
            1000 (default 0, 2, ..., 30).
        seed: the start points' seed.
        dt: the RK4 step, s, 0.0001 to 0.1.
        t_max: the time limit of a trajectory, s, up to 3600 and up to a
            million RK4 steps (``t_max / dt``).
        vmax: a speed limit of the marker, m/s, up to 1000 (None: none).
        focal_px: the cameras' focal length, px, 1 to 100000.
        early_exit: stop a trajectory once its outcome is certain.

    Returns:
        One entry per (law, type, angle), law slowest: ``law``, ``type``
        (lists), ``angle_deg``, ``converged``, ``left_view``, ``halted``,
        ``diverged``, ``total``, ``percent`` (arrays), ``stable_continuous``,
        ``stable_integrated`` (bool arrays: the local stability at the
        target), and ``wall_time_s``, ``skipped``, ``interrupted``.

    Raises:
        ValueError: an unknown law or type, one given twice, a value out
            of its bounds (those of ``servocell sweep stereo``, checked by
            the same code and told in the same words).
        KeyboardInterrupt: Ctrl-C, after the cases under way.
    """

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
) -> StereoOffsetSweepResult:
    """Kim's Section V with errors of the believed camera CENTRES
    (``servocell sweep stereo-offset``): at each offset, ``directions``
    random direction pairs of ``points`` start points each.

    Args:
        offsets_cm: the offsets, cm, each in [0, 100], at most 1000
            (default 0, 2, ..., 20).
        directions: direction pairs per offset (1 to 1000).
        points, laws, seed, dt, t_max, vmax, focal_px, early_exit: as
            ``sweep_stereo``.

    Returns:
        ``law``, ``offset_cm``, ``converged``, ``total``, ``percent`` per
        (law, offset), and ``wall_time_s``, ``skipped``, ``interrupted``.

    Raises:
        ValueError, KeyboardInterrupt: as ``sweep_stereo``.
    """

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
    scenario: Optional[_PathLike] = None,
) -> StereoPhysicsSweepResult:
    """Kim's Section V sample through the full loop (``servocell sweep
    stereo --mode physics``): ``starts`` start points reachable by the arm
    with the marker in both views, each run through the closed loop (Rapier
    arm, rendered images, blob detection) next to the kinematic outcome from
    the same start.

    Args:
        starts: start points per (law, type, angle) (1 to 1000).
        laws: default ``global-newton`` and ``local-newton``.
        types: default ``["-y/+y"]``.
        angles_deg: default 3, 7, 11.
        seed, dt, t_max, vmax: as ``sweep_stereo`` (the kinematic twin's).
        scenario: the file whose cell and loop settings are used (None: the
            built-in default).

    Returns:
        One entry per run: ``law``, ``type``, ``angle_deg``, ``start``,
        ``start_offset_m`` (n, 3), ``kinematic`` (outcome names),
        ``kinematic_time_s``, ``converged``, ``final_error_m``,
        ``time_to_converge_s`` (NaN when not), ``stop_reason``, and
        ``summaries`` (each run's summary.json as a dict), plus
        ``wall_time_s``, ``skipped``, ``interrupted``.

    Raises:
        ValueError, ScenarioError, KeyboardInterrupt: as ``sweep_stereo``.
    """

def sweep_eye_in_hand(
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
) -> EyeInHandSweepResult:
    """Malis's Section 4 Monte Carlo (``servocell sweep eye-in-hand``, kinematic):
    ``laws`` × calibration error ``levels`` × ``trials`` random initial poses
    and calibration draws.

    Args:
        trials: trials per level (1 to 100000).
        levels: calibration error levels, each in [0, 1] and given once, at
            most 100 (default 0, 0.25, 0.5, 0.75, 1).
        laws: any of ``malis-transpose``, ``malis-decoupled``, ``malis-transpose-planned``,
            ``ibvs``, ``pbvs``, each once (all five by default).
        seed: the draws' seed.
        dt: the step, s, 0.0001 to 0.5.
        ibvs_depth: the depths of IBVS's interaction matrix: ``"current"``,
            ``"desired"`` or ``"mean"``.
        delta_ramp: the width of the ramp of law (26)'s switching rule, in
            [0, δ = 0.1].
        early_exit: stop a run once its outcome is certain.
        motion_estimate: ``"resection"`` (the paper's estimate, unbiased
            under intrinsic error), ``"resection-depths"`` (its ratios with
            the two-view rotation) or ``"two-view"`` (the estimate before
            issue #17).

    Returns:
        Per (law, level), law slowest: ``law``, ``level``, ``success``,
        ``total``, ``percent``, ``in_front``, ``in_image``, ``failures``,
        ``failures_condition_held``, ``condition_held``, ``behind``,
        ``halted``, ``diverged``, ``away``, and ``wall_time_s``,
        ``skipped``, ``interrupted``.

    Raises:
        ValueError: an unknown law, ibvs_depth or motion_estimate, a law or
            level given twice, a value out of its bounds (those of
            ``servocell sweep eye-in-hand``, in the same words).
        KeyboardInterrupt: Ctrl-C, after the cases under way.
    """

# ---------------------------------------------------------------------------
# Building blocks of the laws.
# ---------------------------------------------------------------------------

def point_interaction_matrix(points: _ArrayLike, depths: _ArrayLike) -> _FloatArray:
    """The interaction matrix of image points (Chaumette & Hutchinson, ViSP's
    ``vpFeaturePoint``).

    Conventions: ``points`` are NORMALISED coordinates (x, y) = (X/Z, Y/Z)
    in the camera frame (x right, y down, z forward), i.e. K⁻¹ · (u, v, 1)
    without the last 1, not pixels; the twist is the CAMERA's,
    v_c = (vx, vy, vz, wx, wy, wz) in m/s and rad/s, in the camera frame at
    the camera's origin, with the points fixed in the world. Then
    ṡ = L v_c: moving the camera along +x moves the points along −x
    (L[0, 0] = −1/Z). So the classic IBVS law is
    ``v_c = -λ pinv(L) (s - s*).ravel()``, and ``effector_twist`` maps v_c to
    the end-effector's.

    Rows, interleaved per point: row 2i is ẋ_i, row 2i+1 is ẏ_i:
    ``[-1/Z, 0, x/Z, x·y, -(1+x²), y]`` and ``[0, -1/Z, y/Z, 1+y², -x·y, -x]``,
    so the error vector to pair with it is ``(s - s_star).ravel()`` of (n, 2)
    arrays.

    Args:
        points: (n, 2) normalised (x, y).
        depths: (n,) depths Z, m (the believed ones in a law: Ẑ* at the
            desired features, or an estimate of the current ones), or one
            depth for all.

    Returns:
        (2n, 6) L.

    Raises:
        ValueError: points not (n, 2); a number of depths neither 1 nor n.
        TypeError: not numbers.
    """

# Two camera dicts with "K" and "world_from_camera" (camera 1 first), or a
# stereo belief dict (its "cameras" are used).
_CameraPair = Union[Sequence[Mapping[str, Any]], Mapping[str, Any]]

def kim_g(cameras: _CameraPair, point: _ArrayLike) -> _FloatArray:
    """Kim's g (eq. 1): the stereo image θ = (u1, v1, u2, v2), px, of a world
    point (3,), m, through ``cameras`` (two dicts with ``"K"`` and
    ``"world_from_camera"``, camera 1 first, e.g.
    ``[cams["true"]["stereo_left"], cams["true"]["stereo_right"]]``, or a
    stereo belief dict).

    Raises:
        ValueError: not two cameras; a K or pose that is not one; a point not
            3 finite numbers.
        TypeError: a camera without ``"K"`` or ``"world_from_camera"``.
    """

def kim_dg(cameras: _CameraPair, point: _ArrayLike) -> _FloatArray:
    """Kim's Dg (eq. 2): ∂θ/∂r (4, 3) at a world point (3,), px per metre.
    ``cameras`` as ``kim_g``."""

def kim_a(cameras: _CameraPair, theta: _ArrayLike) -> _FloatArray:
    """Kim's A(θ) (eq. 3), (4, 3): A(θ) r = b(θ) for the world point r
    imaged at θ (4,), px. ``cameras`` as ``kim_g``."""

def kim_b(cameras: _CameraPair, theta: _ArrayLike) -> _FloatArray:
    """Kim's b(θ) (eq. 3), (4,): A(θ) r = b(θ). ``cameras`` as ``kim_g``."""

def triangulate(cameras: _CameraPair, theta: _ArrayLike) -> Optional[_FloatArray]:
    """Kim's g† (eq. 4): the least-squares world point [AᵀA]⁻¹Aᵀb (3,), m, of
    a stereo image θ (4,), px; None when the two rays are parallel.
    ``cameras`` as ``kim_g`` (pass the BELIEF in a law)."""

def two_view(
    current_px: _ArrayLike,
    reference_px: _ArrayLike,
    K: _ArrayLike,
    reference_depths: Optional[_ArrayLike] = None,
) -> TwoViewDict:
    """The motion estimate the hybrid laws use (``servo::malis::measure``)
    from current and reference pixels (n, 2), px, with the intrinsics ``K``
    (3, 3) (pass the BELIEVED ones, as a law would).

    With the believed reference depths ``reference_depths`` (n,), m (one
    per ROW here: ``belief["reference_depths_m"][features["ids"]]``), the
    rotation and the depth ratios come from the resection the laws use (the
    paper's R̂ = ÃRÃ⁻¹ as a rotation, and ratios unbiased under intrinsic
    error); without them, from the two-view estimate (the virtual-plane
    scheme of ``vision::two_view``, or the pure-rotation fit near
    convergence).

    Returns:
        ``{"rotation": R̂ (3, 3) camera_from_reference, "theta_u": (3,) θu of
        R̂, "e_omega": (3,) θu of R̂ᵀ, "depth_ratios": (n,) Z/Z*,
        "current_normalised", "reference_normalised": (n, 3) K⁻¹p,
        "source": "virtual_plane" | "rotation_only" | "resection",
        "estimate": "resection" | "two-view"}``.

    Raises:
        ValueError: the estimate failed (fewer than 8 points, degenerate
            geometry), with why; arrays of different lengths or shapes.
    """

def effector_twist(effector_from_camera: _ArrayLike, camera_twist: _ArrayLike) -> _FloatArray:
    """v_e = W⁻¹ v_c (Malis (12)-(15)): the end-effector twist (6,) (its own
    axes, at its origin; m/s, rad/s) of a camera twist (6,) (camera axes, at
    the camera's origin), given ``effector_from_camera`` (4, 4), the
    hand-eye (use the BELIEVED one in a law). Return it from a law with the
    frame ``"effector"``.

    Raises:
        ValueError: a pose whose 3×3 block is not a rotation; not 6 values.
    """

def camera_twist(effector_from_camera: _ArrayLike, effector_twist: _ArrayLike) -> _FloatArray:
    """v_c = W v_e: the camera twist (6,) of an end-effector twist (6,), the
    inverse of ``effector_twist``."""

def resolve_twist(
    cell: Cell,
    twist: _ArrayLike,
    frame: _TwistFrame = "world",
    q: Optional[_ArrayLike] = None,
) -> ResolutionDict:
    """``robot::resolve::resolve_twist`` on a cell's arm: the joint
    velocities for ``twist`` (6,), m/s and rad/s, in ``frame`` (``"world"``:
    world axes at the task's tool point; ``"effector"``: end-effector axes
    at its origin) at joints ``q`` (dof,) (default: the measured ones), with
    the loop's parameters. Nothing is commanded.

    Returns:
        ``{"velocities" (dof,), "statuses": [{"status": "no_warning" | ...,
        ...}], "condition_number", "halted"}``.

    Raises:
        ValueError: a wrong length, a value not finite, an unknown frame.
    """
