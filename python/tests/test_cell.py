"""Stepping a cell: zero-copy images, features, joints, TRUE errors, cameras, building blocks."""

import numpy as np
import pytest

import servocell
from conftest import ASSETS


@pytest.fixture(scope="module")
def cell():
    return servocell.Cell(ASSETS / "stereo.toml", {"runtime.frame_stride": 0}, seed=1)


def test_images_are_read_only_views_of_the_frames(cell):
    obs = cell.reset()
    assert set(obs["images"]) == set(cell.camera_names) == {"stereo_left", "stereo_right", "wrist"}
    image = obs["images"]["stereo_left"]
    assert image.shape == (480, 640, 4) and image.dtype == np.uint8
    assert not image.flags.writeable and not image.flags.owndata
    assert isinstance(image.base, servocell.FrameBuffer)
    assert image.base.stride_bytes == image.strides[0] == 2560
    assert image[..., 3].min() == 255  # opaque RGBA
    # A width whose rows are padded: a strided view, still no copy.
    padded = servocell.Cell(overrides={"cameras.0.intrinsics.width": 100, "cameras.0.intrinsics.height": 80, "runtime.frame_stride": 0})
    small = padded.images()["stereo_left"]
    assert small.shape == (80, 100, 4) and small.strides == (512, 4, 1) and not small.flags.c_contiguous


def test_an_image_held_from_a_step_stays_as_it_was_while_the_cell_steps_on(cell):
    # The cell renders into the buffers of frames no array holds any more;
    # a frame an array still views is never drawn over.
    obs = cell.reset()
    held = {name: image for name, image in obs["images"].items()}
    copies = {name: image.copy() for name, image in held.items()}
    for _ in range(4):
        obs = cell.step(twist=obs["law_twist"], frame="world")
    for name in held:
        assert np.array_equal(held[name], copies[name]), name
    assert not np.array_equal(obs["images"]["stereo_left"], copies["stereo_left"])
    del held, copies
    for _ in range(3):
        obs = cell.step(twist=obs["law_twist"], frame="world")
        assert obs["images"]["stereo_left"][..., 3].min() == 255


def test_a_twist_step_moves_the_marker_towards_the_target(cell):
    obs = cell.reset()
    start = obs["true_error"]["position_m"]
    assert obs["t"] == 0.0 and obs["features"] is not None and obs["status"] == "servoing"
    assert set(obs["by_camera"]) == {"stereo_left", "stereo_right"}
    for _ in range(30):
        obs = cell.step(twist=obs["law_twist"], frame="world")
    assert obs["t"] == pytest.approx(1.0, abs=1e-9)
    assert obs["true_error"]["position_m"] < 0.5 * start
    assert obs["resolve"]["statuses"][0]["status"] in ("no_warning", "scaled_for_velocity_limit")
    assert obs["q"].shape == obs["q_dot"].shape == (cell.dof,)
    dt = cell.step_many(3, joint_velocities=np.zeros(cell.dof))
    assert dt > 0 and cell.t == pytest.approx(1.1, abs=1e-9)


def test_cameras_true_and_believed(cell):
    cams = cell.cameras()
    for kind in ("true", "believed"):
        for name in ("stereo_left", "stereo_right", "wrist"):
            cam = cams[kind][name]
            assert cam["K"].shape == (3, 3) and cam["world_from_camera"].shape == (4, 4)
            assert np.all(cam["distortion"] == 0)
    # Believed stereo cameras are rotated (stereo.error_angle_deg = 11), same centres.
    t, b = cams["true"]["stereo_left"]["world_from_camera"], cams["believed"]["stereo_left"]["world_from_camera"]
    angle = np.degrees(np.arccos((np.trace(t[:3, :3].T @ b[:3, :3]) - 1) / 2))
    assert angle == pytest.approx(11.0, abs=1e-6) and np.allclose(t[:3, 3], b[:3, 3])


