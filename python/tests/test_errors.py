"""Errors become Python exceptions with servocell's message; nothing crashes."""

import subprocess
import sys

import numpy as np
import pytest

import servocell
from conftest import ASSETS


def test_a_bad_key_raises_a_value_error_naming_it():
    with pytest.raises(ValueError, match="unknown field `nope`") as caught:
        servocell.Cell(overrides={"stereo.nope": 1})
    assert isinstance(caught.value, servocell.ScenarioError)
    with pytest.raises(servocell.ScenarioError, match=r"stereo.error_angle_deg = -500: must be between"):
        servocell.load_scenario(overrides=["stereo.error_angle_deg=-500"])
    with pytest.raises(servocell.ScenarioError, match="stereo.law"):
        servocell.run(overrides={"stereo.law": "no-such-law"}, out="/nonexistent/never-written")
    with pytest.raises(FileNotFoundError, match="cannot read"):
        servocell.Cell("/nonexistent/scenario.toml")
    with pytest.raises(TypeError):
        servocell.Cell(overrides={"stereo.error_angle_deg": object()})


def test_a_bad_key_does_not_crash_the_interpreter():
    code = (
        "import servocell\n"
        "for bad in ({'nope': 1}, ['stereo.error_angle_deg=abc'], {'task.duration_s': -1}, ['no-equals-sign']):\n"
        "    try:\n"
        "        servocell.Cell(overrides=bad)\n"
        "    except ValueError as e:\n"
        "        print('raised', type(e).__name__)\n"
        "print('alive')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("raised ScenarioError") == 4 and done.stdout.endswith("alive\n")


def test_bad_actions_raise():
    cell = servocell.Cell(overrides={"runtime.frame_stride": 0})
    with pytest.raises(ValueError, match="expected 6 values"):
        cell.step(twist=np.zeros(5))
    with pytest.raises(ValueError, match="not both"):
        cell.step(twist=np.zeros(6), joint_velocities=np.zeros(cell.dof))
    with pytest.raises(ValueError, match="not finite"):
        cell.step(joint_velocities=[np.nan] * cell.dof)
    with pytest.raises(ValueError, match="frame"):
        cell.step(twist=np.zeros(6), frame="camera")
    assert cell.step()["t"] == pytest.approx(cell.period, abs=1e-3)


def test_a_negative_count_or_seed_names_its_argument():
    cell = servocell.Cell(overrides={"runtime.frame_stride": 0})
    with pytest.raises(ValueError, match="^n must be a whole number"):
        cell.step_many(-1)
    for sweep, argument in (
        (servocell.sweep_stereo, "points"),
        (servocell.sweep_stereo_offset, "directions"),
        (servocell.sweep_stereo_physics, "starts"),
        (servocell.sweep_eye_in_hand, "trials"),
        (servocell.sweep_eye_in_hand, "seed"),
    ):
        with pytest.raises(ValueError, match=f"^{argument} must be a whole number"):
            sweep(**{argument: -1})
    for call in (
        lambda: servocell.Cell(seed=-1),
        lambda: cell.reset(seed=-1),
        lambda: servocell.load_scenario(seed=-1),
    ):
        with pytest.raises(ValueError, match="^seed must be a whole number from 0 to 18446744073709551615, not -1"):
            call()
    # A value that is not a whole number at all is PyO3's TypeError, with a
    # note naming the argument (shown under the traceback).
    for call, argument in (
        (lambda: servocell.Cell(seed=1.5), "seed"),
        (lambda: cell.reset(seed="1"), "seed"),
        (lambda: cell.step_many(2.0), "n"),
        (lambda: servocell.sweep_stereo(points=1.5), "points"),
    ):
        with pytest.raises(TypeError) as raised:
            call()
        assert f"while processing '{argument}'" in getattr(raised.value, "__notes__", []), raised.value


def test_ctrl_c_during_a_run_raises_keyboard_interrupt(tmp_path):
    # Ctrl-C once the run is in its loop, never after a fixed time: the
    # animation writer opens its temporary file when the first frame set
    # reaches it. The 120 s deadline only bounds a hang.
    code = (
        "import os, pathlib, signal, sys, threading, time, json, servocell\n"
        # Python's own Ctrl-C handler, even when the tests run in a
        # background job (which starts with SIGINT ignored, and Python then
        # installs none).
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"out = pathlib.Path({str(tmp_path)!r})\n"
        "def interrupt_once_running():\n"
        "    deadline = time.monotonic() + 120\n"
        "    while not any(out.glob('.animation.gif.*.tmp')):\n"
        "        if time.monotonic() > deadline:\n"
        "            print('timed out waiting for the run to start its animation', file=sys.stderr, flush=True)\n"
        "            os._exit(3)\n"
        "        time.sleep(0.01)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "threading.Thread(target=interrupt_once_running, daemon=True).start()\n"
        "try:\n"
        f"    servocell.run({str(ASSETS / 'stereo.toml')!r}, ['runtime.frame_stride=0', 'runtime.animation_stride=3', 'task.settle_s=0', 'task.duration_s=600'], out=out)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', json.load(open(out / 'summary.json'))['interrupted'])\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "interrupted True"
