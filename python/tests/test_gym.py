"""The Gymnasium environment: the checker, the vector API, reward and termination."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import servocell
from servocell.gym import VisualServoEnv
from conftest import ASSETS


def test_the_registered_env_passes_the_checker():
    env = gym.make(servocell.ENV_ID, overrides={"runtime.frame_stride": 0})
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_wrist_images_and_joint_actions_pass_the_checker():
    env = VisualServoEnv(
        ASSETS / "wrist.toml", {"runtime.frame_stride": 0},
        observation=("features", "features_valid", "joints", "images"), action="joints", render_mode="rgb_array",
    )
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs["images"]["wrist"].shape == (480, 640, 4) and obs["features_valid"].sum() == 16
    assert env.render().shape == (480, 640, 3)


def test_the_vector_api():
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(servocell.ENV_ID, overrides={"runtime.frame_stride": 0}) for _ in range(2)])
    obs, info = envs.reset(seed=[1, 2])
    assert obs["features"].shape == (2, 8)
    for _ in range(3):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.shape == (2,) and np.all(reward < 0)
    envs.close()


# Both run in a fresh interpreter: this one has rendered already, and a hang
# must fail the test (the timeout) rather than stall the suite.
FORKED_WORKERS = """
import gymnasium as gym, numpy as np
from servocell.gym import VisualServoEnv
make = lambda: VisualServoEnv("stereo", {"runtime.frame_stride": 0})
envs = gym.vector.AsyncVectorEnv([make, make], context="fork")
obs, _ = envs.reset(seed=[1, 2])
obs, reward, *_ = envs.step(np.zeros((2, 6), np.float32))
print(obs["features"].shape, reward.shape, bool(np.all(obs["features"] != 0)))
envs.close()
"""

FORK_AFTER_RENDERING = """
import os, servocell
cell = servocell.Cell("stereo", {"runtime.frame_stride": 0})
pid = os.fork()
if pid == 0:
    for what, build in (("new", lambda: servocell.Cell("stereo")), ("inherited", lambda: cell.step())):
        try:
            build()
            print(what, "rendered")
        except servocell.ServocellError as e:
            print(what, "refused:", e)
    os._exit(0)
