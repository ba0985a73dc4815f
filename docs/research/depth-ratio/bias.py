"""Issue #17 item 3, part 1: the bias of servocell's depth-ratio estimate.

  python3 bias.py            # all tables of README section 1 and 2

1. the Section 4 case (start pose, and along the straight line to the goal);
2. w_hat - w against the intrinsic error level and the rotation of the
   displacement (random starts up to 1 m / 120 deg, errors exactly 60*s %),
   with the check of the formula w_hat - w = -log sigma2(A~ H A~^-1);
3. pure translations: the bias is zero (sigma2(I + a b^T) = 1);
4. unidentifiability: a 2-parameter family of intrinsics K' reproduces the
   same two images exactly and gives different Z/Z*;
5. the affine resection under per-point depth errors and pixel noise.
"""
import numpy as np

import estimators as E

pts = E.scene_points()
px_ref, _ = E.project(pts, np.eye(3), np.zeros(3))


def bias_case(Rw, Cw, Kh):
    px, _ = E.project(pts, Rw, Cw)
    est, m, mr = E.measure(px, px_ref, Kh)
    tr = E.truth(pts, Rw, Cw, est["plane"]) if "plane" in est else E.truth(pts, Rw, Cw, (0, 1, 2))
    At = np.linalg.inv(Kh) @ E.K_TRUE
    s2 = np.linalg.svd(At @ tr["H"] @ np.linalg.inv(At), compute_uv=False)[1]
    w = np.log(tr["rho"][E.REF])
    return np.log(est["rho"][E.REF]), w, -np.log(s2), est, tr


def section4():
    print("== 1. Section 4 (fx +50 %, fy -40 %, cx +50 %, cy -40 %), start 1 m / 120 deg")
    Kh = E.believed_intrinsics(E.SECTION4)
    Rw0, C0 = E.section4_initial_pose(pts)
    phi0 = E.theta_u(Rw0)
    print(f"   {'path':>5s} {'rot deg':>8s} {'|C| m':>6s} {'w':>8s} {'w_hat':>8s} {'bias':>8s} {'-log s2':>8s}")
    for a in (1.0, 0.75, 0.5, 0.25, 0.1):
        Rw = E.rodrigues(a * phi0)
        wh, w, f, _, _ = bias_case(Rw, a * C0, Kh)
        print(f"   {a:5.2f} {np.degrees(a * np.linalg.norm(phi0)):8.1f} {a * np.linalg.norm(C0):6.2f} "
              f"{w:8.4f} {wh:8.4f} {wh - w:8.4f} {f:8.4f}")
    # rotation alone undone, translation kept, and the reverse
    for label, Rw, Cw in (("rotation at 0, translation kept", np.eye(3), C0),
                          ("translation at 0.05, rotation kept", Rw0, 0.05 * C0 / np.linalg.norm(C0))):
        wh, w, f, _, _ = bias_case(Rw, Cw, Kh)
        print(f"   {label:36s} w {w:8.4f} w_hat {wh:8.4f} bias {wh - w:8.4f}")


def sweep():
    print("\n== 2. w_hat - w at point 9: random starts (1 m, 120 deg), intrinsics exactly 60*s %, random signs")
    rng = np.random.default_rng(2)
    bins = [0, 30, 60, 90, 121]
    print(f"   {'s':>5s} | " + " | ".join(f"rot {bins[b]:3d}-{min(bins[b + 1], 120):3d}: med|b| p90|b|" for b in range(4))
          + " | all: mean  max|b|  max|b-formula|")
    for level in (0.0, 0.25, 0.5, 0.75, 1.0):
        res = []
        for _ in range(400):
            Rw, Cw = E.random_initial_pose(rng, pts)
            Kh = E.believed_intrinsics(E.exact_errors(rng, level))
            wh, w, f, _, _ = bias_case(Rw, Cw, Kh)
            res.append((np.degrees(np.linalg.norm(E.theta_u(Rw))), wh - w, f))
        res = np.array(res)
        cells = []
        for b in range(4):
            sel = (res[:, 0] >= bins[b]) & (res[:, 0] < bins[b + 1])
            x = np.abs(res[sel, 1])
            cells.append(f"   n={sel.sum():3d}  {np.median(x):6.3f} {np.percentile(x, 90):6.3f}")
        print(f"   {level:5.2f} | " + " | ".join(cells) +
              f" | {res[:, 1].mean():7.3f} {np.abs(res[:, 1]).max():6.3f} {np.abs(res[:, 1] - res[:, 2]).max():9.1e}")


