"""Standalone numpy model of servocell's two-view estimate (virtual plane) and
candidate estimators of the depth ratio w = log Z/Z* under intrinsic error.

Conventions as in servocell: (R, t) = camera_from_reference, X = R X* + t;
a pose world_from_camera (Rw, Cw) with the world = the reference camera frame,
so R = Rw^T, t = -Rw^T Cw.  Pixels p = K X / Z.  Believed intrinsics K_hat;
believed normalised m_hat = K_hat^-1 p = A_tilde m with A_tilde = K_hat^-1 K.

What an estimator may use: the current and reference pixels, K_hat, and the
believed reference depth(s).  The TRUE K, R, t appear only in `truth_*`.

Run `python3 estimators.py` for the table of candidate errors (README).
"""
import numpy as np

F_PX, W, H = 800.0, 640, 480
REF = 8  # the paper's point 9


# ----------------------------------------------------------------- scene
def intrinsics(fx, fy, cx, cy):
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


K_TRUE = intrinsics(F_PX, F_PX, (W - 1) / 2, (H - 1) / 2)


def scene_points(seed=9):
    """16 points uniform in a 0.4 m cube centred 1 m in front of the
    reference camera (numpy draw, not servocell's Pcg64 one)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.2, 0.2, size=(16, 3))
    p[:, 2] += 1.0
    return p


def believed_intrinsics(errors, K=K_TRUE):
    """errors = (efx, efy, ecx, ecy) relative: fx(1+efx), fy(1+efy),
    cx + ecx*cx, cy + ecy*cy (servocell's HandEyeMiscalibration)."""
    efx, efy, ecx, ecy = errors
    return intrinsics(K[0, 0] * (1 + efx), K[1, 1] * (1 + efy),
                      K[0, 2] * (1 + ecx), K[1, 2] * (1 + ecy))


SECTION4 = (0.5, -0.4, 0.5, -0.4)


def exact_errors(rng, level):
    """Issue #17's 'stated magnitudes exactly': 60*s % with random signs."""
    return tuple(0.6 * level * rng.choice([-1.0, 1.0]) for _ in range(4))


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def rodrigues(phi):
    th = np.linalg.norm(phi)
    if th < 1e-15:
        return np.eye(3) + skew(phi)
    k = skew(phi / th)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k


def theta_u(Rm):
    """axis*angle via the quaternion (robust near 0 and pi)."""
    tr = np.trace(Rm)
    w = np.sqrt(max(0.0, 1 + tr)) / 2
    if w > 1e-6:
        v = np.array([Rm[2, 1] - Rm[1, 2], Rm[0, 2] - Rm[2, 0], Rm[1, 0] - Rm[0, 1]]) / (4 * w)
    else:  # near pi
        i = np.argmax(np.diag(Rm))
        v = np.zeros(3)
        v[i] = np.sqrt(max(0.0, 1 + 2 * Rm[i, i] - tr)) / 2
        j, k = (i + 1) % 3, (i + 2) % 3
        v[j] = (Rm[j, i] + Rm[i, j]) / (4 * v[i])
        v[k] = (Rm[k, i] + Rm[i, k]) / (4 * v[i])
        w = (Rm[k, j] - Rm[j, k]) / (4 * v[i])
        if w < 0:
            v, w = -v, -w
    s = np.linalg.norm(v)
    if s < 1e-300:
        return np.zeros(3)
    return v / s * 2 * np.arctan2(s, w)


def look_at(centre, target):
    fwd = target - centre
    fwd = fwd / np.linalg.norm(fwd)
    down = np.array([0, 1.0, 0]) if np.linalg.norm(np.cross(fwd, [0, 1, 0])) > 1e-6 else np.array([1.0, 0, 0])
    x = np.cross(down, fwd)
    x /= np.linalg.norm(x)
    y = np.cross(fwd, x)
    return np.column_stack([x, y, fwd])


def project(points, Rw, Cw, K=K_TRUE):
    """TRUE pixels and depths of world points from a camera at (Rw, Cw)."""
    Xc = (points - Cw) @ Rw  # rows: Rw^T (X - C)
    px = Xc @ K.T
    return px[:, :2] / px[:, 2:3], Xc[:, 2]


def in_image(px):
    return np.all((px[:, 0] >= -0.5) & (px[:, 1] >= -0.5) & (px[:, 0] <= W - 0.5) & (px[:, 1] <= H - 0.5))


def random_initial_pose(rng, points, max_t=1.0, max_rot=np.radians(120)):
    """servocell's EyeInHandScene::random_initial_pose, with numpy's RNG."""
    while True:
        d = rng.uniform(-1, 1, 3)
        n = np.linalg.norm(d)
        if not (1e-3 < n <= 1):
            continue
        centre = d / n * rng.uniform(0, max_t)
        target = np.array([rng.uniform(-.1, .1), rng.uniform(-.1, .1), 1 + rng.uniform(-.1, .1)])
        roll = rng.uniform(-np.pi, np.pi)
        Rw = look_at(centre, target) @ rodrigues(np.array([0, 0, roll]))
        ang = np.linalg.norm(theta_u(Rw))
        px, z = project(points, Rw, centre)
        if ang <= max_rot and np.all(z >= 0.1) and in_image(px):
            return Rw, centre


def section4_initial_pose(points):
    centre = np.array([0.35, -0.3, -0.89])
    centre /= np.linalg.norm(centre)
    base = look_at(centre, np.array([0, 0, 1.0]))
    best = (np.inf, None)
    for step in range(7200):
        roll = np.radians(step / 20.0) - np.pi
        Rw = base @ rodrigues(np.array([0, 0, roll]))
        miss = abs(np.linalg.norm(theta_u(Rw)) - np.radians(120))
        px, z = project(points, Rw, centre)
        if miss < best[0] and np.all(z >= 0.1) and in_image(px):
            best = (miss, Rw)
    return best[1], centre


# ------------------------------------------------------- two-view pieces
def normalise(px, K):
    return np.column_stack([px, np.ones(len(px))]) @ np.linalg.inv(K).T


def hartley(m):
    c = m[:, :2].mean(0)
    d = np.linalg.norm(m[:, :2] - c, axis=1).mean()
    s = np.sqrt(2) / d if d > 1e-300 else 1.0
    T = np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])
    return T, m @ T.T


