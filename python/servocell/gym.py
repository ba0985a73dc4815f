"""A Gymnasium environment over the servocell loop: ``servocell/VisualServo-v0``.

Each ``step`` is one camera period of the real loop: the action commands the
Rapier arm (a twist resolved at the measured joints, or joint velocities),
the physics runs at its own rate, every camera is rendered by wgpu, and the
task's blob detection measures the features.

Observation (a ``spaces.Dict``; choose with ``observation=``):

- ``"features"``: the task's features as one float32 vector, fixed length,
  zeros where unmeasured. Stereo task: θ (u1, v1, u2, v2) of the gripper
  marker then θ_d of the target, px (8 values). Wrist task: for every object
  marker in object order, its current pixel (u, v) then its reference pixel
  (u, v) (4 per marker).
- ``"features_valid"``: 1 where the corresponding feature was measured this
  cycle (stereo: one flag for all 8; wrist: one per marker), as int8.
- ``"joints"``: measured joint positions then velocities, float32 (2 dof).
- ``"images"``: camera name → (H, W, 4) uint8 RGBA of the cameras in
  ``cameras`` (default: the task's own cameras).

Action: ``action="twist"`` (default) is a float32 (6,) in [-1, 1], scaled by
``max_linear`` m/s and ``max_angular`` rad/s, in ``frame`` ("world": world
axes at the task's tool point; "effector": end-effector axes at its origin);
``action="joints"`` is a float32 (dof,) in [-1, 1] times each joint's URDF
velocity limit (capped at ``max_joint_speed`` rad/s).

Reward: the negative TRUE error, which the simulator knows and no law sees:
``-(position_m + rotation_weight * rotation_rad)`` after the step, with
position in metres and rotation in radians (the stereo task has no rotation
error; ``rotation_weight`` defaults to 0.1 m/rad).

``terminated``: converged, i.e. the TRUE error within the scenario's
``task.tolerance_m`` (and ``task.tolerance_deg`` for the wrist task) for
``task.settle_s`` (immediately when it is 0). ``truncated``: the simulated
time reached ``task.duration_s`` (or ``max_time_s`` when given).

``reset(seed=s)`` rebuilds the cell with the scenario's seed set to ``s`` (the
seed of the object's markers and of the faults); runs are deterministic.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _servocell

__all__ = ["VisualServoEnv"]

OBSERVATION_KEYS = ("features", "features_valid", "joints", "images")


class VisualServoEnv(gym.Env):
    """Visual servoing in the servocell workcell (see the module docs).

    Args:
        scenario: a scenario TOML file, or None for the built-in default
            (the stereo task of assets/default.toml).
        overrides: scenario overrides, ``{"kim.error_angle_deg": 8}`` or
            ``["key=value", ...]``.
        observation: which of "features", "features_valid", "joints",
            "images" the observation holds.
        action: "twist" or "joints".
        frame: the twist's frame, "world" or "effector".
        cameras: the cameras whose images are observed (default: the task's).
        max_linear, max_angular: the twist scale, m/s and rad/s.
        max_joint_speed: the cap of the joint-velocity scale, rad/s.
        rotation_weight: m per rad in the reward.
        max_time_s: the truncation time (default ``task.duration_s``).
        render_mode: None or "rgb_array" (the first observed camera, RGB).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: Optional[str] = None,
        overrides: Any = None,
        observation: Sequence[str] = ("features", "features_valid", "joints"),
        action: str = "twist",
        frame: str = "world",
        cameras: Optional[Sequence[str]] = None,
        max_linear: float = 0.2,
        max_angular: float = 0.5,
        max_joint_speed: float = 1.0,
        rotation_weight: float = 0.1,
        max_time_s: Optional[float] = None,
        render_mode: Optional[str] = None,
    ) -> None:
        unknown = [k for k in observation if k not in OBSERVATION_KEYS]
        if unknown or not observation:
            raise ValueError(f"observation: expected some of {OBSERVATION_KEYS}, got {tuple(observation)}")
        if action not in ("twist", "joints"):
            raise ValueError(f"action = {action!r}: expected 'twist' or 'joints'")
        if frame not in ("world", "effector"):
            raise ValueError(f"frame = {frame!r}: expected 'world' or 'effector'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self._scenario = scenario
        self._overrides = overrides
        self._keys = tuple(observation)
        self._action_kind = action
        self._frame = frame
        self._max_linear = float(max_linear)
        self._max_angular = float(max_angular)
        self._rotation_weight = float(rotation_weight)
        self.render_mode = render_mode

        self._cell = _servocell.Cell(scenario, overrides)
        scenario_dict = self._cell.scenario
        self._task = self._cell.task
        self._max_time_s = float(max_time_s if max_time_s is not None else scenario_dict["task"]["duration_s"])
        dof = self._cell.dof
        names = self._cell.camera_names
        if cameras is None:
            cameras = ("stereo_left", "stereo_right") if self._task == "stereo" else ("wrist",)
        missing = [c for c in cameras if c not in names]
        if missing:
            raise ValueError(f"cameras: {missing} not among {names}")
        self._cameras = tuple(cameras)
        self._markers = int(scenario_dict["object"]["markers"])

        if action == "twist":
            self._scale = np.array([max_linear] * 3 + [max_angular] * 3, dtype=np.float64)
        else:
            limits = np.asarray(self._cell.joints["velocity"], dtype=np.float64)
            self._scale = np.minimum(np.where(np.isfinite(limits), limits, max_joint_speed), max_joint_speed)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(self._scale),), dtype=np.float32)

        n_features, n_valid = (8, 1) if self._task == "stereo" else (4 * self._markers, self._markers)
        images = self._cell.images()
        parts: dict[str, spaces.Space] = {}
        if "features" in self._keys:
            parts["features"] = spaces.Box(-np.inf, np.inf, shape=(n_features,), dtype=np.float32)
        if "features_valid" in self._keys:
            parts["features_valid"] = spaces.MultiBinary(n_valid)
        if "joints" in self._keys:
            parts["joints"] = spaces.Box(-np.inf, np.inf, shape=(2 * dof,), dtype=np.float32)
        if "images" in self._keys:
            parts["images"] = spaces.Dict(
                {c: spaces.Box(0, 255, shape=images[c].shape, dtype=np.uint8) for c in self._cameras}
            )
        self.observation_space = spaces.Dict(parts)
        self._last: Optional[dict] = None
        self._needs_reset = True

    # The observation of one cell observation dict.
    def _observe(self, o: dict) -> dict:
        out: dict[str, Any] = {}
        if self._task == "stereo":
            features = np.zeros(8, dtype=np.float32)
            valid = np.zeros(1, dtype=np.int8)
            if o["features"] is not None:
                features[:4] = o["features"]["image"]
                features[4:] = o["features"]["target"]
                valid[0] = 1
        else:
            features = np.zeros((self._markers, 4), dtype=np.float32)
            valid = np.zeros(self._markers, dtype=np.int8)
            if o["features"] is not None:
                ids = o["features"]["ids"]
                features[ids, :2] = o["features"]["current_px"]
                features[ids, 2:] = o["features"]["reference_px"]
                valid[ids] = 1
            features = features.ravel()
        if "features" in self._keys:
            out["features"] = features
        if "features_valid" in self._keys:
            out["features_valid"] = valid
        if "joints" in self._keys:
            out["joints"] = np.concatenate([o["q"], o["q_dot"]]).astype(np.float32)
        if "images" in self._keys:
            out["images"] = {c: o["images"][c] for c in self._cameras}
        return out

    def _info(self, o: dict) -> dict:
        image_error = o["image_error_px"]
        return {
            "t": o["t"],
            "true_error": dict(o["true_error"]),
            "status": o["status"],
            "detail": o["detail"],
            # None rather than NaN when unmeasured (NaN != NaN breaks equality checks).
            "image_error_px": None if np.isnan(image_error) else image_error,
            "law_twist": o["law_twist"],
            "resolve": o["resolve"],
        }

    def _reward(self, o: dict) -> float:
        e = o["true_error"]
        return -float(e["position_m"] + self._rotation_weight * e["rotation_rad"])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Rebuilds the cell (t = 0). ``seed`` becomes the scenario's seed;
        ``options={"overrides": {...}}`` adds scenario overrides."""
        super().reset(seed=seed)
        overrides = (options or {}).get("overrides")
        o = self._cell.reset(seed=seed, overrides=overrides, images="images" in self._keys or self.render_mode is not None)
        self._last = o
        self._needs_reset = False
        return self._observe(o), self._info(o)

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0) * self._scale
        images = "images" in self._keys or self.render_mode is not None
        if self._action_kind == "twist":
            o = self._cell.step(twist=a, frame=self._frame, images=images)
        else:
            o = self._cell.step(joint_velocities=a, images=images)
        self._last = o
        terminated = bool(o["converged"])
        truncated = bool(o["t"] >= self._max_time_s - 1e-9) and not terminated
        if terminated or truncated:
            self._needs_reset = True
        return self._observe(o), self._reward(o), terminated, truncated, self._info(o)

    def render(self):
        if self.render_mode != "rgb_array" or self._last is None:
            return None
        return np.ascontiguousarray(self._last["images"][self._cameras[0]][..., :3])

    @property
    def cell(self) -> "_servocell.Cell":
        """The underlying cell (its cameras(), joints, scenario...)."""
        return self._cell