def test_kim_blocks_and_triangulation(cell):
    true = cell.cameras()["true"]
    rig = [true["stereo_left"], true["stereo_right"]]
    point = np.array([0.05, 0.6, 0.55])
    theta = servocell.kim_g(rig, point)
    assert np.allclose(servocell.triangulate(rig, theta), point)
    A, b = servocell.kim_a(rig, theta), servocell.kim_b(rig, theta)
    assert np.allclose(A @ point, b)
    Dg = servocell.kim_dg(rig, point)
    step = np.array([1e-6, -2e-6, 1e-6])
    assert np.allclose(servocell.kim_g(rig, point + step) - theta, Dg @ step, atol=1e-6)
    # The features the task measured triangulate near the true marker.
    obs = cell.reset()
    assert np.linalg.norm(servocell.triangulate(rig, obs["features"]["image"]) - servocell.triangulate(rig, obs["features"]["target"])) == pytest.approx(obs["true_error"]["position_m"], abs=5e-3)


def test_interaction_matrix_two_view_and_resolution(cell):
    L = servocell.point_interaction_matrix(np.array([[0.1, -0.2], [0.0, 0.0]]), 2.0)
    assert L.shape == (4, 6)
    assert np.allclose(L[0], [-0.5, 0, 0.05, -0.02, -1.01, -0.2])
    rng = np.random.default_rng(1)
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    points = rng.uniform([-0.3, -0.3, 1.0], [0.3, 0.3, 1.6], size=(12, 3))
    px = (points / points[:, 2:]) @ K.T
    same = servocell.two_view(px[:, :2], px[:, :2], K)
    assert np.allclose(same["rotation"], np.eye(3), atol=1e-9) and np.allclose(same["depth_ratios"], 1)
    with pytest.raises(ValueError):
        servocell.two_view(px[:3, :2], px[:3, :2], K)
    # A rotation and a translation seen with believed intrinsics 30 % off:
    # the resection's ratios (with the believed depths) are exact, the
    # two-view estimate's are biased.
    angle = 0.5
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    moved = points @ R.T + [0.1, -0.05, 0.2]
    current = (moved / moved[:, 2:]) @ K.T
    K_believed = K @ np.diag([1.3, 0.8, 1.0])
    truth = moved[:, 2] / points[:, 2]
    resected = servocell.two_view(current[:, :2], px[:, :2], K_believed, reference_depths=1.2 * points[:, 2])
    assert resected["estimate"] == "resection"
    assert np.linalg.norm(resected["theta_u"]) == pytest.approx(angle, abs=1e-9)
    assert np.allclose(resected["depth_ratios"], truth, rtol=1e-8)
    two_view = servocell.two_view(current[:, :2], px[:, :2], K_believed)
    assert two_view["estimate"] == "two-view"
    assert np.max(np.abs(np.log(two_view["depth_ratios"] / truth))) > 0.01
    with pytest.raises(ValueError):
        servocell.two_view(current[:, :2], px[:, :2], K, reference_depths=points[:5, 2])
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.1, 0.0]
    v = np.array([0.1, 0, 0, 0, 0, 0.3])
    assert np.allclose(servocell.camera_twist(pose, servocell.effector_twist(pose, v)), v)
    resolved = servocell.resolve_twist(cell, [0.01, 0, 0, 0, 0, 0])
    assert resolved["velocities"].shape == (cell.dof,) and resolved["statuses"][0]["status"] == "no_warning"
    assert not resolved["halted"] and resolved["condition_number"] > 1


def test_wrist_cell_features_and_belief():
    cell = servocell.Cell(ASSETS / "wrist.toml", {"runtime.frame_stride": 0})
    obs = cell.observation()
    f, b = obs["features"], obs["belief"]
    assert cell.task == "eye-in-hand" and len(f["ids"]) == 16
    assert f["current_px"].shape == f["reference_px"].shape == (16, 2)
    assert b["K"].shape == (3, 3) and b["reference_depths_m"].shape == (16,)
    believed = cell.cameras()["believed"]["wrist"]
    assert np.allclose(believed["K"], b["K"]) and np.allclose(believed["effector_from_camera"], b["effector_from_camera"])
    obs = cell.step(twist=obs["law_twist"], frame=obs["law_frame"])
    assert obs["law_frame"] == "effector" and obs["status"] == "servoing"