def null_vector(rows):
    if rows.shape[0] < 9:
        rows = np.vstack([rows, np.zeros((9 - rows.shape[0], 9))])
    _, s, vt = np.linalg.svd(rows)
    return vt[8].reshape(3, 3), s[7] / s[0]


def nearest_rotation(M):
    u, _, vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1, 1, d]) @ vt


def procrustes(m, mr):
    a = m / np.linalg.norm(m, axis=1, keepdims=True)
    b = mr / np.linalg.norm(mr, axis=1, keepdims=True)
    return nearest_rotation(a.T @ b)


def max_misalignment(m, mr, Rm):
    a = m / np.linalg.norm(m, axis=1, keepdims=True)
    b = (mr @ Rm.T)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    return np.max(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, 1)))


def linear_epipolar(m, mr):
    Tc, nc = hartley(m)
    Tr, nr = hartley(mr)
    rows = (nc[:, :, None] * nr[:, None, :]).reshape(len(m), 9)
    Fn, ratio = null_vector(rows)
    return Tc.T @ Fn @ Tr, ratio


def widest_triangle(mr):
    n = len(mr)
    best = (0.0, (0, 1, 2))
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                a = np.linalg.norm(np.cross(mr[j] - mr[i], mr[k] - mr[i]))
                if a > best[0]:
                    best = (a, (i, j, k))
    return best[1]


