"""The Gymnasium environment: the checker, the vector API, reward and termination."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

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


def test_reward_is_the_negative_true_error_and_convergence_terminates():
    env = VisualServoEnv(ASSETS / "stereo.toml", {"runtime.frame_stride": 0}, max_linear=1.0)
    obs, info = env.reset()
    for _ in range(600):
        action = info["law_twist"] if info["law_twist"] is not None else np.zeros(6)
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
