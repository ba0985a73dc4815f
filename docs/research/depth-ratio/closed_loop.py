"""Issue #17 item 3, part 3: law (18) + (26) with the switching rule in closed
loop, kinematic plant on the camera frame (perfect hand-eye: W = I), before
and after replacing the depth-ratio estimate.

  python3 closed_loop.py --trials 300 --levels 0.5,1 --estimators baseline,kruppa,affine
  python3 closed_loop.py --section4           # the paper's case, each estimator

Cases: start poses as servocell's random_initial_pose (numpy RNG, up to 1 m
and 120 deg), intrinsic errors exactly 60*s % with random signs; the same
cases (seed) for every estimator.  dt = 0.02 s, 40 s, lambda_v = lambda_w = 1,
delta = 0.1; success: pose error < 1 mm and 0.1 deg at 40 s (early exit at
1/100 of both, as servocell).  Optional --depth-error: Z^* = (1 +- 0.3 s) Z*.

Estimators of w = log Z/Z* of point 9 (the rotation is servocell's R^ in all
of them unless --paper-rotation):
  baseline  servocell: virtual plane scaled to sigma2 = 1
  kruppa    the same plane-plus-parallax ratios computed with the intrinsics
            nearest to K_hat that make the fundamental matrix essential
            (pixels + K_hat only)
  affine    resection of the current view from the believed 3-D reference
            points Z^*_j K_hat^-1 p*_j (uses the believed depths of all points)
"""
import argparse
import csv
import multiprocessing as mp
import time

import numpy as np

import estimators as E

PTS = E.scene_points()
PX_REF, _ = E.project(PTS, np.eye(3), np.zeros(3))
DT, T_MAX, DELTA, LAM_V, LAM_W = 0.02, 40.0, 0.1, 1.0, 1.0
OK_T, OK_R = 1e-3, np.radians(0.1)


def se3_step(Rw, C, v, w, dt):
    phi, rho = w * dt, v * dt
    th = np.linalg.norm(phi)
    k = E.skew(phi)
    if th < 1e-6:
        V = np.eye(3) + 0.5 * k + k @ k / 6
    else:
        V = np.eye(3) + (1 - np.cos(th)) / th ** 2 * k + (th - np.sin(th)) / th ** 3 * k @ k
    Rn = Rw @ E.rodrigues(phi)
    u, _, vt = np.linalg.svd(Rn)
    return u @ vt, C + Rw @ (V @ rho)


class Kruppa:
    """Warm-started nearest-consistent intrinsics (the target stays K_hat;
    the warm start only saves iterations)."""

    def __init__(self, K_hat):
        self.K_hat = K_hat
        self.K_prev = None

    def __call__(self, px, est):
        if "e" not in est:  # pure-rotation fallback: no epipolar geometry
            return est["rho"][E.REF]
        if np.linalg.norm(E.theta_u(est["R"])) < np.radians(1.0):
            # the bias vanishes with the rotation (sigma2(I + a b^T) = 1) and
            # the Kruppa constraints lose their conditioning: keep the plane
            return est["rho"][E.REF]
        K2, res = E.kruppa_intrinsics(px, PX_REF, self.K_hat, iters=40, K_init=self.K_prev)
        if not res < 1e-8:
            self.K_prev = None
            return est["rho"][E.REF]
        self.K_prev = K2
        try:
            m, mr = E.normalise(px, K2), E.normalise(PX_REF, K2)
            e2 = E.virtual_plane(m, mr)
        except (E.Degenerate, ValueError):
            return est["rho"][E.REF]
        return e2["rho"][E.REF]