def test_the_wrist_cell_reads_the_corners_of_apriltags():
    tags = {"object.tags.family": "tag36h11", "object.markers": 4, "object.min_separation_m": 0.1, "eye_in_hand.reference_point": 0}
    cell = servocell.Cell(ASSETS / "wrist.toml", {"runtime.frame_stride": 0, **tags})
    obs = cell.observation()
    f = obs["features"]
    assert len(f["ids"]) == 16 and f["current_px"].shape == f["reference_px"].shape == (16, 2)
    assert obs["belief"]["reference_depths_m"].shape == (16,)
    obs = cell.step(twist=obs["law_twist"], frame=obs["law_frame"])
    assert obs["status"] == "servoing"


def test_the_stubs_name_what_the_extension_has():
    import ast
    import pathlib

    stub = ast.parse((pathlib.Path(servocell.__file__).parent / "_servocell.pyi").read_text())
    functions = {n.name for n in stub.body if isinstance(n, ast.FunctionDef)}
    classes = {
        n.name: n for n in stub.body
        if isinstance(n, ast.ClassDef) and not any(getattr(b, "id", "") == "TypedDict" for b in n.bases)
    }
    for name in functions | set(classes):
        assert hasattr(servocell._servocell, name), name
    for name in ("Cell", "FrameBuffer"):
        members = {n.name for n in classes[name].body if isinstance(n, ast.FunctionDef)} - {"__init__"}
        for member in members:
            assert hasattr(getattr(servocell, name), member), f"{name}.{member}"
    assert (pathlib.Path(servocell.__file__).parent / "py.typed").is_file()
    assert servocell.Cell.step.__doc__ and servocell.run.__doc__


def test_a_cell_that_renders_only_what_its_task_needs_sees_the_same():
    # render=[]: the task's cameras only, in the windows its perception looks
    # at (runtime.readout), as `servocell run` reads them; every camera whole
    # by default. The features, the law and the arm must be the same bit for
    # bit, through acquisition and tracking, on both tasks.
    for name in ("stereo", "wrist"):
        whole = servocell.Cell(name, {"runtime.frame_stride": 0})
        lean = servocell.Cell(name, {"runtime.frame_stride": 0}, render=[])
        left = servocell.Cell(name, {"runtime.frame_stride": 0}, render=["stereo_left"])
        for _ in range(20):
            a, b, c = (cell.observation() for cell in (whole, lean, left))
            for key in ("q", "q_dot", "law_twist"):
                assert np.array_equal(a[key], b[key]) and np.array_equal(a[key], c[key]), (name, key)
            assert a["image_error_px"] == b["image_error_px"] == c["image_error_px"]
            assert sorted(a["images"]) == whole.camera_names and b["images"] == {}
            assert list(c["images"]) == ["stereo_left"]
            assert np.array_equal(a["images"]["stereo_left"], c["images"]["stereo_left"])
            for cell in (whole, lean, left):
                cell.step(twist=a["law_twist"], frame=a["law_frame"])
    with pytest.raises(ValueError, match='render: no camera named "nose" .the cameras: stereo_left, stereo_right, wrist'):
        servocell.Cell("stereo", render=["nose"])