def homography_from_directions(cur, ref):
    rows = np.zeros((8, 9))
    for i, (p, q) in enumerate(zip(cur, ref)):
        p = p / np.linalg.norm(p)
        q = q / np.linalg.norm(q)
        big = int(np.argmax(np.abs(p)))
        a, b = {0: (1, 2), 1: (0, 2), 2: (0, 1)}[big]
        for r, other in ((2 * i, a), (2 * i + 1, b)):
            rows[r, 3 * other:3 * other + 3] = p[big] * q
            rows[r, 3 * big:3 * big + 3] = -p[other] * q
    h, ratio = null_vector(rows)
    if not ratio > 1e-12:
        raise ValueError("degenerate homography")
    return h


class Degenerate(Exception):
    pass


def plane_parallax_ratios(h, m, mr, d):
    """rho p - kappa d = H q, least squares in (rho, kappa) (two_view.rs)."""
    mapped = mr @ h.T
    pp = np.sum(m * m, 1)
    pt = m @ d
    tt = d @ d
    ph = np.sum(m * mapped, 1)
    th = mapped @ d
    det = pp * tt - pt * pt
    return np.where(det > 1e-18 * pp * tt, (tt * ph - pt * th) / np.where(det == 0, 1, det), mapped[:, 2])


_TRIANGLES = {}


def widest_triangle_cached(mr):
    key = mr.tobytes()
    if key not in _TRIANGLES:
        _TRIANGLES[key] = widest_triangle(mr)
    return _TRIANGLES[key]


def virtual_plane(m, mr):
    """servocell's two_view::virtual_plane_normalised, minus the t-sign vote
    (the depth ratios do not depend on it).  Returns a dict with the raw
    (unscaled) homography too, so that other scalings can be tried."""
    pure_R = procrustes(m, mr)
    if max_misalignment(m, mr, pure_R) < 1e-11:
        raise Degenerate("zero translation")
    Fm, ratio = linear_epipolar(m, mr)
    if not ratio >= 1e-10:
        raise Degenerate("rank")
    u, _, vt = np.linalg.svd(Fm)
    e, er = u[:, 2], vt[2]
    i, j, k = widest_triangle_cached(mr)
    h = homography_from_directions([m[i], m[j], m[k], e], [mr[i], mr[j], mr[k], er])
    s = np.linalg.svd(h, compute_uv=False)
    h = h / s[1]
    if sum(m[p] @ (h @ mr[p]) > 0 for p in (i, j, k)) < 2:
        h = -h
    ev = np.linalg.eigvalsh(h.T @ h)
    if ev.max() - ev.min() < 1e-12:
        raise Degenerate("H a rotation")
    eu = e / np.linalg.norm(e)
    P = np.eye(3) - np.outer(eu, eu)
    Rhat = nearest_rotation(P @ h)
    rho = plane_parallax_ratios(h, m, mr, eu)
    return dict(R=Rhat, rho=rho, H=h, e=eu, e_ref=er / np.linalg.norm(er), plane=(i, j, k), F=Fm)


def rotation_only(m, mr):
    Rm = procrustes(m, mr)
    return dict(R=Rm, rho=(mr @ Rm.T)[:, 2])


def measure(px, px_ref, K_hat):
    """servocell's servo::malis::measure: virtual plane, else pure rotation."""
    m, mr = normalise(px, K_hat), normalise(px_ref, K_hat)
    try:
        return virtual_plane(m, mr), m, mr
    except (Degenerate, ValueError):
        return rotation_only(m, mr), m, mr


# --------------------------------------------------------------- truths
def truth(points, Rw, Cw, plane):
    """True R, t (camera_from_reference), true depth ratios, true virtual-plane
    homography H = R + t n*^T/d*."""
    R = Rw.T
    t = -Rw.T @ Cw
    Zs = points[:, 2]
    Z = (points @ R.T + t)[:, 2]
    Xa, Xb, Xc = points[list(plane)]
    n = np.cross(Xb - Xa, Xc - Xa)
    n /= np.linalg.norm(n)
    d = n @ Xa
    Hp = R + np.outer(t, n) / d
    return dict(R=R, t=t, rho=Z / Zs, H=Hp)


