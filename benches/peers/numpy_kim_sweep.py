#!/usr/bin/env python3
"""The reference for `servocell sweep stereo`: one slice of Kim's Section V
sweep (one law x one miscalibration type x one angle x N start points) in
plain numpy, vectorised over the start points.

    python3 benches/peers/numpy_kim_sweep.py [--points N] [--servocell BIN]

Same set-up as servocell: cameras 1 m apart along world x, looking along +y,
image-down along -z, f = 800 px, 640x480 centred principal point, target
2.5 m in front of the baseline's midpoint; the believed camera k is the
true one rotated about its own axis; the gain is normalised on the true rig
(slowest eigenvalue of the ideal linearised loop at -1 1/s); the same start
points (servocell's Pcg64Mcg stream from the seed, reimplemented below);
RK4 with dt = 0.02 s to t_max = 90 s. Outcome rules, exactly those of
`servocell sweep stereo --no-early-exit`:
  - left view: a RK4 stage (or the final point) has depth <= 0 in a true
    camera; the trajectory stops there;
  - halted: the law gives no finite command (singular normal equations,
    |det| <= 1e-12 a d f, or a non-finite velocity); it stops there;
  - converged: within 1 cm of the target at t_max; otherwise not converged.
Early exits it does NOT do (servocell's default does): the Lyapunov region
of the target (converged once certified), spurious equilibria (Newton's
method while the point moves slowly) and the 100 m divergence cut. Every
visible trajectory therefore runs the full 4500 steps; finished ones are
dropped from the arrays. The arrays are per coordinate (structure of
arrays, like servocell's lockstep lanes), so each numpy operation runs over
all live trajectories at once.

It then runs `servocell sweep stereo --no-early-exit` on the same slice
(the CLI binary: --servocell, or `cargo run --release`) and checks that the
outcome counts are the same (exit code 1 if not). Prints the throughput in
trajectories/s.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

try:
    import numpy as np
except ImportError:
    print("numpy: skipped (pip install numpy)")
    sys.exit(0)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# The slice (benches/stereo_sweep.rs times servocell on the same one).
LAW = "global-newton"
TYPE = ("-y", "+y")
ANGLE_DEG = 10.0
SEED = 1
DT, T_MAX, TOLERANCE = 0.02, 90.0, 0.01
FOCAL, CX, CY = 800.0, (640 - 1) / 2, (480 - 1) / 2
TARGET = np.array([0.0, 2.5, 0.0])
AXES = {"x": 0, "y": 1, "z": 2}


def pcg64mcg_uniform_starts(count, seed, radius=1.0):
    """servocell's StereoSetup::sample_starts: rand_pcg's Mcg128Xsl64 seeded
    with rand_core's seed_from_u64, rand 0.10's f64 range sampling, rejection
    from the cube."""
    mask64, mask128 = (1 << 64) - 1, (1 << 128) - 1
    state = seed
    words = []
    for _ in range(4):  # seed_from_u64: four PCG32 outputs, little-endian bytes
        state = (state * 0x5851F42D4C957F2D + 0xA17654E46FBE17F3) & mask64
        xorshifted = (((state >> 18) ^ state) >> 27) & 0xFFFFFFFF
        rot = state >> 59
        words.append(((xorshifted >> rot) | (xorshifted << ((32 - rot) & 31))) & 0xFFFFFFFF)
    mcg = (words[0] | words[1] << 32 | words[2] << 64 | words[3] << 96) | 1

    def next_u64():
        nonlocal mcg
        mcg = (mcg * 0x2360ED051FC65DA44385DF649FCCF645) & mask128
        rot = mcg >> 122
        xsl = ((mcg >> 64) ^ mcg) & mask64
        return ((xsl >> rot) | (xsl << ((64 - rot) & 63))) & mask64

    def uniform():  # random_range(-1.0..1.0)
        bits = (next_u64() >> 12) | (1023 << 52)
        value1_2 = np.frombuffer(np.uint64(bits).tobytes(), dtype=np.float64)[0]
        return (value1_2 - 1.0) * 2.0 + -1.0

    starts = []
    while len(starts) < count:
        offset = np.array([uniform(), uniform(), uniform()])
        if offset @ offset <= 1.0:
            starts.append(TARGET + offset * radius)
    return np.array(starts)


def rotation(axis, angle):
    """Rotation by `angle` about unit `axis` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def rigs():
    """(true, believed) rigs: per camera (axes as columns, centre)."""
    axes = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # x right, y down, z forward
    true = [(axes, np.array([dx, 0.0, 0.0])) for dx in (-0.5, 0.5)]
    believed = []
    for (r, c), signed in zip(true, TYPE):
        axis = np.zeros(3)
        axis[AXES[signed[1]]] = 1.0 if signed[0] == "+" else -1.0
        believed.append((r @ rotation(axis, np.radians(ANGLE_DEG)), c))
    return true, believed