def test_set_state_puts_the_arm_where_asked_and_the_start_state_changes_nothing():
    fresh = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    reset = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    start = reset.observation()
    reset.set_state(start["q"], np.zeros(reset.dof), t=0.0)
    # Set to its own measured start, a cell's arm runs on as a fresh one's, to
    # the rounding of the measured joints (Rapier's f32 coordinates).
    move = np.array([0.3, -0.2, 0.2, 0.0, 0.3, 0.0])
    for _ in range(15):
        a, b = fresh.observation(), reset.observation()
        assert a["t"] == b["t"]
        assert np.allclose(a["q"], b["q"], atol=1e-6) and np.allclose(a["q_dot"], b["q_dot"], atol=1e-4)
        for cell in (fresh, reset):
            cell.step(joint_velocities=move)
    q = start["q"] + np.array([0.1, -0.1, 0.05, 0.0, 0.1, 0.0])
    q_dot = np.array([0.2, 0.0, 0.0, 0.0, 0.0, -0.1])
    there = fresh.set_state(q, q_dot, t=1.0)
    assert there["t"] == 1.0
    assert np.allclose(there["q"], q, atol=1e-6) and np.allclose(there["q_dot"], q_dot, atol=1e-5)
    assert not np.array_equal(there["images"]["stereo_left"], start["images"]["stereo_left"])
    after = fresh.step()  # commanded to rest: the motors brake the moving joints
    assert after["t"] == pytest.approx(1.0 + fresh.period, abs=1.5e-3)
    assert abs(after["q_dot"][0]) < 0.2 and after["q"][0] > q[0]
    upper = fresh.joints["upper"]
    for bad, message in [
        ((q[:5],), r"q: expected 6 values"),
        ((np.full(6, np.nan),), r"q\[0\] = NaN is not finite"),
        ((q, np.full(6, np.inf)), r"q_dot\[0\] = inf is not finite"),
        ((upper + 0.5,), r"q\[0\] = 3\.46.*outside the joint's limits \[-2\.96706, 2\.96706\]"),
    ]:
        with pytest.raises(ValueError, match=message):
            fresh.set_state(*bad)
    with pytest.raises(ValueError, match="t_s = -1: must be finite and at least 0"):
        fresh.set_state(q, t=-1.0)
    with pytest.raises(ValueError, match="t: 1e300 s is past the longest run, 3600 s"):
        fresh.set_state(q, t=1e300)


