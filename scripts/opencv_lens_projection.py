"""Computes, once, OpenCV's projection of marker centres through distorted
lenses, for tests/render.rs (stored in tests/data/opencv_lens_projection.json).

The camera sits at the world origin with its frame equal to the world's
(x right, y down, z forward); each case gives K, the coefficients and the
marker centres; cv2.projectPoints (plumb_bob) and cv2.fisheye.projectPoints
(fisheye) give their pixels. OpenCV is a peer here, never a dependency:

    pip install opencv-python-headless numpy
    python3 scripts/opencv_lens_projection.py > tests/data/opencv_lens_projection.json
"""
import json

import cv2
import numpy as np

WIDTH, HEIGHT = 640, 480
K = np.array([[420.0, 0.0, 319.5], [0.0, 420.0, 239.5], [0.0, 0.0, 1.0]])
DEPTH = 1.0
# Ideal normalised points near the image corners and edges, and the centre.
IDEAL = [(sx * 0.78, sy * 0.6) for sx in (-1, 1) for sy in (-1, 1)] + [
    (0.0, 0.0),
    (0.6, 0.0),
    (0.0, -0.45),
]
CASES = [
    ("plumb_bob", [-0.25, 0.08, 0.0008, -0.0005, -0.01]),
    ("fisheye", [0.05, -0.02, 0.003, 0.0]),
]

points = np.array([[x * DEPTH, y * DEPTH, DEPTH] for x, y in IDEAL], dtype=np.float64)
rvec = np.zeros(3)
tvec = np.zeros(3)
cases = []
for model, coefficients in CASES:
    d = np.array(coefficients, dtype=np.float64)
    if model == "plumb_bob":
        pixels, _ = cv2.projectPoints(points, rvec, tvec, K, d)
    else:
        pixels, _ = cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), rvec, tvec, K, d)
    cases.append(
        {
            "model": model,
            "coefficients": coefficients,
            "centres": points.tolist(),
            "pixels": pixels.reshape(-1, 2).tolist(),
        }
    )
print(
    json.dumps(
        {
            "opencv": cv2.__version__,
            "width": WIDTH,
            "height": HEIGHT,
            "fx": K[0, 0],
            "fy": K[1, 1],
            "cx": K[0, 2],
            "cy": K[1, 2],
            "cases": cases,
        },
        indent=1,
    )
)