# Vectors are lists of 1-D arrays over the start points (structure of
# arrays): a few hundred numpy operations per field evaluation, each over
# all live trajectories.


def dot(u, v):
    return sum(a * b for a, b in zip(u, v))


def in_camera(r, c, points):
    d = [points[j] - c[j] for j in range(3)]
    return [dot(r[:, k], d) for k in range(3)]


def project(rig, points):
    """Kim's g (eq. 1) of points [x, y, z]: image [u1, v1, u2, v2], depths [z1, z2]."""
    image, depths = [], []
    for r, c in rig:
        p = in_camera(r, c, points)
        image += [FOCAL * (p[0] / p[2]) + CX, FOCAL * (p[1] / p[2]) + CY]
        depths.append(p[2])
    return image, depths


def jacobian(rig, points):
    """Kim's Dg (eq. 2) at points: four rows, each [d/dx, d/dy, d/dz]."""
    rows = []
    for r, c in rig:
        p = in_camera(r, c, points)
        inv_z = 1.0 / p[2]
        u_centred, v_centred = FOCAL * p[0] * inv_z, FOCAL * p[1] * inv_z
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        rows.append([(FOCAL * x[j] - u_centred * z[j]) * inv_z for j in range(3)])
        rows.append([(FOCAL * y[j] - v_centred * z[j]) * inv_z for j in range(3)])
    return rows


def solve_normal_equations(m, y):
    """(MᵀM)⁻¹Mᵀy by the adjugate for M given by its four rows, and whether
    MᵀM was regular (servocell's geometry::solve_normal_equations)."""
    col = [[row[i] for row in m] for i in range(3)]
    a, b, c, d, e, f = dot(col[0], col[0]), dot(col[0], col[1]), dot(col[0], col[2]), dot(col[1], col[1]), dot(col[1], col[2]), dot(col[2], col[2])
    rhs = [dot(col[i], y) for i in range(3)]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    regular = (det > 1e-12 * a * d * f) & np.isfinite(det)
    return [
        (c00 * rhs[0] + c01 * rhs[1] + c02 * rhs[2]) / det,
        (c01 * rhs[0] + c11 * rhs[1] + c12 * rhs[2]) / det,
        (c02 * rhs[0] + c12 * rhs[1] + c22 * rhs[2]) / det,
    ], regular


def triangulate(rig, image):
    """Kim's g† (eq. 4) with A(θ), b(θ) of eq. 3."""
    rows, rhs = [], []
    for k, (r, c) in enumerate(rig):
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        u, v = image[2 * k] - CX, image[2 * k + 1] - CY
        for normal in ([u * z[j] - FOCAL * x[j] for j in range(3)], [v * z[j] - FOCAL * y[j] for j in range(3)]):
            rows.append(normal)
            rhs.append(dot(normal, c))
    return solve_normal_equations(rows, rhs)


def command(believed, gain, target_image, image):
    """Global Newton, eq. (9): u = k Dĝ(ĝ†(θ))† (θ_d − θ); ok per point."""
    position, triangulated = triangulate(believed, image)
    error = [target_image[i] - image[i] for i in range(4)]
    velocity, solved = solve_normal_equations(jacobian(believed, position), error)
    velocity = [v * gain for v in velocity]
    finite = np.isfinite(velocity[0]) & np.isfinite(velocity[1]) & np.isfinite(velocity[2])
    return velocity, triangulated & solved & finite