def run(case):
    Rw, C, errs, depth_scale, estimator, paper_rot = case
    Kh = E.believed_intrinsics(errs)
    Zs_hat = PTS[:, 2] * depth_scale
    m_star = E.normalise(PX_REF[E.REF:E.REF + 1], Kh)[0]
    kr = Kruppa(Kh) if estimator == "kruppa" else None
    steps = int(round(T_MAX / DT))
    frozen_steps = 0
    for step in range(steps + 1):
        px, z = E.project(PTS, Rw, C)
        tn, rn = np.linalg.norm(C), np.linalg.norm(E.theta_u(Rw))
        if np.any(z <= 0.01):
            return "behind", tn, rn, frozen_steps
        if tn > 100:
            return "diverged", tn, rn, frozen_steps
        if tn < 0.01 * OK_T and rn < 0.01 * OK_R:
            return "ok", tn, rn, frozen_steps
        if step == steps:
            return ("ok" if tn < OK_T and rn < OK_R else "away"), tn, rn, frozen_steps
        est, m, mr = E.measure(px, PX_REF, Kh)
        Rhat = est["R"]
        if estimator == "baseline":
            rho = est["rho"][E.REF]
        elif estimator == "kruppa":
            rho = kr(px, est)
        elif estimator == "affine":
            rhos, G = E.affine_resection(px, PX_REF, Kh, Zs_hat)
            rho = rhos[E.REF]
            if paper_rot and "e" in est:
                # R^ with theta and axis of G_inf = A~RA~^-1 (the paper's R^)
                Rhat = E.rodrigues(E.rotation_from_ginf(G, Rhat.T)).T
        else:
            raise ValueError(estimator)
        if not (rho > 0 and np.isfinite(rho)):
            return "halted", tn, rn, frozen_steps
        mh = m[E.REF]
        e_nu = np.array([mh[0] - m_star[0], mh[1] - m_star[1], np.log(rho)])
        e_w = E.theta_u(Rhat.T)
        frozen = np.linalg.norm(e_nu) > DELTA
        frozen_steps += frozen
        omega = np.zeros(3) if frozen else -LAM_W * e_w
        L = np.array([[-1, 0, mh[0]], [0, -1, mh[1]], [0, 0, -1.0]])
        zh = rho * Zs_hat[E.REF]
        nu = -LAM_V * zh * L.T @ e_nu - zh * E.skew(mh).T @ omega
        if not np.all(np.isfinite(nu)):
            return "halted", tn, rn, frozen_steps
        Rw, C = se3_step(Rw, C, nu, omega, DT)


def cases(trials, level, seed, depth_error):
    rng = np.random.default_rng([seed, int(round(level * 1000))])
    out = []
    for _ in range(trials):
        Rw, C = E.random_initial_pose(rng, PTS)
        errs = E.exact_errors(rng, level)
        ds = 1 + 0.3 * level * rng.choice([-1.0, 1.0])
        out.append((Rw, C, errs, ds if depth_error else 1.0))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--levels", default="0.5,1")
    ap.add_argument("--estimators", default="baseline,kruppa,affine")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--depth-error", action="store_true")
    ap.add_argument("--paper-rotation", action="store_true")
    ap.add_argument("--section4", action="store_true")
    ap.add_argument("--out", default="results.csv")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    ests = a.estimators.split(",")
    if a.section4:
        Rw, C = E.section4_initial_pose(PTS)
        for est in ests:
            r = run((Rw, C, E.SECTION4, 1.2 if a.depth_error else 1.0, est, a.paper_rotation))
            print(f"section 4, {est:9s}: {r[0]:8s} final |t| {r[1]:.2e} m, rot {np.degrees(r[2]):.2e} deg, frozen {r[3]} steps")
        return
    rows = []
    with mp.Pool(a.jobs) as pool:
        for level in [float(x) for x in a.levels.split(",")]:
            cs = cases(a.trials, level, a.seed, a.depth_error)
            res = {}
            for est in ests:
                t0 = time.time()
                out = pool.map(run, [c + (est, a.paper_rotation) for c in cs], chunksize=4)
                res[est] = out
                kinds = {k: sum(o[0] == k for o in out) for k in ("ok", "away", "behind", "diverged", "halted")}
                print(f"s={level:4.2f} {est:9s} success {kinds['ok']}/{len(out)} = {100 * kinds['ok'] / len(out):5.1f} %"
                      f"  (away {kinds['away']}, behind {kinds['behind']}, diverged {kinds['diverged']}, halted {kinds['halted']})"
                      f"  [{time.time() - t0:.0f} s]", flush=True)
                for i, o in enumerate(out):
                    rows.append(dict(level=level, case=i, estimator=est, outcome=o[0], final_t_m=o[1],
                                     final_rot_deg=np.degrees(o[2]), frozen_steps=o[3]))
            if len(ests) > 1:
                b = [o[0] == "ok" for o in res[ests[0]]]
                for est in ests[1:]:
                    x = [o[0] == "ok" for o in res[est]]
                    print(f"      {ests[0]} fail -> {est} ok: {sum((not p) and q for p, q in zip(b, x))};"
                          f" {ests[0]} ok -> {est} fail: {sum(p and not q for p, q in zip(b, x))}")
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