def _same_observation(a, b, where="observation"):
    """Two observations equal to the bit, every nested array and image."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _same_observation(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same_observation(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    elif isinstance(a, float):
        assert isinstance(b, float) and (a == b or (np.isnan(a) and np.isnan(b))), where
    else:
        assert a == b, where


def test_a_restored_cell_steps_on_as_it_did_from_the_save_and_a_copy_does_too():
    overrides = {"runtime.frame_stride": 0, "faults.drop_probability": 0.1, "faults.feature_noise_px": 0.3,
                 "cameras.0.sensor": {"exposure_s": 0.005}}
    cell = servocell.Cell("stereo", overrides, seed=3)
    obs = cell.observation()
    for _ in range(10):
        obs = cell.step(twist=obs["law_twist"], frame="world")
    state = cell.save()
    assert state.t == pytest.approx(obs["t"]) and repr(state) == f"CellState(t={obs['t']:.4f})"
    at_save = obs

    def go_on(c, first):
        seen, o = [], first
        for _ in range(12):
            o = c.step(twist=o["law_twist"], frame="world")
            seen.append(o)
        return seen

    after = go_on(cell, at_save)
    assert after[-1]["true_error"]["position_m"] < at_save["true_error"]["position_m"]
    # A calibration changed after the save is the state's: a restore undoes it.
    cell.set_calibration_errors({"stereo.error_angle_deg": 9})
    cell.step(twist=after[-1]["law_twist"], frame="world")
    for _ in range(2):
        back = cell.restore(state)
        _same_observation(back, at_save)
        for a, b in zip(go_on(cell, back), after):
            _same_observation(a, b)
    # A copy: another cell of the same scenario, given the state.
    other = servocell.Cell("stereo", overrides, seed=3)
    copied = other.restore(state)
    _same_observation(copied, at_save)
    for a, b in zip(go_on(other, copied), after):
        _same_observation(a, b)
    # Refused, with nothing changed: another scenario, other cameras rendered.
    for elsewhere, message in [
        (servocell.Cell("stereo", {"runtime.frame_stride": 0}), "another scenario"),
        (servocell.Cell("stereo", overrides, seed=3, render=["wrist"]), "renders other cameras"),
    ]:
        before = elsewhere.observation()
        with pytest.raises(ValueError, match=message):
            elsewhere.restore(state)
        assert np.array_equal(elsewhere.observation()["q"], before["q"])


def test_render_shows_any_camera_with_metric_depth():
    cell = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    obs = cell.observation()
    left = cell.render("stereo_left")
    # The cell's own camera at the same instant: the frame perception got.
    assert left["rgba"].shape == (480, 640, 4) and left["depth"].shape == (480, 640)
    assert left["depth"].dtype == np.float32
    assert np.array_equal(left["rgba"], obs["images"]["stereo_left"])
    # The depth at the gripper marker's centre pixel: where that pixel's
    # ray meets the marker (a 2 cm sphere about its centre, triangulated
    # from the TRUE pair's features), to 2 mm (the triangulated centre's own
    # error; the pixel centres are at integer coordinates).
    true = cell.cameras()["true"]
    rig = [true["stereo_left"], true["stereo_right"]]
    marker = servocell.triangulate(rig, obs["features"]["image"])
    world_from_camera = true["stereo_left"]["world_from_camera"]

    def depth_on_marker(world_from_camera, K, pixel):
        centre = (np.linalg.inv(world_from_camera) @ np.append(marker, 1.0))[:3]
        ray = np.linalg.solve(K, np.append(pixel, 1.0))
        ray /= np.linalg.norm(ray)
        along = ray @ centre
        return (along - np.sqrt(along**2 - centre @ centre + 0.02**2)) * ray[2]

    u, v = np.round(obs["features"]["image"][:2])
    K = true["stereo_left"]["K"]
    assert left["depth"][int(v), int(u)] == pytest.approx(depth_on_marker(world_from_camera, K, [u, v]), abs=2e-3)
    # 0 where nothing is drawn: there the image is the background, one
    # colour, but for a few anti-aliased rims (the depth pass has none).
    empty = left["depth"] == 0
    assert 0 < empty.sum() < empty.size
    _, counts = np.unique(left["rgba"][empty].reshape(-1, 4), axis=0, return_counts=True)
    assert counts.max() > empty.sum() - 20
    # Any pose, intrinsics and size: the left camera's own give its image
    # back; a camera moved 10 cm along its x axis, at half the resolution,
    # sees the marker's front where the pinhole model puts it.
    same = cell.render(world_from_camera=world_from_camera, K=true["stereo_left"]["K"], depth=False)
    assert set(same) == {"rgba"} and np.array_equal(same["rgba"], left["rgba"])
    moved = world_from_camera.copy()
    moved[:3, 3] += 0.1 * world_from_camera[:3, 0]
    K_half = true["stereo_left"]["K"] * 0.5
    K_half[2, 2] = 1.0
    small = cell.render(world_from_camera=moved, K=K_half, size=(320, 240))
    assert small["rgba"].shape == (240, 320, 4) and small["depth"].shape == (240, 320)
    x, y, z = (np.linalg.inv(moved) @ np.append(marker, 1.0))[:3]
    u, v = np.round([K_half[0, 0] * x / z + K_half[0, 2], K_half[1, 1] * y / z + K_half[1, 2]])
    assert small["depth"][int(v), int(u)] == pytest.approx(depth_on_marker(moved, K_half, [u, v]), abs=2e-3)
    # The cell is unchanged: it steps on as one that rendered nothing.
    fresh = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    a, b = cell.step(), fresh.step()
    assert a["t"] == b["t"] and np.array_equal(a["features"]["image"], b["features"]["image"])
    assert np.array_equal(a["images"]["stereo_left"], b["images"]["stereo_left"])
    for kwargs, message in [
        ({"camera": "nope"}, r"camera: no camera named \"nope\" in the cell"),
        ({"K": np.eye(2)}, r"K: expected a 3x3 matrix"),
        ({"size": (0, 10)}, r"size or K: .*width"),
        ({"size": (-1, 10)}, r"size: \(-1, 10\): width and height must be 1 to 8192 pixels"),
        ({"size": (100000, 10)}, r"size or K: .*width = 100000"),
        ({"K": np.full((3, 3), np.nan)}, r"K: not every entry is finite"),
        ({"world_from_camera": np.zeros((4, 4))}, r"world_from_camera: the upper-left 3x3 block is not a rotation"),
        ({"world_from_camera": np.diag([-1.0, 1.0, 1.0, 1.0])}, r"world_from_camera: the upper-left 3x3 block is not a rotation"),
        ({"world_from_camera": np.vstack([world_from_camera[:3], [1, 2, 3, 4]])}, r"world_from_camera: the last row is \[1.0, 2.0, 3.0, 4.0\], not \[0, 0, 0, 1\]"),
        ({"K": true["stereo_left"]["K"] * 2}, r"K: expected \[\[fx, skew, cx\], \[0, fy, cy\], \[0, 0, 1\]\], got K\[1, 0\] = 0, K\[2\] = \[0, 0, 2\]"),
    ]:
        with pytest.raises(ValueError, match=message):
            cell.render(**kwargs)
    with pytest.raises(TypeError, match=r"^camera: expected a camera's name \(str\) or None, got int$"):
        cell.render(3)
    # A half turn is a rotation (its symmetric matrix once stalled the
    # re-orthonormalisation): the camera turned about its optical axis sees
    # the same depths, the image turned by 180 degrees about the centre.
    turned = world_from_camera.copy()
    turned[:3, :3] = world_from_camera[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
    K_centred = true["stereo_left"]["K"].copy()
    K_centred[0, 2], K_centred[1, 2] = 319.5, 239.5
    upright = cell.render(world_from_camera=world_from_camera, K=K_centred)["depth"]
    upside_down = cell.render(world_from_camera=turned, K=K_centred)["depth"]
    assert np.mean(np.abs(upside_down[::-1, ::-1] - upright) < 1e-4) > 0.99


def test_render_segments_the_scene_into_its_objects():
    cell = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    obs = cell.observation()
    objects = cell.scene_objects
    assert "floor" in objects and "table" in objects and "card" in objects
    assert sum(name.startswith("link ") for name in objects) >= 6
    left = cell.render("stereo_left", segmentation=True)
    labels = left["segmentation"]
    assert labels.shape == (480, 640) and labels.dtype == np.int32
    assert labels.min() == -1 and labels.max() < len(objects)
    # Exactly the pixels with a depth are labelled.
    assert np.array_equal(labels == -1, left["depth"] == 0)
    # The gripper marker's pixel is the marker's, and so is every pixel of
    # the red blob there (the arm's own red is its links'), but for the
    # anti-aliased rim, whose pixels are half floor: a pixel is labelled by
    # what its centre sees.
    u, v = np.round(obs["features"]["image"][:2]).astype(int)
    assert objects[labels[v, u]] == "marker gripper"
    near = (slice(v - 25, v + 26), slice(u - 25, u + 26))
    r, g, b = (left["rgba"][near][..., i].astype(int) for i in range(3))
    red = (r - np.maximum(g, b)) > 100
    assert red.sum() > 100
    assert np.all(labels[near][red] == objects.index("marker gripper"))
    # The target marker and the arm's links are seen too; the card is not.
    seen = {objects[i] for i in np.unique(labels[labels >= 0])}
    assert "marker target" in seen and "table" in seen and "card" not in seen
    assert any(name.startswith("link ") for name in seen)
    # A camera with a lens renders colour only, and says which keys to drop.
    lens = servocell.Cell(
        "stereo", {"runtime.frame_stride": 0, "cameras.2.intrinsics.distortion.model": "plumb_bob", "cameras.2.intrinsics.distortion.k1": -0.2}
    )
    with pytest.raises(ValueError, match=r"^depth, segmentation: camera \"wrist\" has a lens, whose depth and segmentation are not rendered: pass lens=False \(a pinhole view\) or depth=False, segmentation=False$"):
        lens.render("wrist", segmentation=True)
    with pytest.raises(ValueError, match=r"^segmentation: .* or segmentation=False$"):
        lens.render("wrist", segmentation=True, depth=False)
    assert set(lens.render("wrist", depth=False)) == {"rgba"}
    # Without its lens the same camera is a pinhole view: the one a cell
    # without the lens renders, with its depth and labels.
    pinhole = lens.render("wrist", lens=False, segmentation=True)
    plain = servocell.Cell("stereo", {"runtime.frame_stride": 0}).render("wrist", segmentation=True)
    for key in ("rgba", "depth", "segmentation"):
        assert np.array_equal(pinhole[key], plain[key]), key
    # Seen by the wrist camera of the tag cell: the tags and their posts.
    tags = servocell.Cell(
        "wrist",
        {"object.tags": {}, "object.markers": 4, "object.min_separation_m": 0.1, "eye_in_hand.reference_point": 0},
    )
    wrist = tags.render("wrist", segmentation=True, depth=False)
    assert set(wrist) == {"rgba", "segmentation"}
    seen = {tags.scene_objects[i] for i in np.unique(wrist["segmentation"][wrist["segmentation"] >= 0])}
    assert sum(name.startswith("tag tag36h11:") for name in seen) == 4, seen


@pytest.mark.parametrize(
    "scenario, errors",
    [
        ("stereo", {"stereo.error_angle_deg": 3, "stereo.error_type": "+x/-y"}),
        ("wrist", {"eye_in_hand.fx_error": 0.2, "eye_in_hand.hand_eye_rotation_deg": 5, "eye_in_hand.depth_error": -0.3}),
    ],
)
def test_calibration_errors_change_without_a_rebuild(scenario, errors):
    base = {"runtime.frame_stride": 0}
    built = servocell.Cell(scenario, {**base, **errors})
    changed = servocell.Cell(scenario, base)
    changed.set_calibration_errors(errors)
    believed = lambda cell: cell.cameras()["believed"]
    for name, camera in believed(built).items():
        for key in ("K", "world_from_camera"):
            assert np.array_equal(believed(changed)[name][key], camera[key]), (name, key)
    # From the next step on, the law believes what a cell built with the
    # errors believes, and commands what it commands, bit for bit.
    a, b = built.step(), changed.step()
    frame = a["law_frame"]
    for _ in range(10):
        assert np.array_equal(a["law_twist"], b["law_twist"])
        a, b = built.step(twist=a["law_twist"], frame=frame), changed.step(twist=b["law_twist"], frame=frame)
    # Nothing sticks: a reset builds the cell's own scenario again.
    changed.reset()
    assert changed.scenario == servocell.Cell(scenario, base).scenario
    with pytest.raises(ValueError, match="only the .* task's calibration errors .* change without a rebuild"):
        changed.set_calibration_errors({"runtime.camera_hz": 60})
    # The other task's errors are not this task's: refused too.
    other = {"stereo": {"eye_in_hand.fx_error": 0.2}, "wrist": {"stereo.error_angle_deg": 5}}[scenario]
    with pytest.raises(ValueError, match="only the .* task's calibration errors"):
        changed.set_calibration_errors(other)
    with pytest.raises(ValueError, match="no_such_key"):
        changed.set_calibration_errors({"stereo.no_such_key": 1})


def test_a_plane_of_the_scenario_shows_its_png():
    # examples/poster/poster.toml: a grey PNG poster behind the arm, its
    # image relative to the scenario file.
    scenario = ASSETS.parent / "examples" / "poster" / "poster.toml"
    cell = servocell.Cell(str(scenario), {"runtime.frame_stride": 0})
    objects = cell.scene_objects
    assert "plane poster" in objects
    left = cell.render("stereo_left", segmentation=True)
    on_poster = left["segmentation"] == objects.index("plane poster")
    assert on_poster.sum() > 10_000
    # The poster is grey (its channels within 20 DN of each other but
    # where a pixel straddles its edge with something in front of it), and
    # its rings and squares span most of the range.
    rgb = left["rgba"][on_poster][:, :3].astype(int)
    assert np.mean(np.ptp(rgb, axis=1) <= 20) > 0.99 and np.ptp(rgb[:, 1]) > 100