# ------------------------------------------------------------ candidates
def scale_rows(est):
    """Candidate 'scale fixed by the rows across the epipole': the rows of
    a correctly scaled H across e are those of A~RA~^-1; scale H so that
    P H has mean singular value 1 (P = I - e e^T), i.e. rho *= 2/(s1+s2)."""
    P = np.eye(3) - np.outer(est["e"], est["e"])
    s = np.linalg.svd(P @ est["H"], compute_uv=False)
    return est["rho"] * 2.0 / (s[0] + s[1])


def scale_det(est):
    """Candidate: det(H) = 1 (exact only when the plane passes through... no
    plane does in general: det H = d/d*).  For comparison only."""
    return est["rho"] / np.cbrt(np.linalg.det(est["H"]))


def kruppa_intrinsics(px, px_ref, K_hat, iters=60, K_init=None):
    """The 'best achievable from two views': the intrinsics nearest to K_hat
    (fx, fy relative; cx, cy in units of fx_hat) for which the fundamental
    matrix of the pixels is essential (the two Kruppa constraints).  Uses
    only pixels and K_hat.  Gauss-Newton, minimum-norm steps."""
    m, mr = normalise(px, K_hat), normalise(px_ref, K_hat)
    Fm, _ = linear_epipolar(m, mr)
    Kinv = np.linalg.inv(K_hat)
    Fpx = Kinv.T @ Fm @ Kinv
    f0 = K_hat[0, 0]
    q0 = np.array([K_hat[0, 0], K_hat[1, 1], K_hat[0, 2], K_hat[1, 2]]) / f0

    def resid(q):
        K = intrinsics(*(q * f0))
        E = K.T @ Fpx @ K
        u, s, vt = np.linalg.svd(E)
        e = u[:, 2]
        # smooth basis orthogonal to the left null vector
        a = np.array([1.0, 0, 0]) if abs(e[0]) < 0.9 else np.array([0, 1.0, 0])
        b1 = a - e * (a @ e)
        b1 /= np.linalg.norm(b1)
        b2 = np.cross(e, b1)
        B = np.column_stack([b1, b2])
        S = B.T @ E @ E.T @ B / np.trace(E @ E.T)
        return np.array([S[0, 0] - S[1, 1], 2 * S[0, 1]])

    # nearest point of {r(q) = 0} to q0: SQP steps
    # dq = (q0 - q) - J^T (J J^T)^-1 (r + J (q0 - q)), length-limited
    q = q0.copy() if K_init is None else np.array([K_init[0, 0], K_init[1, 1], K_init[0, 2], K_init[1, 2]]) / f0
    for _ in range(iters):
        r = resid(q)
        J = np.zeros((2, 4))
        for c in range(4):
            dq = np.zeros(4)
            dq[c] = 1e-7
            J[:, c] = (resid(q + dq) - resid(q - dq)) / 2e-7
        back = q0 - q
        step = back - J.T @ np.linalg.solve(J @ J.T + 1e-18 * np.eye(2), r + J @ back)
        n = np.linalg.norm(step)
        if n > 0.1:
            step *= 0.1 / n
        q = q + step
        if n < 1e-7:
            break
        if q[0] < 0.05 or q[1] < 0.05:
            return K_hat, np.inf
    return intrinsics(*(q * f0)), np.linalg.norm(resid(q))


def kruppa_ratios(px, px_ref, K_hat):
    K2, res = kruppa_intrinsics(px, px_ref, K_hat)
    est, _, _ = measure(px, px_ref, K2)
    return est["rho"], K2, res


