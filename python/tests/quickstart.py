import numpy as np
import servocell

cell = servocell.Cell("stereo", {"stereo.error_angle_deg": 8}, seed=1)
obs = cell.observation()
theta = obs["features"]["image"]  # θ = (u1, v1, u2, v2), px: the red marker in the left, then the right camera
print(obs["images"]["stereo_left"].shape, np.round(theta, 1))  # (H, W, 4) RGBA, a view of the rendered frame
for _ in range(150):  # 5 s at 30 Hz, moving the marker along the built-in law's twist
    twist = obs["law_twist"] if obs["law_twist"] is not None else np.zeros(6)
    obs = cell.step(twist=twist, frame="world")
print(f"TRUE error {obs['true_error']['position_m'] * 1e3:.1f} mm at t = {obs['t']:.2f} s")

summary = servocell.run("stereo", {"runtime.frame_stride": 0}, out="out/python-run", overwrite=True)
print(summary["law"], summary["converged"], f"{summary['final_error_m'] * 1e3:.1f} mm", f"within tolerance from {summary['time_to_converge_s']:.3f} s")
