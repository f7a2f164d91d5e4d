"""Compiled nonlinear plant kernels, discrete-time EKF (paper eq. 29) and the discretised fixed-gain filter.

Everything here works in the omega-scaled state ``x_s = [Omega q, q']`` of
`panelflutter_cli.control.statespace`.

EKF (discrete time, at the controller sample period ``dt``; default :data:`DEFAULT_SAMPLE_RATE_HZ`, 10 kHz):

* update with ``y_k``: ``S = C P C^T + R_d``, ``K_k = P C^T S^-1``,
  ``x += K_k (y - C x)``, Joseph form ``P = (I-KC) P (I-KC)^T + K R_d K^T``;
* predict over ``dt`` with ``u_k`` held: the state by RK4 substeps of the *nonlinear*
  model, the covariance by ``P = Phi P Phi^T + Q_d`` with ``Phi`` the 4th-order Taylor
  series of ``expm(A_bar dt)`` (which is the RK4 transition matrix of the
  linearisation), ``A_bar`` evaluated at the estimate at the start of the interval;
* ``Q_d = Q_e dt``, ``R_d = R_e / dt`` (continuous intensities ``Q_e``, ``R_e``), so that the
  filter tends to the continuous Kalman filter of `panelflutter_cli.control.riccati.kalman` as dt -> 0
  (``K_k / dt -> K_e``).

``A_bar`` is either the paper's secant form ``A + Delta A_q(x_hat)`` (``"secant"``,
``S(q) q = f2 + f3`` with ``S = Kq(., ., q) + Kqq(., ., q, q)`` symmetrised) or the true
Jacobian of the nonlinear force (``"jacobian"``, ``dKq + 3 Kqq(., q, q)``).

The nonlinear force uses the distinct monomials of ``q`` (``C(n+1,2)`` quadratic,
``C(n+2,3)`` cubic): ``f = C2 m2(q) + C3 m3(q)``.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import expm

from panelflutter_cli.rom.model import ModalModel
from panelflutter_cli.control.statespace import StateSpace

DEFAULT_SAMPLE_RATE_HZ = 10_000.0
LINEARIZATIONS = {"secant": 0, "jacobian": 1}


def compact_terms(Kq: np.ndarray, Kqq: np.ndarray, rtol: float = 0.0):
    """Distinct-monomial form of ``f2 + f3``.

    Parameters
    ----------
    Kq : ndarray, shape (n, n, n)
    Kqq : ndarray, shape (n, n, n, n)
    rtol : float
        Monomials whose coefficient column norm is <= rtol * max are dropped.

    Returns
    -------
    i2, j2 : ndarray of int64, shape (n2,)
        Quadratic monomials ``q_i q_j`` (i <= j).
    C2 : ndarray, shape (n, n2) [N/m^2]
    i3, j3, k3 : ndarray of int64, shape (n3,)
        Cubic monomials ``q_i q_j q_k`` (i <= j <= k).
    C3 : ndarray, shape (n, n3) [N/m^3]
    """
    n = Kq.shape[0]
    i2, j2 = np.triu_indices(n)
    C2 = Kq[:, i2, j2] + np.where(i2 != j2, 1.0, 0.0) * Kq[:, j2, i2]
    idx = [(i, j, k) for i in range(n) for j in range(i, n) for k in range(j, n)]
    C3 = np.zeros((n, len(idx)))
    for m, tri in enumerate(idx):
        for a, b, c in set(itertools.permutations(tri)):  # each distinct ordering once
            C3[:, m] += Kqq[:, a, b, c]
    i3, j3, k3 = (np.array([t[s] for t in idx], dtype=np.int64) for s in range(3))
    keep2 = _keep(C2, rtol)
    keep3 = _keep(C3, rtol)
    return (i2[keep2].astype(np.int64), j2[keep2].astype(np.int64), np.ascontiguousarray(C2[:, keep2]),
            i3[keep3], j3[keep3], k3[keep3], np.ascontiguousarray(C3[:, keep3]))


def _keep(Cm: np.ndarray, rtol: float) -> np.ndarray:
    if Cm.shape[1] == 0:
        return np.zeros(0, dtype=bool)
    nrm = np.abs(Cm).max(axis=0)
    return nrm > rtol * max(nrm.max(), np.finfo(float).tiny)


@dataclass(frozen=True)
class Plant:
    """Nonlinear modal plant in scaled coordinates, as arrays for the compiled kernels.

    ``x_s = [x1, v]``, ``q = x1 / omega``::

        x1' = omega v
        v'  = MB u - MC v - MK q - (M^-1 C2) m2(q) - (M^-1 C3) m3(q)

    Block-sparse monomial coefficients: entries with ``|c| <= drop_rtol * max|c|`` are
    round-off of the FE tensors (for the simply supported isotropic plate 3/4 of them
    vanish by the parity of the modes and come out at ~1e-14 of the largest).  The
    monomials are grouped by the set of rows they act on; group ``g`` holds monomials
    ``gp[g]:gp[g+1]`` (in the stored order of i, j, k), rows ``rows[rp[g]:rp[g+1]]`` and a
    dense row-major block ``(n_rows_g, n_mono_g)`` at ``vals[vp[g]:vp[g+1]]``.  A model
    without such zeros has one group: the dense matrix.

    Attributes
    ----------
    om : ndarray, shape (n,)   [rad/s]
    MK, MC : ndarray, shape (n, n)   ``M^-1 K_t`` [1/s^2], ``M^-1 C`` [1/s]
    MB : ndarray, shape (n, m)       ``M^-1 Bv`` [m/(s^2 V)]
    i2, j2 : ndarray of int64, shape (n2,)  quadratic monomials ``q_i q_j`` (grouped order)
    g2 : tuple (gp, rp, rows, vp, vals)     blocks of ``M^-1 C2`` [1/(s^2 m)]
    i3, j3, k3 : ndarray of int64, shape (n3,)  cubic monomials (grouped order)
    g3 : tuple (gp, rp, rows, vp, vals)     blocks of ``M^-1 C3`` [1/(s^2 m^2)]
    jq2, jg2 : Jacobian of the quadratic force as blocks acting on ``q[jq2]``:
        ``vec(d f2/dq) = G2 q`` with rows ``r * n + s`` (same block format)
    ja3, jb3, jg3 : Jacobian of the cubic force as blocks acting on ``q[ja3] q[jb3]``:
        ``vec(d f3/dq) = G3 m2(q)`` (a dense, vectorisable product instead of scattered updates)
    """

    om: np.ndarray
    MK: np.ndarray
    MC: np.ndarray
    MB: np.ndarray
    i2: np.ndarray
    j2: np.ndarray
    g2: tuple
    i3: np.ndarray
    j3: np.ndarray
    k3: np.ndarray
    g3: tuple
    jq2: np.ndarray
    jg2: tuple
    ja3: np.ndarray
    jb3: np.ndarray
    jg3: tuple

    def as_tuple(self) -> tuple:
        """Arrays in the order the compiled kernels take them."""
        return (self.om, self.MK, self.MC, self.MB, self.i2, self.j2, self.g2,
                self.i3, self.j3, self.k3, self.g3, self.jq2, self.jg2, self.ja3, self.jb3, self.jg3)


def block_sparse(Cm: np.ndarray, drop_rtol: float):
    """Group the columns (monomials) of ``Cm`` (n, n_mono) by their rows above the threshold.

    Returns
    -------
    order : ndarray of int64, shape (n_kept,)
        Kept monomials, grouped (columns with no entry above the threshold are dropped).
    blocks : tuple (gp, rp, rows, vp, vals)
        As described in `Plant`.
    """
    n, n_mono = Cm.shape
    keep = np.abs(Cm) > drop_rtol * max(np.abs(Cm).max(initial=0.0), np.finfo(float).tiny)
    pats = {}
    for p in range(n_mono):
        key = tuple(np.nonzero(keep[:, p])[0])
        if key:
            pats.setdefault(key, []).append(p)
    gp, rp, vp = [0], [0], [0]
    rows, vals, order = [], [], []
    for key, cols in pats.items():
        order += cols
        rows += list(key)
        vals.append(Cm[np.ix_(list(key), cols)].ravel())
        gp.append(len(order))
        rp.append(len(rows))
        vp.append(vp[-1] + len(key) * len(cols))
    i64 = lambda a: np.asarray(a, dtype=np.int64)  # noqa: E731
    flat = np.ascontiguousarray(np.concatenate(vals)) if vals else np.zeros(0)
    return i64(order), (i64(gp), i64(rp), i64(rows), i64(vp), flat)


def build_plant(model: ModalModel, ss: StateSpace, nonlinear: bool = True,
                drop_rtol: float = 1e-12) -> Plant:
    """Plant arrays for `model` at the design point and actuators of `ss`.

    ``drop_rtol``: threshold of the block-sparse monomial coefficients (see `Plant`).
    """
    Minv = np.linalg.inv(ss.M)
    n = model.n
    if nonlinear:
        i2, j2, C2, i3, j3, k3, C3 = compact_terms(model.Kq, model.Kqq, rtol=1e-14)
    else:
        e = np.zeros(0, np.int64)
        i2 = j2 = i3 = j3 = k3 = e
        C2 = C3 = np.zeros((n, 0))
    c = np.ascontiguousarray
    MC2, MC3 = Minv @ C2, Minv @ C3
    o2, g2 = block_sparse(MC2, drop_rtol)
    o3, g3 = block_sparse(MC3, drop_rtol)
    G2, G3, (pa, pb) = jacobian_operators(MC2, i2, j2, MC3, i3, j3, k3)
    oj2, jg2 = block_sparse(G2, drop_rtol)
    oj3, jg3 = block_sparse(G3, drop_rtol)
    return Plant(om=c(ss.omega, dtype=float), MK=c(Minv @ ss.Kt), MC=c(Minv @ ss.Cd),
                 MB=c(Minv @ ss.Bv), i2=c(i2[o2]), j2=c(j2[o2]), g2=g2,
                 i3=c(i3[o3]), j3=c(j3[o3]), k3=c(k3[o3]), g3=g3,
                 jq2=c(oj2), jg2=jg2, ja3=c(pa[oj3]), jb3=c(pb[oj3]), jg3=jg3)


def jacobian_operators(C2, i2, j2, C3, i3, j3, k3):
    """Linear operators of the force Jacobians: ``vec(d f2/dq) = G2 q``, ``vec(d f3/dq) = G3 m2(q)``.

    Parameters
    ----------
    C2 : ndarray, shape (n, n2) and i2, j2 its monomials; C3 : ndarray, shape (n, n3) and i3, j3, k3.

    Returns
    -------
    G2 : ndarray, shape (n*n, n)
    G3 : ndarray, shape (n*n, n(n+1)/2)
        Rows ``r * n + s``; columns of G3 are the pairs ``(pa, pb)``, ``pa <= pb``.
    (pa, pb) : ndarray of int64
    """
    n = C2.shape[0] if C2.size else C3.shape[0]
    pa, pb = np.triu_indices(n)
    pair = np.zeros((n, n), dtype=np.int64)
    pair[pa, pb] = np.arange(pa.size)
    pair[pb, pa] = np.arange(pa.size)
    r = np.arange(n)[:, None]
    G2 = np.zeros((n * n, n))
    for s_, t_ in ((i2, j2), (j2, i2)):      # d(q_i q_j)/dq_i = q_j and vice versa
        np.add.at(G2, (r * n + s_[None, :], np.broadcast_to(t_[None, :], C2.shape)), C2)
    G3 = np.zeros((n * n, pa.size))
    for s_, t_, u_ in ((i3, j3, k3), (j3, i3, k3), (k3, i3, j3)):
        np.add.at(G3, (r * n + s_[None, :], np.broadcast_to(pair[t_, u_][None, :], C3.shape)), C3)
    return G2, G3, (pa.astype(np.int64), pb.astype(np.int64))


# ----------------------------------------------------------------------------- kernels

# Reassociation and FMA contraction only (lets the dot products vectorise); NaN/inf semantics kept
# so that the divergence guard of the closed loop still sees a blown-up state.
_FAST = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FAST)
def _blocks_matvec(g, mono, out, off, w_out=-1.0):
    """``out[off + r] += w_out * sum_p C[r, p] mono[p]`` over the blocks ``g`` (default: -=)."""
    gp, rp, rows, vp, vals = g
    for b in range(gp.shape[0] - 1):
        p0, p1 = gp[b], gp[b + 1]
        w = p1 - p0
        mv = mono[p0:p1]
        for k in range(rp[b], rp[b + 1]):
            base = vp[b] + (k - rp[b]) * w
            blk = vals[base:base + w]
            acc = 0.0
            for p in range(w):
                acc += blk[p] * mv[p]
            out[off + rows[k]] += w_out * acc


@njit(cache=True, fastmath=_FAST)
def _rhs(xs, u, pl, out, q, m2, m3):
    """Scaled-state derivative into `out` (2n,), scratch `q` (n,), `m2` (n2,), `m3` (n3,)."""
    om, MK, MC, MB, i2, j2, g2, i3, j3, k3, g3 = pl[:11]
    n = om.shape[0]
    m = MB.shape[1]
    for r in range(n):
        q[r] = xs[r] / om[r]
        out[r] = om[r] * xs[n + r]
    for r in range(n):
        acc = 0.0
        for s in range(m):
            acc += MB[r, s] * u[s]
        for s in range(n):
            acc -= MC[r, s] * xs[n + s] + MK[r, s] * q[s]
        out[n + r] = acc
    for p in range(i2.shape[0]):
        m2[p] = q[i2[p]] * q[j2[p]]
    for p in range(i3.shape[0]):
        m3[p] = q[i3[p]] * q[j3[p]] * q[k3[p]]
    _blocks_matvec(g2, m2, out, n)
    _blocks_matvec(g3, m3, out, n)


@njit(cache=True)
def plant_rhs(xs, u, pl, out):
    """Scaled-state derivative of the nonlinear plant (in place into `out`, shape (2n,))."""
    _rhs(xs, u, pl, out, np.empty(pl[0].shape[0]), np.empty(pl[4].shape[0]), np.empty(pl[7].shape[0]))


@njit(cache=True)
def rk4_steps(xs, u, h, nsub, pl):
    """Advance `xs` (scaled, shape (2n,)) by `nsub` RK4 steps of size `h` with `u` held; returns new array."""
    N = xs.shape[0]
    x = xs.copy()
    k1 = np.empty(N)
    k2 = np.empty(N)
    k3 = np.empty(N)
    k4 = np.empty(N)
    xt = np.empty(N)
    q = np.empty(N // 2)
    m2 = np.empty(pl[4].shape[0])
    m3 = np.empty(pl[7].shape[0])
    for _ in range(nsub):
        _rhs(x, u, pl, k1, q, m2, m3)
        for i in range(N):
            xt[i] = x[i] + 0.5 * h * k1[i]
        _rhs(xt, u, pl, k2, q, m2, m3)
        for i in range(N):
            xt[i] = x[i] + 0.5 * h * k2[i]
        _rhs(xt, u, pl, k3, q, m2, m3)
        for i in range(N):
            xt[i] = x[i] + h * k3[i]
        _rhs(xt, u, pl, k4, q, m2, m3)
        for i in range(N):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x


@njit(cache=True)
def linearized_A(xs, pl, mode):
    """``A_bar`` (scaled, shape (2n, 2n)) at `xs`: mode 0 secant (paper), 1 Jacobian."""
    om, MK, MC, MB, i2, j2, g2, i3, j3, k3, g3, jq2, jg2, ja3, jb3, jg3 = pl
    n = om.shape[0]
    q = xs[:n] / om
    J = MK.copy()
    Jf = J.reshape(n * n)
    mq = np.empty(jq2.shape[0])
    for p in range(jq2.shape[0]):
        mq[p] = q[jq2[p]]
    _blocks_matvec(jg2, mq, Jf, 0, 0.5 if mode == 0 else 1.0)
    m2 = np.empty(ja3.shape[0])
    for p in range(ja3.shape[0]):
        m2[p] = q[ja3[p]] * q[jb3[p]]
    _blocks_matvec(jg3, m2, Jf, 0, 1.0 / 3.0 if mode == 0 else 1.0)
    A = np.zeros((2 * n, 2 * n))
    for r in range(n):
        A[r, n + r] = om[r]
        for s in range(n):
            A[n + r, s] = -J[r, s] / om[s]
            A[n + r, n + s] = -MC[r, s]
    return A


@njit(cache=True)
def taylor4_transition(A, dt):
    """``I + Z + Z^2/2 + Z^3/6 + Z^4/24`` with ``Z = A dt`` (shape (N, N)), Horner form."""
    N = A.shape[0]
    Z = A * dt
    Phi = np.eye(N) + Z / 4.0
    for k in (3.0, 2.0, 1.0):
        Phi = Z @ Phi / k
        for i in range(N):
            Phi[i, i] += 1.0
    return Phi


@njit(cache=True)
def _spd_solve(S, B):
    """``S^-1 B`` for a small symmetric positive definite S (p, p) by Cholesky loops; B (p, k).

    Falls back to `np.linalg.solve` when S is not numerically positive definite.
    """
    p = S.shape[0]
    L = np.zeros((p, p))
    for i in range(p):
        for j in range(i + 1):
            acc = S[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return np.linalg.solve(S, B)
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    X = B.copy()
    for c in range(X.shape[1]):
        for i in range(p):                  # L z = b
            acc = X[i, c]
            for k in range(i):
                acc -= L[i, k] * X[k, c]
            X[i, c] = acc / L[i, i]
        for i in range(p - 1, -1, -1):      # L^T x = z
            acc = X[i, c]
            for k in range(i + 1, p):
                acc -= L[k, i] * X[k, c]
            X[i, c] = acc / L[i, i]
    return X


@njit(cache=True)
def ekf_update(xh, P, y, C, Rd):
    """Measurement update (Joseph form); returns ``(x, P, K)``, K shape (N, p).

    The Joseph form ``(I-KC) P (I-KC)^T + K R_d K^T`` is evaluated expanded as
    ``P - K (C P) - (C P)^T K^T + K S K^T`` with ``S = C P C^T + R_d``: the same expression
    for any K (not only the optimal one), in O(N^2 p) instead of two N^3 products; the
    N x p and p x p products are plain loops (p is small: one sensor per patch).
    """
    N = P.shape[0]
    p = C.shape[0]
    CP = np.zeros((p, N))
    for i in range(p):
        for k in range(N):
            c = C[i, k]
            if c != 0.0:
                for j in range(N):
                    CP[i, j] += c * P[k, j]
    S = Rd.copy()
    for i in range(p):
        for j in range(p):
            acc = 0.0
            for k in range(N):
                acc += CP[i, k] * C[j, k]
            S[i, j] += acc
    S = 0.5 * (S + S.T)
    K = _spd_solve(S, CP).T.copy()                # (N, p)
    innov = y.copy()
    for i in range(p):
        for k in range(N):
            innov[i] -= C[i, k] * xh[k]
    x = xh.copy()
    KS = np.zeros((N, p))
    for r in range(N):
        for i in range(p):
            x[r] += K[r, i] * innov[i]
            acc = 0.0
            for j in range(p):
                acc += K[r, j] * S[j, i]
            KS[r, i] = acc
    Kt = K.T.copy()                               # (p, N): contiguous inner loops below
    Pn = P.copy()
    for r in range(N):
        for i in range(p):
            a = K[r, i]
            b = KS[r, i] - CP[i, r]
            for c in range(N):
                Pn[r, c] += b * Kt[i, c] - a * CP[i, c]
    for r in range(N):
        for c in range(r + 1, N):
            v = 0.5 * (Pn[r, c] + Pn[c, r])
            Pn[r, c] = v
            Pn[c, r] = v
    return x, Pn, K


@njit(cache=True)
def ekf_update_info(xh, P, y, C, CtRi, CtRiC):
    """Information-form update for many sensors (p > N); returns ``(x, P, K)``.

    ``P+ = (P^-1 + C^T R_d^-1 C)^-1``, ``K = P+ C^T R_d^-1``: two N x N inversions
    instead of a p x p solve (``CtRi = C^T R_d^-1``, ``CtRiC = C^T R_d^-1 C`` precomputed).
    """
    Pp = np.linalg.inv(np.linalg.inv(P) + CtRiC)
    Pp = 0.5 * (Pp + Pp.T)
    K = Pp @ CtRi
    x = xh + K @ (y - C @ xh)
    return x, Pp, K


@njit(cache=True)
def ekf_predict(xh, P, u, dt, nsub, Qd, pl, mode):
    """Prediction over one sample: nonlinear RK4 state, Taylor-4 covariance; returns ``(x, P)``."""
    Ab = linearized_A(xh, pl, mode)
    Phi = taylor4_transition(Ab, dt)
    x = rk4_steps(xh, u, dt / nsub, nsub, pl)
    P = Phi @ P @ Phi.T + Qd
    P = 0.5 * (P + P.T)
    return x, P


@njit(cache=True)
def _ekf_run(x0, P0, us, ys, dt, nsub, C, Qd, Rd, pl, mode):
    ns = ys.shape[0]
    N = x0.shape[0]
    X = np.empty((ns, N))
    x = x0.copy()
    P = P0.copy()
    K = np.zeros((N, C.shape[0]))
    for k in range(ns):
        x, P, K = ekf_update(x, P, ys[k], C, Rd)
        X[k] = x
        x, P = ekf_predict(x, P, us[k], dt, nsub, Qd, pl, mode)
    return X, P, K


def ekf_filter(plant: Plant, C, Qe, Re, dt: float, us, ys, x0, P0, nsub: int = 1,
               linearization: str = "secant"):
    """Run the discrete EKF over recorded inputs and measurements (scaled coordinates).

    Parameters
    ----------
    plant : Plant
    C : ndarray, shape (p, N)
    Qe, Re : ndarray, shape (N, N), (p, p)
        Continuous noise intensities; discretised as ``Q_e dt`` and ``R_e / dt``.
    dt : float
        Sample period [s].
    us : ndarray, shape (ns, m)
        Input held over sample k [V].
    ys : ndarray, shape (ns, p)
        Measurement at the start of sample k.
    x0 : ndarray, shape (N,)
    P0 : ndarray, shape (N, N)
    nsub : int
        RK4 substeps per sample for the state prediction.
    linearization : {"secant", "jacobian"}

    Returns
    -------
    X : ndarray, shape (ns, N)
        Filtered (a posteriori) estimates at each sample.
    P : ndarray, shape (N, N)
        Predicted covariance after the last sample.
    K : ndarray, shape (N, p)
        Last update gain (``K / dt`` approximates the continuous ``K_e``).
    """
    mode = LINEARIZATIONS[linearization]
    f = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    return _ekf_run(f(x0), f(P0), f(np.atleast_2d(us)), f(np.atleast_2d(ys)), float(dt), int(nsub),
                    f(C), f(Qe) * dt, f(Re) / dt, plant.as_tuple(), mode)


def discretize_filter(A, B, C, Ke, dt: float):
    """Exact zero-order-hold discretisation of the fixed-gain continuous filter.

    ``x_hat' = (A - K_e C) x_hat + B u + K_e y`` with ``u`` and ``y`` held over a sample:
    ``x_hat[k+1] = F x_hat[k] + Gu u[k] + Gy y[k]``.

    Returns
    -------
    F : ndarray, shape (N, N)
    Gu : ndarray, shape (N, m)
    Gy : ndarray, shape (N, p)
    """
    N, m = B.shape
    p = C.shape[0]
    Z = np.zeros((N + m + p, N + m + p))
    Z[:N, :N] = A - Ke @ C
    Z[:N, N:N + m] = B
    Z[:N, N + m:] = Ke
    E = expm(Z * dt)
    return E[:N, :N], E[:N, N:N + m], E[:N, N + m:]