os.waitpid(pid, 0)
cell.step()
print("parent still steps")
"""


def run_python(script: str) -> str:
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180, check=True).stdout


def test_async_vector_env_forks_its_workers():
    # The env renders nothing until reset, so the env AsyncVectorEnv builds in
    # the parent to read the spaces leaves the forked workers free to render.
    assert run_python(FORKED_WORKERS).split() == ["(2,", "8)", "(2,)", "True"]


def test_a_process_forked_after_rendering_is_refused_with_the_fix():
    out = run_python(FORK_AFTER_RENDERING).splitlines()
    assert out[0].startswith("new refused:") and "'spawn'" in out[0], out
    assert out[1].startswith("inherited refused:") and "'spawn'" in out[1], out
    assert out[2] == "parent still steps"


def test_describe_is_the_built_cell():
    for name in ("stereo", "wrist"):
        layout = servocell.describe(name)
        cell = servocell.Cell(name, {"runtime.frame_stride": 0})
        assert layout["task"] == cell.task and layout["dof"] == cell.dof
        assert layout["camera_names"] == cell.camera_names and layout["period"] == cell.period
        assert {c: a.shape for c, a in cell.images().items()} == layout["image_shapes"]
        assert np.array_equal(layout["joints"]["velocity"], cell.joints["velocity"])


def test_reward_is_the_negative_true_error_and_convergence_terminates():
    env = VisualServoEnv(ASSETS / "stereo.toml", {"runtime.frame_stride": 0}, max_linear=1.0)
    obs, info = env.reset()
    for _ in range(600):
        action = info.get("law_twist", np.zeros(6))
        obs, reward, terminated, truncated, info = env.step(np.asarray(action) / 1.0)
        assert reward == -info["true_error"]["position_m"]
        if terminated or truncated:
            break
    assert terminated and not truncated and -reward < 0.01


def test_timeout_truncates():
    env = VisualServoEnv(overrides={"task.duration_s": 0.2})
    env.reset()
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step(np.zeros(6, dtype=np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and steps == 6


def test_the_native_vector_env_is_sync_vector_env_bit_for_bit():
    # The cells stepped together in Rust threads against SyncVectorEnv of the
    # single env: the same observations, rewards, ends and infos, through
    # next-step autoreset (episodes of 0.3 s, 9 steps), a masked reset and
    # image observations of the task's cameras.
    kwargs = dict(
        scenario="stereo", overrides={"runtime.frame_stride": 0}, max_time_s=0.3,
        observation=("features", "features_valid", "joints", "images"),
    )
    native = gym.make_vec(servocell.ENV_ID, num_envs=3, **kwargs)
    assert isinstance(native.unwrapped, servocell.gym.VisualServoVectorEnv)
    assert native.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    sync = gym.vector.SyncVectorEnv([lambda: VisualServoEnv(**kwargs) for _ in range(3)])
    assert native.observation_space == sync.observation_space and native.action_space == sync.action_space
    results = [env.reset(seed=5) for env in (native, sync)]
    native.action_space.seed(1)
    ends = 0
    for step in range(24):
        actions = native.action_space.sample()
        if step == 13:
            mask = np.array([False, True, False])
            results = [env.reset(seed=[None, 9, None], options={"reset_mask": mask}) for env in (native, sync)]
        else:
            results = [env.step(actions) for env in (native, sync)]
            ends += int(results[0][2].sum() + results[0][3].sum())
        (a, *rest_a), (b, *rest_b) = results
        assert native.observation_space.contains(a)
        assert data_equivalence(a, b, exact=True), step
        assert data_equivalence(rest_a, rest_b, exact=True), step
    assert ends >= 6, "the episodes ended, and the cells were reset, during the test"
    native.close()
    sync.close()


def test_the_vector_env_refuses_bad_input():
    envs = servocell.gym.VisualServoVectorEnv(2, "stereo", {"runtime.frame_stride": 0})
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 6\), got \(6,\)"):
        envs.step(np.zeros(6))
    with pytest.raises(ValueError, match="3 seeds for num_envs = 2"):
        envs.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    with pytest.raises(ValueError, match="num_envs = 0"):
        servocell.gym.VisualServoVectorEnv(0)
    cell = servocell.Cell("stereo")
    with pytest.raises(ValueError, match="cell 1 is in the list twice"):
        servocell.step_cells([cell, cell], [np.zeros(6)] * 2)
    with pytest.raises(ValueError, match="actions: 1 for 2 cells"):
        servocell.step_cells([cell, servocell.Cell("stereo")], [np.zeros(6)])


def test_seeds_randomise_the_start_when_asked():
    env = VisualServoEnv("stereo", {"runtime.frame_stride": 0}, start_noise_rad=0.2)
    start = servocell.Cell("stereo").observation()["q"]
    first = [env.reset(seed=s)[0]["joints"][:6] for s in (1, 2, 1)]
    assert np.array_equal(first[0], first[2]) and not np.array_equal(first[0], first[1])
    assert np.all(np.abs(first[0] - start) <= 0.2 + 1e-6) and np.any(np.abs(first[0] - start) > 0.01)
    plain = VisualServoEnv("stereo", {"runtime.frame_stride": 0})
    assert np.allclose(plain.reset(seed=1)[0]["joints"][:6], start, atol=1e-6)
    envs = gym.make_vec(servocell.ENV_ID, num_envs=2, overrides={"runtime.frame_stride": 0}, start_noise_rad=0.2)
    obs, _ = envs.reset(seed=3)
    assert not np.array_equal(obs["joints"][0], obs["joints"][1])
    with pytest.raises(ValueError, match="start_noise_rad = -1"):
        VisualServoEnv(start_noise_rad=-1)


def test_projected_features_are_asked_for_by_name_and_pass_the_checker():
    detected = VisualServoEnv("wrist", {"runtime.frame_stride": 0})
    projected = VisualServoEnv("wrist", {"runtime.frame_stride": 0}, features="projected")
    check_env(projected, skip_render_check=True)
    a, _ = detected.reset(seed=1)
    b, _ = projected.reset(seed=1)
    assert projected.cell.scenario["runtime"]["features"] == "projected"
    assert detected.cell.scenario["runtime"]["features"] == "detected"
    # The same points, to the centroids' shading and perspective offsets.
    assert np.abs(a["features"] - b["features"]).max() < 0.3
    assert (a["features_valid"] == b["features_valid"]).all()
    with pytest.raises(ValueError, match="features = 'rendered': expected None, 'detected' or 'projected'"):
        VisualServoEnv("wrist", features="rendered")
    # Given, it replaces the scenario's; not given, the scenario's holds.
    assert VisualServoEnv("wrist", {"runtime.features": "projected"}, features="detected").cell.scenario["runtime"]["features"] == "detected"
    assert VisualServoEnv("wrist", 'runtime.features="projected"').cell.scenario["runtime"]["features"] == "projected"
    assert VisualServoEnv("wrist", "runtime.frame_stride=0", features="projected").cell.scenario["runtime"]["features"] == "projected"
    with pytest.raises(servocell.ScenarioError, match="faults.pixel_noise_std.*projected"):
        VisualServoEnv("stereo", ["faults.pixel_noise_std=2"], features="projected")
    with pytest.raises(servocell.ScenarioError, match=r"cameras\[0\]\.sensor.*projected"):
        VisualServoEnv("stereo", ["cameras.0.sensor={}"], features="projected")


def test_an_env_restored_steps_on_as_it_did_from_its_save():
    env = VisualServoEnv("stereo", {"runtime.frame_stride": 0, "faults.feature_noise_px": 0.3})
    with pytest.raises(RuntimeError, match="reset"):
        env.save_state()
    env.reset(seed=2)
    action = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0], dtype=np.float32)
    for _ in range(5):
        env.step(action)
    state = env.save_state()
    for bad in (None, (1, 2), [state]):
        with pytest.raises(TypeError, match=r"expected a state from VisualServoEnv\.save_state\(\)"):
            env.restore_state(bad)
    after = [env.step(action) for _ in range(5)]
    other = VisualServoEnv("stereo", {"runtime.frame_stride": 0, "faults.feature_noise_px": 0.3})
    other.reset(seed=2)
    for e in (env, other):
        e.restore_state(state)
        for a, b in zip([e.step(action) for _ in range(5)], after):
            assert data_equivalence(a, b, exact=True)


def test_a_vector_env_restored_steps_on_as_it_did_from_its_save():
    make = lambda: servocell.gym.VisualServoVectorEnv(2, "stereo", {"runtime.frame_stride": 0}, max_time_s=0.4)
    envs = make()
    with pytest.raises(RuntimeError, match="reset"):
        envs.save_state()
    envs.reset(seed=4)
    actions = np.tile(np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0], dtype=np.float32), (2, 1))
    for _ in range(3):
        envs.step(actions)
    state = envs.save_state()
    # Past the truncation at 0.4 s: the autoreset is part of what is compared.
    after = [envs.step(actions) for _ in range(12)]
    other = make()
    other.reset(seed=4)
    with pytest.raises(ValueError, match="a state of 2 cells for num_envs = 3"):
        servocell.gym.VisualServoVectorEnv(3, "stereo").restore_state(state)
    for e in (envs, other):
        e.restore_state(state)
        for a, b in zip([e.step(actions) for _ in range(12)], after):
            assert data_equivalence(a, b, exact=True)
    # All or nothing: a state whose second cell is of another scenario
    # leaves the first cell where it was, not where the state had it.
    wrist = servocell.gym.VisualServoEnv("wrist", {"runtime.frame_stride": 0})
    wrist.reset(seed=0)
    mixed = (state[0][:1] + (wrist.save_state(),), state[1], state[2])
    now = other.envs[0].cell.observation(images=False)
    assert not np.array_equal(now["q"], state[0][0][1]["q"])
    with pytest.raises(ValueError, match="another scenario"):
        other.restore_state(mixed)
    kept = other.envs[0].cell.observation(images=False)
    assert kept["t"] == now["t"] and np.array_equal(kept["q"], now["q"])