def affine_resection(px, px_ref, K_hat, Zs_hat):
    """Candidate 'believed reference depths of all points': X^_j = Z^*_j m^*_j
    is the true structure mapped by c*A~ (c = common depth scale error), an
    affine reconstruction.  Resect the current view from it (DLT):
    P^ ~ [A~RA~^-1 | cA~t]; scaled to det(left block) = 1, its third row
    gives c Z_j.  Returns rho_j = (P^ X^_j)_3 / Z^*_j, G_inf = A~RA~^-1."""
    m, mr = normalise(px, K_hat), normalise(px_ref, K_hat)
    X = mr * Zs_hat[:, None]
    # Hartley normalisation of 3-D and 2-D
    c3 = X.mean(0)
    s3 = np.sqrt(3) / np.linalg.norm(X - c3, axis=1).mean()
    T3 = np.eye(4)
    T3[:3, :3] *= s3
    T3[:3, 3] = -s3 * c3
    T2, mn = hartley(m)
    Xh = np.column_stack([X, np.ones(len(X))]) @ T3.T
    rows = []
    for x, p in zip(Xh, mn):
        rows.append(np.concatenate([np.zeros(4), -p[2] * x, p[1] * x]))
        rows.append(np.concatenate([p[2] * x, np.zeros(4), -p[0] * x]))
    _, _, vt = np.linalg.svd(np.array(rows))
    Pn = vt[-1].reshape(3, 4)
    Pm = np.linalg.inv(T2) @ Pn @ T3
    Pm = Pm / np.cbrt(np.linalg.det(Pm[:, :3]))
    proj = np.column_stack([X, np.ones(len(X))]) @ Pm.T
    if np.median(proj[:, 2]) < 0:  # cannot happen with det>0 scaling but keep
        Pm, proj = -Pm, -proj
    return proj[:, 2] / Zs_hat, Pm[:, :3]


def rotation_from_ginf(G, R_hint):
    """The paper's R^ = A~RA~^-1 -> (theta, u^): theta from the trace (a
    similarity invariant), u^ the real eigenvector, sign from R_hint."""
    th = np.arccos(np.clip((np.trace(G) - 1) / 2, -1, 1))
    w, v = np.linalg.eig(G)
    u = np.real(v[:, np.argmin(np.abs(w - 1))])
    u /= np.linalg.norm(u)
    if u @ theta_u(R_hint) < 0:
        u = -u
    return th * u


# ------------------------------------------------------------------ demo
if __name__ == "__main__":
    pts = scene_points()
    px_ref, _ = project(pts, np.eye(3), np.zeros(3))
    rng = np.random.default_rng(5)
    rows = {k: [] for k in ("baseline", "rows", "kruppa", "affine", "formula")}
    worst = []
    for level in (0.5, 1.0):
        for k in rows:
            rows[k] = []
        for trial in range(300):
            Rw, Cw = random_initial_pose(rng, pts)
            err = exact_errors(rng, level)
            Kh = believed_intrinsics(err)
            px, _ = project(pts, Rw, Cw)
            est, m, mr = measure(px, px_ref, Kh)
            tr = truth(pts, Rw, Cw, est["plane"])
            w = np.log(tr["rho"][REF])
            At = np.linalg.inv(Kh) @ K_TRUE
            rows["formula"].append(-np.log(np.linalg.svd(At @ tr["H"] @ np.linalg.inv(At), compute_uv=False)[1]))
            rows["baseline"].append(np.log(est["rho"][REF]) - w)
            rows["rows"].append(np.log(scale_rows(est)[REF]) - w)
            rk, _, _ = kruppa_ratios(px, px_ref, Kh)
            rows["kruppa"].append(np.log(rk[REF]) - w)
            ra, _ = affine_resection(px, px_ref, Kh, pts[:, 2] * 1.3)
            rows["affine"].append(np.log(ra[REF]) - w)
        print(f"level s = {level}: error of w_hat = log(Z/Z*) at point {REF + 1}, 300 random starts")
        print(f"  {'estimator':28s} {'mean':>8s} {'median|.|':>10s} {'p90|.|':>8s} {'max|.|':>8s}")
        for k, name in (("baseline", "servocell (sigma2 = 1)"), ("formula", "  -log sigma2(A~HA~^-1)"),
                        ("rows", "rows across e (mean sv = 1)"), ("kruppa", "Kruppa-projected K_hat"),
                        ("affine", "affine resection, Z^*x1.3")):
            a = np.array(rows[k])
            print(f"  {name:28s} {a.mean():8.4f} {np.median(abs(a)):10.4f} {np.percentile(abs(a), 90):8.4f} {abs(a).max():8.4f}")
