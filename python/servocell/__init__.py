"""servocell from Python: a robot workcell with a closed visual-servoing loop.

The Rust core (PyO3 extension ``servocell._servocell``) simulates a URDF arm
in Rapier, renders the stereo pair and the wrist camera with wgpu (on the CPU
through Mesa), detects the markers and runs the servo laws; this package
exposes it with numpy arrays:

- :class:`Cell`: load a scenario (file or the built-in default) with
  overrides and a seed, ``reset()``, ``step(joint_velocities=... | twist=...,
  frame="world" | "effector")`` one camera period at a time, and read images
  (zero-copy numpy views), features, joints, the TRUE errors and the cameras;
  ``save()`` a cell's whole state and ``restore()`` it, into that cell or
  another of the same scenario.
- :func:`run`: a whole run into the usual output folder, with the scenario's
  built-in law or a Python callable ``law(features, belief, t)``.
- :func:`sweep_stereo`, :func:`sweep_stereo_offset`,
  :func:`sweep_stereo_physics`, :func:`sweep_eye_in_hand`: the papers' sweeps as
  dicts of numpy columns.
- Building blocks: :func:`point_interaction_matrix`, :func:`kim_g`,
  :func:`kim_dg`, :func:`kim_a`, :func:`kim_b`, :func:`triangulate`,
  :func:`two_view`, :func:`effector_twist`, :func:`camera_twist`,
  :func:`resolve_twist`.
- ``servocell.gym.VisualServoEnv``, registered with Gymnasium as
  ``servocell/VisualServo-v0``, and its vectorised form
  ``servocell.gym.VisualServoVectorEnv`` (``gymnasium.make_vec``): N cells
  stepped in Rust threads (:func:`step_cells`).
- ``servocell.distributed.run_sweep``: a ``servocell sweep`` as shards on a
  Ray cluster (or a local one), retried, merged with ``servocell report``
  (needs Ray: ``pip install servocell[distributed]``; imported on demand).

Errors: :class:`ScenarioError` (a ``ValueError``) for a bad scenario key or
value, ``FileNotFoundError`` for a missing file, :class:`ServocellError` (a
``RuntimeError``) for the rest, each with servocell's own message. Ctrl-C
during a run or sweep raises ``KeyboardInterrupt``; the GIL is released while
Rust works.

Units: metres, radians (seconds, pixels) unless a key says ``_deg`` or
``_cm``; a twist is (vx, vy, vz, wx, wy, wz) in m/s and rad/s; a pose
``a_from_b`` is a 4×4 matrix mapping frame-b coordinates to frame a.

Types: the stubs (``_servocell.pyi``) document every argument and every key
of the dicts that cross the boundary as ``TypedDict`` classes
(``Observation``, ``StereoFeaturesDict``, ``StereoBeliefDict``,
``PointFeaturesDict``, ``EyeInHandBeliefDict``, ``CameraDict``, ``RunSummary``,
...). They are for type checkers only: import them under
``typing.TYPE_CHECKING`` (``from servocell import Observation``); at run time
each is a plain ``dict``.

The user guide's Python chapter is docs/book/src/python.md.
"""

from typing import TYPE_CHECKING

from ._servocell import (
    Cell,
    CellState,
    FrameBuffer,
    ScenarioError,
    ServocellError,
    __version__,
    benchmark,
    camera_twist,
    describe,
    effector_twist,
    kim_a,
    kim_b,
    kim_dg,
    kim_g,
    load_scenario,
    point_interaction_matrix,
    resolve_twist,
    run,
    step_cells,
    sweep_eye_in_hand,
    sweep_stereo,
    sweep_stereo_offset,
    sweep_stereo_physics,
    triangulate,
    two_view,
)

if TYPE_CHECKING:  # the stubs' TypedDicts, re-exported for type checkers: no run-time names
    from ._servocell import (
        BeliefCameraDict as BeliefCameraDict,
        BenchmarkResult as BenchmarkResult,
        CameraDict as CameraDict,
        EyeInHandSweepResult as EyeInHandSweepResult,
        JointsDict as JointsDict,
        LatencyDict as LatencyDict,
        Observation as Observation,
        PointFeaturesDict as PointFeaturesDict,
        ResolutionDict as ResolutionDict,
        ResolveStatusDict as ResolveStatusDict,
        RunSummary as RunSummary,
        StereoBeliefDict as StereoBeliefDict,
        StereoCameraFeaturesDict as StereoCameraFeaturesDict,
        StereoFeaturesDict as StereoFeaturesDict,
        StereoOffsetSweepResult as StereoOffsetSweepResult,
        StereoPhysicsSweepResult as StereoPhysicsSweepResult,
        StereoSweepResult as StereoSweepResult,
        TrueErrorDict as TrueErrorDict,
        TwoViewDict as TwoViewDict,
        EyeInHandBeliefDict as EyeInHandBeliefDict,
    )

#: The Gymnasium id of :class:`servocell.gym.VisualServoEnv`.
ENV_ID = "servocell/VisualServo-v0"


def _register_env() -> None:
    try:
        import gymnasium
    except ImportError:  # gymnasium is a dependency; stay importable without it
        return
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="servocell.gym:VisualServoEnv",
            vector_entry_point="servocell.gym:VisualServoVectorEnv",
        )


_register_env()


def sweep_hybrid(*args, **kwargs):  # type: ignore[no-untyped-def]
    """Deprecated: the old name of :func:`sweep_eye_in_hand` (it warns, then
    calls it with the same arguments)."""
    import warnings

    warnings.warn(
        "sweep_hybrid is deprecated (read as sweep_eye_in_hand): call sweep_eye_in_hand",
        FutureWarning,
        stacklevel=2,
    )
    return sweep_eye_in_hand(*args, **kwargs)


__all__ = [
    "Cell",
    "CellState",
    "ENV_ID",
    "FrameBuffer",
    "ScenarioError",
    "ServocellError",
    "__version__",
    "benchmark",
    "camera_twist",
    "describe",
    "effector_twist",
    "kim_a",
    "kim_b",
    "kim_dg",
    "kim_g",
    "load_scenario",
    "point_interaction_matrix",
    "resolve_twist",
    "run",
    "step_cells",
    "sweep_eye_in_hand",
    "sweep_stereo",
    "sweep_stereo_offset",
    "sweep_stereo_physics",
    "triangulate",
    "two_view",
]
