"""A Gymnasium environment over the servocell loop: ``servocell/VisualServo-v0``.

Each ``step`` is one camera period of the real loop (``1 / runtime.camera_hz``
s, 1/30 s by default): the action commands the Rapier arm (a twist resolved at
the measured joints, or joint velocities), the physics runs at its own rate,
wgpu renders the task's cameras where its perception looks (and the observed
cameras whole, when images are observed or rendered), and the task's
detection measures the features, exactly as ``servocell run`` does (unless
``features="projected"`` asks for them projected from the TRUE geometry,
with nothing rendered for perception). The scenario's task decides what is
observed: the stereo task (the built-in default) or the eye-in-hand task
(``scenario="wrist"``).

Observation space: a ``spaces.Dict`` of the keys chosen with
``observation=`` (default ``("features", "features_valid", "joints")``):

- ``"features"``: ``Box(-inf, inf, (n,), float32)``, the task's features as
  one vector, px, zeros where unmeasured. Stereo task (n = 8): θ = (u1, v1,
  u2, v2) of the gripper marker, then θ_d of the target, camera 1
  (``stereo_left``) first. Eye-in-hand task (n = 4 · ``object.markers``, 64 by
  default): for every object marker in id order, its current pixel (u, v)
  then its reference pixel (u, v).
- ``"features_valid"``: ``MultiBinary(m)`` as int8: 1 where the features were
  measured this cycle (stereo: m = 1, one flag for all 8 values; wrist: one
  per marker, m = ``object.markers``).
- ``"joints"``: ``Box(-inf, inf, (2 dof,), float32)``, the measured joint
  positions (rad) then velocities (rad/s).
- ``"images"``: a ``spaces.Dict`` camera name → ``Box(0, 255, (H, W, 4),
  uint8)`` RGBA, for the cameras in ``cameras`` (default: the task's own,
  ``stereo_left`` and ``stereo_right``, or ``wrist``). Read-only views of the
  rendered frames; copy one to keep it past the next step.

Action space: ``Box(-1, 1, (k,), float32)``, clipped to [-1, 1].
``action="twist"`` (default, k = 6): (vx, vy, vz, wx, wy, wz) scaled by
``max_linear`` m/s (0.2) and ``max_angular`` rad/s (0.5), in ``frame``
(``"world"``: world axes at the task's tool point, the gripper marker or the
end-effector origin; ``"effector"``: end-effector axes at its origin),
resolved into joint velocities at the measured joints. ``action="joints"``
(k = dof): joint velocities, each times its URDF velocity limit capped at
``max_joint_speed`` rad/s (1.0).

Reward: the negative TRUE error after the step, which the simulator knows and
no law sees: ``-(position_m + rotation_weight * rotation_rad)``, position in
metres, rotation in radians (the stereo task has no rotation error:
``rotation_rad`` is 0); ``rotation_weight`` defaults to 0.1 m/rad.

``terminated``: converged, i.e. the TRUE error within the scenario's
``task.tolerance_m`` (and ``task.tolerance_deg`` for the eye-in-hand task) for
``task.settle_s`` (immediately when it is 0). ``truncated``: the simulated
time reached ``task.duration_s`` (or ``max_time_s`` when given) without
converging. The env sets no ``max_episode_steps``. After either, ``step``
raises RuntimeError until ``reset``.

``info``: ``{"t": s, "true_error": {"position_m", "rotation_rad"},
"status", "detail", "image_error_px" (px), "law_twist" (the scenario's
built-in law's twist on this cycle's features, (6,), in the law's frame,
which is ``"effector"`` for the wrist task), "resolve" (the twist's
resolution and its statuses)}``. The last three are absent when there is
none (unmeasured features, no twist action), so a vector env batches them
with a mask (``infos["_law_twist"]``).

``reset(seed=s)`` rebuilds the cell with the scenario's seed set to ``s`` (the
seed of the object's markers and of the faults) for this and later resets;
runs are deterministic. The start is the scenario's, unless
``start_noise_rad`` asks for a random one, drawn from the env's
``np_random`` (so ``s`` sets it too) and put in place with
``Cell.set_state``. ``reset(options={"overrides": {...}})`` adds scenario
overrides, and they stay for every later reset too (``Cell.reset``).

Building the env reads the scenario and the robot only: the cell, and the
process's renderer, are built by the first ``reset`` (or the ``cell``
property).

Vector envs: ``gymnasium.vector.SyncVectorEnv`` works, and so does
``AsyncVectorEnv`` with any start method, ``"fork"`` (Linux's default before
Python 3.14) included: it builds one env in the parent to read the spaces,
which renders nothing. A process forked after it rendered cannot render
(Mesa's rasteriser threads stay in the parent): a cell built there raises
RuntimeError naming the fix (``context="spawn"`` or ``"forkserver"``) instead
of waiting forever.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from . import _servocell

__all__ = ["VisualServoEnv", "VisualServoVectorEnv"]

OBSERVATION_KEYS = ("features", "features_valid", "joints", "images")


def _saved(state: Any, parts: int, env: str) -> tuple:
    """``state`` if it has the shape of a ``save_state()`` of ``env``; a
    TypeError naming what was expected otherwise."""
    if not (isinstance(state, tuple) and len(state) == parts):
        raise TypeError(f"restore_state: expected a state from {env}.save_state(), got {type(state).__name__}")
    return state


def _with_override(overrides: Any, key: str, value: str) -> Any:
    """``overrides`` (None, a dict or a list of ``key=value``) with ``key``
    set to the string ``value``."""
    if overrides is None:
        return {key: value}
    if isinstance(overrides, dict):
        return {**overrides, key: value}
    if isinstance(overrides, str):
        overrides = [overrides]
    return [*overrides, f'{key}="{value}"']


class VisualServoEnv(gym.Env):
    """Visual servoing in the servocell workcell (see the module docs for
    the spaces, the reward and the termination).

    Args:
        scenario: a scenario TOML file or a shipped scenario's name
            (``"stereo"``, ``"wrist"``, ...), or None for the built-in
            default (the stereo task of assets/default.toml).
        overrides: scenario overrides, ``{"stereo.error_angle_deg": 8}`` or
            ``["key=value", ...]`` (``{"runtime.frame_stride": 0}`` is
            harmless here: the env writes no files).
        observation: which of "features", "features_valid", "joints",
            "images" the observation holds (at least one).
        action: "twist" (6 values) or "joints" (dof values), each in [-1, 1].
        frame: the twist's frame, "world" (world axes at the task's tool
            point) or "effector" (end-effector axes at its origin).
        cameras: the cameras whose images are observed (default: the task's:
            ``("stereo_left", "stereo_right")`` or ``("wrist",)``).
        max_linear, max_angular: the twist scale, m/s (0.2) and rad/s (0.5).
        max_joint_speed: the cap of the joint-velocity scale, rad/s (1.0).
        rotation_weight: m per rad in the reward (0.1).
        max_time_s: the truncation time, s (default ``task.duration_s``).
        start_noise_rad: each reset moves every joint of the scenario's start
            by a uniform draw in [-start_noise_rad, start_noise_rad] rad from
            the env's ``np_random`` (seeded by ``reset(seed=...)``), within
            the joint limits (0, the default: the scenario's start exactly).
        render_mode: None or "rgb_array" (``render()`` returns the first
            observed camera's last frame as a (H, W, 3) uint8 RGB copy).
        features: where the features come from (``runtime.features``;
            None, the default: the scenario's, "detected" unless it says
            otherwise): "detected" in the rendered images, through the full
            loop; or "projected" from the TRUE geometry, with no image
            rendered for perception (faster, not the same experiment; the
            observed images are still rendered). Given, it replaces the
            scenario's.

    Raises:
        ValueError: an unknown observation key, action, frame, render mode
            or camera.
        ScenarioError: a bad scenario (as ``servocell.Cell``).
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
        start_noise_rad: float = 0.0,
        features: Optional[str] = None,
    ) -> None:
        if features is not None:
            if features not in ("detected", "projected"):
                raise ValueError(f"features = {features!r}: expected None, 'detected' or 'projected'")
            overrides = _with_override(overrides, "runtime.features", features)
        unknown = [k for k in observation if k not in OBSERVATION_KEYS]
        if unknown or not observation:
            raise ValueError(f"observation: expected some of {OBSERVATION_KEYS}, got {tuple(observation)}")
        if action not in ("twist", "joints"):
            raise ValueError(f"action = {action!r}: expected 'twist' or 'joints'")
        if frame not in ("world", "effector"):
            raise ValueError(f"frame = {frame!r}: expected 'world' or 'effector'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        if not (np.isfinite(start_noise_rad) and start_noise_rad >= 0):
            raise ValueError(f"start_noise_rad = {start_noise_rad!r}: expected a finite value >= 0")
        self._start_noise_rad = float(start_noise_rad)
        self._scenario = scenario
        self._overrides = overrides
        self._keys = tuple(observation)
        self._action_kind = action
        self._frame = frame
        self._max_linear = float(max_linear)
        self._max_angular = float(max_angular)
        self._rotation_weight = float(rotation_weight)
        self.render_mode = render_mode

        # The spaces come from the scenario alone: the cell (and the process's
        # renderer) is built by the first reset, so a vector env that builds
        # one env in the parent to read the spaces and then forks its workers
        # leaves them free to render (see the module docs).
        layout = _servocell.describe(scenario, overrides)
        self._cell: Optional[_servocell.Cell] = None
        self._task = layout["task"]
        scenario_dict = layout["scenario"]
        self._max_time_s = float(max_time_s if max_time_s is not None else scenario_dict["task"]["duration_s"])
        dof = layout["dof"]
        names = layout["camera_names"]
        if cameras is None:
            cameras = ("stereo_left", "stereo_right") if self._task == "stereo" else ("wrist",)
        missing = [c for c in cameras if c not in names]
        if missing:
            raise ValueError(f"cameras: {missing} not among {names}")
        self._cameras = tuple(cameras)
        # What a step renders whole: the observed cameras; the task's own are
        # rendered where its perception looks in any case.
        self._images = "images" in self._keys or render_mode is not None
        self._rendered = list(self._cameras) if self._images else []
        self._markers = int(scenario_dict["object"]["markers"])

        if action == "twist":
            self._scale = np.array([max_linear] * 3 + [max_angular] * 3, dtype=np.float64)
        else:
            limits = np.asarray(layout["joints"]["velocity"], dtype=np.float64)
            self._scale = np.minimum(np.where(np.isfinite(limits), limits, max_joint_speed), max_joint_speed)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(self._scale),), dtype=np.float32)

        n_features, n_valid = (8, 1) if self._task == "stereo" else (4 * self._markers, self._markers)
        parts: dict[str, spaces.Space] = {}
        if "features" in self._keys:
            parts["features"] = spaces.Box(-np.inf, np.inf, shape=(n_features,), dtype=np.float32)
        if "features_valid" in self._keys:
            parts["features_valid"] = spaces.MultiBinary(n_valid)
        if "joints" in self._keys:
            parts["joints"] = spaces.Box(-np.inf, np.inf, shape=(2 * dof,), dtype=np.float32)
        if "images" in self._keys:
            parts["images"] = spaces.Dict(
                {c: spaces.Box(0, 255, shape=tuple(layout["image_shapes"][c]), dtype=np.uint8) for c in self._cameras}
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
        info = {
            "t": o["t"],
            "true_error": dict(o["true_error"]),
            "status": o["status"],
            "detail": o["detail"],
        }
        # Absent rather than None (or NaN, which breaks equality checks) when
        # there is none: a vector env batches a key with a mask of the envs
        # that have it, and a key that is None in one env and an array in
        # another cannot be batched.
        if not np.isnan(o["image_error_px"]):
            info["image_error_px"] = o["image_error_px"]
        for key in ("law_twist", "resolve"):
            if o[key] is not None:
                info[key] = o[key]
        return info

    def _reward(self, o: dict) -> float:
        e = o["true_error"]
        return -float(e["position_m"] + self._rotation_weight * e["rotation_rad"])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Rebuilds the cell (t = 0) and returns ``(observation, info)``.
        ``seed`` becomes the scenario's seed (and seeds ``np_random``) for
        this and later resets; ``options={"overrides": {...}}`` adds scenario
        overrides, which later resets keep."""
        super().reset(seed=seed)
        overrides = (options or {}).get("overrides")
        images = self._images
        if self._cell is None and overrides is None:
            self._cell = _servocell.Cell(self._scenario, self._overrides, seed=seed, render=self._rendered)
            o = self._cell.observation(images)
        else:
            o = self.cell.reset(seed=seed, overrides=overrides, images=images)
        if self._start_noise_rad > 0:
            joints = self._cell.joints
            n = self._start_noise_rad
            q = np.clip(o["q"] + self.np_random.uniform(-n, n, size=len(o["q"])), joints["lower"], joints["upper"])
            o = self._cell.set_state(q, images=images)
        self._last = o
        self._needs_reset = False
        return self._observe(o), self._info(o)

    def step(self, action):
        """One camera period with ``action`` (clipped to [-1, 1] and scaled):
        returns ``(observation, reward, terminated, truncated, info)``.
        Raises RuntimeError before ``reset`` and after an episode ended."""
        self._check_steppable()
        command = self._command(action)
        images = self._images
        if self._action_kind == "twist":
            o = self._cell.step(twist=command, frame=self._frame, images=images)
        else:
            o = self._cell.step(joint_velocities=command, images=images)
        return self._stepped(o)

    def save_state(self) -> tuple:
        """A copy of the env's state: its cell's (``Cell.save``, to the bit)
        and where the episode is. ``restore_state`` puts it back. Raises
        RuntimeError before ``reset``."""
        if self._last is None:
            raise RuntimeError("call reset() before save_state()")
        return (self.cell.save(), self._last, self._needs_reset)

    def restore_state(self, state: tuple):
        """Puts the env back as ``save_state`` saved it (from this env or
        another of the same scenario and arguments) and returns the
        ``(observation, info)`` it had then; the steps after are those after
        the save. ``np_random`` is not part of it."""
        cell_state, last, needs_reset = _saved(state, 3, "VisualServoEnv")
        self.cell.restore(cell_state, images=self._images)
        self._last = last
        self._needs_reset = needs_reset
        return self._observe(last), self._info(last)

    def _check_steppable(self) -> None:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ended)")

    # The action, clipped to [-1, 1] and scaled into the cell's units.
    def _command(self, action) -> np.ndarray:
        return np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0) * self._scale

    # The step's result from the cell's observation after it.
    def _stepped(self, o: dict):
        self._last = o
        terminated = bool(o["converged"])
        truncated = bool(o["t"] >= self._max_time_s - 1e-9) and not terminated
        if terminated or truncated:
            self._needs_reset = True
        return self._observe(o), self._reward(o), terminated, truncated, self._info(o)

    def render(self):
        """With ``render_mode="rgb_array"``: the first observed camera's last
        frame as a (H, W, 3) uint8 RGB array (a copy); else None."""
        if self.render_mode != "rgb_array" or self._last is None:
            return None
        return np.ascontiguousarray(self._last["images"][self._cameras[0]][..., :3])

    @property
    def cell(self) -> "_servocell.Cell":
        """The underlying cell (its cameras(), joints, scenario...), built
        here if no reset has built it yet."""
        if self._cell is None:
            self._cell = _servocell.Cell(self._scenario, self._overrides, render=self._rendered)
        return self._cell


class VisualServoVectorEnv(VectorEnv):
    """``num_envs`` cells of one scenario, stepped together in Rust threads
    (one call, the GIL released: ``servocell.step_cells``), with batched
    observations: each key of ``VisualServoEnv``'s observation gains a
    leading axis of ``num_envs`` (images: (N, H, W, 4) uint8 per camera).
    ``gymnasium.make_vec("servocell/VisualServo-v0", num_envs=N, ...)``
    builds it (the env's vector entry point); the keyword arguments are
    ``VisualServoEnv``'s.

    It is ``SyncVectorEnv`` over ``VisualServoEnv`` bit for bit (the test
    suite checks it), autoreset included: Gymnasium 1.x's next-step mode
    (``AutoresetMode.NEXT_STEP``): the step after an episode ends resets
    that cell (its action ignored, reward 0, not terminated, not truncated,
    the reset's info). ``reset(seed=s)`` seeds cell i with ``s + i`` (a list
    gives one seed per cell); ``options={"reset_mask": mask}`` resets only
    the cells where ``mask`` (a bool array (N,)) is True.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, scenario: Optional[str] = None, overrides: Any = None, **kwargs: Any) -> None:
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: expected an int >= 1")
        self.num_envs = int(num_envs)
        self.envs = [VisualServoEnv(scenario, overrides, **kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)

    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        """Resets the cells (all, or those of ``options["reset_mask"]``) and
        returns the batched ``(observations, infos)``."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for num_envs = {self.num_envs}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=np.bool_)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,) and mask.any()):
            raise ValueError(f"options['reset_mask']: expected a bool array of shape ({self.num_envs},) with a True, got {mask!r}")
        if not hasattr(self, "_observations"):
            if not mask.all():
                raise ValueError("options['reset_mask']: the first reset resets every cell")
            self._observations = [None] * self.num_envs
        infos: dict = {}
        for i in np.flatnonzero(mask):
            self._observations[i], info = self.envs[i].reset(seed=seeds[i], options=options or None)
            infos = self._add_info(infos, info, i)
            self._autoreset[i] = False
        return self._batched(), infos

    def save_state(self) -> tuple:
        """A copy of every cell's state (``VisualServoEnv.save_state``) and
        of which cells reset at the next step. Raises RuntimeError before
        ``reset``."""
        if not hasattr(self, "_observations"):
            raise RuntimeError("call reset() before save_state()")
        return (tuple(env.save_state() for env in self.envs), self._autoreset.copy(), list(self._observations))

    def restore_state(self, state: tuple):
        """Puts every cell back as ``save_state`` saved it (from this vector
        env or another of the same scenario, arguments and ``num_envs``) and
        returns the batched ``(observations, infos)`` of then; the steps
        after are those after the save. All or nothing: when a cell's state
        does not fit its cell, the cells restored before it are put back as
        they were and the error is raised."""
        states, autoreset, observations = _saved(state, 3, "VisualServoVectorEnv")
        if len(states) != self.num_envs:
            raise ValueError(f"restore_state: a state of {len(states)} cells for num_envs = {self.num_envs}")
        before = self.save_state() if hasattr(self, "_observations") else None
        infos: dict = {}
        for i, (env, env_state) in enumerate(zip(self.envs, states)):
            try:
                _, info = env.restore_state(env_state)
            except Exception:
                if before is not None:
                    for back, back_state in zip(self.envs[:i], before[0]):
                        back.restore_state(back_state)
                raise
            infos = self._add_info(infos, info, i)
        self._autoreset = autoreset.copy()
        self._observations = list(observations)
        return self._batched(), infos

    def step(self, actions):
        """One camera period for every cell (the cells that ended an episode
        on the previous step are reset instead): returns the batched
        ``(observations, rewards, terminations, truncations, infos)``."""
        actions = np.asarray(actions)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions: expected shape {self.action_space.shape}, got {actions.shape}")
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminations = np.zeros(self.num_envs, dtype=np.bool_)
        truncations = np.zeros(self.num_envs, dtype=np.bool_)
        stepping = [i for i in range(self.num_envs) if not self._autoreset[i]]
        for i in stepping:
            self.envs[i]._check_steppable()
        first = self.envs[0]
        _servocell.step_cells(
            [self.envs[i]._cell for i in stepping],
            [self.envs[i]._command(actions[i]) for i in stepping],
            kind=first._action_kind,
            frame=first._frame,
        )
        infos: dict = {}
        for i in range(self.num_envs):
            env = self.envs[i]
            if self._autoreset[i]:
                self._observations[i], info = env.reset()
            else:
                o = env._cell.observation(env._images)
                self._observations[i], rewards[i], terminations[i], truncations[i], info = env._stepped(o)
            infos = self._add_info(infos, info, i)
        self._autoreset = terminations | truncations
        return self._batched(), rewards, terminations, truncations, infos

    def _batched(self):
        return concatenate(self.single_observation_space, self._observations, create_empty_array(self.single_observation_space, self.num_envs))

    def render(self):
        """Every cell's ``render()``, as ``SyncVectorEnv`` gives them."""
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