def normalised_gain(rig, target_image):
    """1 / slowest decay rate of -Dg† Dg at the triangulated target (true rig)."""
    position, _ = triangulate(rig, target_image)
    dg = np.array([[float(x[0]) for x in row] for row in jacobian(rig, position)])
    linearised = -np.linalg.inv(dg.T @ dg) @ dg.T @ dg
    return 1.0 / min(-np.linalg.eigvals(linearised).real)


def run_slice(starts):
    """Outcome counts of the slice from `starts` (n x 3)."""
    true, believed = rigs()
    target_image = [float(x[0]) for x in project(true, [np.array([t]) for t in TARGET])[0]]
    gain = normalised_gain(true, [np.array([t]) for t in target_image])

    def field(points):
        image, depths = project(true, points)
        visible = (depths[0] > 0) & (depths[1] > 0)
        velocity, ok = command(believed, gain, target_image, image)
        return velocity, np.where(~visible, 1, np.where(~ok, 2, 0))  # 0 defined, 1 left view, 2 halted

    counts = {"converged": 0, "left_view": 0, "halted": 0, "diverged": 0, "total": len(starts)}
    position = [starts[:, j].copy() for j in range(3)]
    with np.errstate(all="ignore"):
        for _ in range(int(round(T_MAX / DT))):
            if len(position[0]) == 0:
                break
            status = np.zeros(len(position[0]), dtype=int)
            k = []
            point = position
            for h in (DT / 2, DT / 2, DT, None):
                kn, s = field(point)
                status = np.where(status == 0, s, status)
                k.append(kn)
                if h is not None:
                    point = [position[j] + kn[j] * h for j in range(3)]
            counts["left_view"] += int((status == 1).sum())
            counts["halted"] += int((status == 2).sum())
            alive = status == 0
            position = [(position[j] + (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]) * (DT / 6.0))[alive] for j in range(3)]
        _, depths = project(true, position)
    visible = (depths[0] > 0) & (depths[1] > 0)
    error = np.sqrt(sum((position[j] - TARGET[j]) ** 2 for j in range(3)))
    counts["left_view"] += int((~visible).sum())
    counts["converged"] += int((visible & (error <= TOLERANCE)).sum())
    return counts


def servocell_counts(points, binary):
    """The same slice from `servocell sweep stereo --no-early-exit`."""
    with tempfile.TemporaryDirectory() as out:
        command = [binary] if binary else ["cargo", "run", "--release", "--quiet", "--bin", "servocell", "--"]
        command += [
            "sweep", "stereo", "--laws", LAW, f"--types={TYPE[0]}/{TYPE[1]}", "--angles", f"{ANGLE_DEG:g}:{ANGLE_DEG:g}:1",
            "--points", str(points), "--seed", str(SEED), "--no-early-exit", "--out", out,
        ]
        subprocess.run(command, cwd=ROOT, check=True, capture_output=True, text=True)
        with open(os.path.join(out, "cases.jsonl")) as journal:
            lines = [json.loads(line) for line in journal]
    return lines[1]["result"]["counts"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--servocell", help="the servocell binary (default: cargo run --release)")
    args = parser.parse_args()
    starts = pcg64mcg_uniform_starts(args.points, SEED)
    started = time.perf_counter()
    counts = run_slice(starts)
    seconds = time.perf_counter() - started
    print(
        f"numpy kim sweep slice ({LAW}, {TYPE[0]}/{TYPE[1]}, {ANGLE_DEG:g} deg, {args.points} starts, full integration): "
        f"{seconds:.2f} s, {args.points / seconds:.1f} trajectories/s (numpy {np.__version__})"
    )
    reference = servocell_counts(args.points, args.servocell)
    same = all(counts[key] == reference[key] for key in counts)
    print(f"numpy counts {counts}")
    print(f"servocell --no-early-exit counts {reference}: {'same' if same else 'DIFFERENT'}")
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