def translation_only():
    print("\n== 3. pure translations (R = I): bias, Section 4 intrinsics")
    rng = np.random.default_rng(3)
    Kh = E.believed_intrinsics(E.SECTION4)
    worst = 0.0
    for _ in range(200):
        d = rng.normal(size=3)
        Cw = d / np.linalg.norm(d) * rng.uniform(0.05, 0.6)
        px, z = E.project(pts, np.eye(3), Cw)
        if np.any(z < 0.1):
            continue
        wh, w, f, _, _ = bias_case(np.eye(3), Cw, Kh)
        worst = max(worst, abs(wh - w))
    print(f"   max |w_hat - w| over 200 translations up to 0.6 m: {worst:.1e}")


def family():
    print("\n== 4. unidentifiability: intrinsics K' that explain the same two images (Section 4 start)")
    Kh = E.believed_intrinsics(E.SECTION4)
    Rw0, C0 = E.section4_initial_pose(pts)
    px, _ = E.project(pts, Rw0, C0)
    w_true = np.log(E.truth(pts, Rw0, C0, (0, 1, 2))["rho"][E.REF])
    print(f"   true w = {w_true:.4f}; servocell with K_hat: {np.log(E.measure(px, px_ref, Kh)[0]['rho'][E.REF]):.4f}")
    print(f"   {'start K (fx fy cx cy)':>30s} -> {'K` on the Kruppa set':>30s} {'kruppa res':>10s} {'reproj px':>9s} {'w(K`)':>8s}")
    rng = np.random.default_rng(4)
    starts = [E.K_TRUE, Kh] + [E.believed_intrinsics(rng.uniform(-0.5, 0.5, 4)) for _ in range(8)]
    for K0 in starts:
        K2, res = E.kruppa_intrinsics(px, px_ref, K0)
        est, m, mr = E.measure(px, px_ref, K2)
        # rebuild the alternative world: (R', t') from est, structure by triangulation,
        # then reproject with K' and compare with the observed pixels
        Rm, e = est["R"], est["e"]
        err = 0.0
        for sgn in (1, -1):
            t = sgn * e
            X = []
            for p, q in zip(m, mr):
                A = np.column_stack([p, -(Rm @ q)])
                zz = np.linalg.lstsq(A, t, rcond=None)[0]
                X.append(zz[1] * q)
            X = np.array(X)
            if np.median(X[:, 2]) > 0:
                break
        Xc = X @ Rm.T + t
        rep = np.max(np.abs((Xc @ K2.T)[:, :2] / Xc[:, 2:3] - px))
        rep_ref = np.max(np.abs((X @ K2.T)[:, :2] / X[:, 2:3] - px_ref))
        f = lambda K: f"{K[0, 0]:6.0f} {K[1, 1]:6.0f} {K[0, 2]:6.0f} {K[1, 2]:6.0f}"
        print(f"   {f(K0):>30s} -> {f(K2):>30s} {res:10.1e} {max(rep, rep_ref):9.1e} {np.log(est['rho'][E.REF]):8.4f}")




def robustness():
    print("\n== 5. the affine resection under per-point depth errors and pixel noise (s = 1, 200 random starts)")
    print("   |w_hat - w| at point 9: median / p90 / max")
    rng = np.random.default_rng(6)
    cs = []
    for _ in range(200):
        Rw, Cw = E.random_initial_pose(rng, pts)
        cs.append((Rw, Cw, E.believed_intrinsics(E.exact_errors(rng, 1.0))))
    for label, dz, noise in (("exact pixels, common depth scale 1.3", 0.0, 0.0),
                             ("independent depth errors 5 %", 0.05, 0.0),
                             ("independent depth errors 20 %", 0.20, 0.0),
                             ("pixel noise 0.5 px", 0.0, 0.5)):
        b_base, b_aff = [], []
        for Rw, Cw, Kh in cs:
            px, _ = E.project(pts, Rw, Cw)
            px = px + rng.normal(scale=noise, size=px.shape) if noise else px
            pr = px_ref + rng.normal(scale=noise, size=px_ref.shape) if noise else px_ref
            Zh = pts[:, 2] * 1.3 * (1 + dz * rng.uniform(-1, 1, len(pts)))
            w = np.log(E.truth(pts, Rw, Cw, (0, 1, 2))["rho"][E.REF])
            b_base.append(np.log(E.measure(px, pr, Kh)[0]["rho"][E.REF]) - w)
            b_aff.append(np.log(E.affine_resection(px, pr, Kh, Zh)[0][E.REF]) - w)
        f = lambda a: f"{np.median(np.abs(a)):6.3f} {np.percentile(np.abs(a), 90):6.3f} {np.max(np.abs(a)):6.3f}"
        print(f"   {label:38s} servocell {f(b_base)}   affine {f(b_aff)}")


if __name__ == "__main__":
    section4()
    sweep()
    translation_only()
    family()
    robustness()
