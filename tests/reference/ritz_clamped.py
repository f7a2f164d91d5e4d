"""Independent Ritz/Galerkin flutter references for the clamped plate and the FSDT SS plate (tests only).

Nothing here imports the finite-element code: numpy and scipy only.

* :func:`ritz_flutter_clamped` -- linear panel flutter (first-order piston theory, any yaw) of the
  clamped isotropic Kirchhoff plate, Ritz on products of 1-D clamped-clamped functions
  ``(xi (1 - xi))^2 P_k(2 xi - 1)`` (Legendre P_k), rotated onto the discrete clamped-clamped beam
  modes so that each product carries a half-wave label (m, n). Optionally the flutter problem is
  projected onto the plate's own lowest modes with m <= M, n <= N (the FE modal model's
  ``modes.mn_max`` selection), so that a modal FE result can be compared like with like.
* :func:`fsdt_flutter_ss` -- the SS square (or rectangular) isotropic plate with first-order shear
  deformation (Mindlin, k = 5/6) and rotary inertia: the modes are exactly ``sin sin`` with
  rotations ``cos sin`` / ``sin cos`` (Navier), so a modal Galerkin on them is exact for the modes
  kept; it measures how far the FE's FSDT limit lies from the Kirchhoff reference
  (:func:`tests.reference.ritz_plate.galerkin_flutter_ss`).

Nondimensionalisation (that of :meth:`panelflutter_cli.rom.model.ModalModel.linear_matrices`): ``lambda = 2 q a^3 / (beta D)``, ``tau = omega0 t`` with
``omega0 = sqrt(D / (rho h a^4))``, aerodynamic damping ``g_a = sqrt(c_a lambda)``. The equations are

    M c'' + g_a M c' + (K + lambda (cos(yaw) Ax + sin(yaw) Ay)) c = 0,

with the aerodynamic damping proportional to the w-mass (as the FE's ``(g_a/omega0) G``).
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre as L
import scipy.linalg as sla


# ---------------------------------------------------------------------------
# 1-D clamped-clamped basis
# ---------------------------------------------------------------------------

def _gauss01(n):
    """Gauss-Legendre points and weights on [0, 1]."""
    s, w = L.leggauss(n)
    return 0.5 * (s + 1.0), 0.5 * w


def clamped_beam_basis(n_terms, n_quad=None):
    """1-D Galerkin matrices of the clamped-clamped beam modes on [0, 1].

    The polynomial functions ``phi_k = (xi (1-xi))^2 P_k(2 xi - 1)``, k = 0..n_terms-1, satisfy
    phi = phi' = 0 at both ends; they are rotated onto the eigenvectors of the discrete beam
    problem ``E22 v = kappa^4 E00 v``, so the returned basis is E00-orthonormal, ordered by
    kappa (the k-th function has k half-waves) and E22 is diagonal. All integrals are exact
    (Gauss on polynomials).

    Returns
    -------
    E : dict of ndarray, each (n_terms, n_terms)
        ``"00"`` = int X_i X_j (identity), ``"11"`` = int X_i' X_j', ``"22"`` = int X_i'' X_j''
        (diagonal), ``"20"`` = int X_i'' X_j, ``"01"`` = int X_i X_j' (antisymmetric), on
        xi in [0, 1].
    kappa4 : ndarray, shape (n_terms,)
        Beam eigenvalues ``(kappa L)^4``; kappa4[0] -> 4.730041^4 = 500.56 as n_terms grows.
    """
    if n_terms < 2:
        raise ValueError("`n_terms` must be at least 2.")
    n_quad = n_quad or (n_terms + 8)
    xi, wq = _gauss01(n_quad)
    s = 2.0 * xi - 1.0
    bub = L.legmul(L.legmul([1.0, 0.0, -1.0], [1.0, 0.0, -1.0]), [1.0 / 16.0])  # (1-s^2)^2/16 = (xi(1-xi))^2
    F, F1, F2 = (np.empty((n_terms, xi.size)) for _ in range(3))
    for k in range(n_terms):
        c = L.legmul(bub, np.eye(k + 1)[k])
        F[k] = L.legval(s, c)
        F1[k] = 2.0 * L.legval(s, L.legder(c, 1))        # d/dxi = 2 d/ds
        F2[k] = 4.0 * L.legval(s, L.legder(c, 2))

    def ip(p, q):
        return (p * wq) @ q.T

    E00, E22 = ip(F, F), ip(F2, F2)
    kappa4, V = sla.eigh(E22, E00)
    F, F1, F2 = V.T @ F, V.T @ F1, V.T @ F2
    E = {"00": ip(F, F), "11": ip(F1, F1), "22": ip(F2, F2), "20": ip(F2, F), "01": ip(F, F1)}
    return E, kappa4


# ---------------------------------------------------------------------------
# 2. Clamped plate, Kirchhoff, Ritz
# ---------------------------------------------------------------------------

def clamped_plate_matrices(n_terms, a_over_b=1.0, nu=0.3):
    """Nondimensional Ritz matrices of the clamped isotropic Kirchhoff plate.

    Basis ``X_m(x/a) Y_n(y/b)``, m, n = 1..n_terms (beam modes of :func:`clamped_beam_basis`),
    index ``(m-1) * n_terms + (n-1)``. With r = a/b and the energy
    ``a^4/D int (w_xx^2 + w_yy^2 + 2 nu w_xx w_yy + 2 (1-nu) w_xy^2)`` in (xi, eta):

    Returns
    -------
    K : ndarray, shape (N, N)
        Bending stiffness, N = n_terms^2 (units of D / a^4 per unit area in xi, eta).
    M : ndarray, shape (N, N)
        Mass (identity: the basis is orthonormal).
    Ax, Ay : ndarray, shape (N, N)
        ``int phi_i d phi_j / d xi`` and ``r int phi_i d phi_j / d eta``: flow along x and y.
    labels : ndarray of int, shape (N, 2)
        (m, n) of each basis function.
    """
    E, _ = clamped_beam_basis(n_terms)
    r = float(a_over_b)
    I = E["00"]
    kr = np.kron
    K = (kr(E["22"], I) + r**4 * kr(I, E["22"])
         + nu * r**2 * (kr(E["20"], E["20"].T) + kr(E["20"].T, E["20"]))
         + 2.0 * (1.0 - nu) * r**2 * kr(E["11"], E["11"]))
    K = 0.5 * (K + K.T)
    M = kr(I, I)
    Ax = kr(E["01"], I)
    Ay = r * kr(I, E["01"])
    m, n = np.meshgrid(np.arange(1, n_terms + 1), np.arange(1, n_terms + 1), indexing="ij")
    return K, M, Ax, Ay, np.column_stack([m.ravel(), n.ravel()])


def plate_modes(K, M, labels):
    """Eigenmodes of (K, M) with a unique (m, n) label each.

    The basis products X_m Y_n have x-parity (-1)^(m+1) and y-parity (-1)^(n+1) about the
    panel centre and K, M keep parities apart, so each of the four parity classes is solved on
    its own (modes of different classes, e.g. the degenerate (1,2)/(2,1) of a square, never
    mix). Within a class the labels are a one-to-one assignment of basis products to modes that
    maximises the sum of squared coefficients (scipy linear_sum_assignment), so no label is used
    twice even where modes are mixtures such as (1,3) +- (3,1).

    Returns
    -------
    omega2 : ndarray, shape (N,)
        Squared frequencies in units of omega0^2 = D / (rho h a^4), ascending.
    V : ndarray, shape (N, N)
        M-orthonormal modes (columns).
    mn : ndarray of int, shape (N, 2)
        Labels.
    margin : ndarray, shape (N,)
        Ratio of the largest to the second-largest |coefficient| (label confidence).
    """
    from scipy.optimize import linear_sum_assignment
    N = K.shape[0]
    cls = (labels[:, 0] % 2) * 2 + labels[:, 1] % 2
    om2 = np.empty(N); V = np.zeros((N, N)); mn = np.empty((N, 2), int); margin = np.empty(N)
    col = 0
    for c in np.unique(cls):
        sel = np.flatnonzero(cls == c)
        w2, v = sla.eigh(K[np.ix_(sel, sel)], M[np.ix_(sel, sel)])
        rows, cols = linear_sum_assignment(-(v**2).T)            # mode -> basis function
        srt = np.sort(np.abs(v), axis=0)
        k = slice(col, col + sel.size)
        om2[k] = w2
        V[sel, k] = v
        mn[k] = labels[sel[cols[np.argsort(rows)]]]
        margin[k] = srt[-1] / srt[-2]
        col += sel.size
    order = np.argsort(om2, kind="stable")
    return om2[order], V[:, order], mn[order], margin[order]


def select_mn(mn, mn_max):
    """Indices of the lowest mode of each label with m <= M, n <= N (modes ascending)."""
    keep = np.flatnonzero((mn[:, 0] <= mn_max[0]) & (mn[:, 1] <= mn_max[1]))
    _, first = np.unique(mn[keep], axis=0, return_index=True)
    return keep[np.sort(first)]


def max_growth(lam, K, Ax, Ay, yaw_deg, ca):
    """Largest Re(s) [omega0] of ``s^2 + g s + mu = 0`` over the eigenvalues mu of K + lam A (M = I).

    Exact for damping proportional to the identity mass, g = sqrt(ca lam).

    Returns
    -------
    sigma, omega : float
        Re(s) and |Im(s)| of the most unstable root, in units of omega0.
    """
    al = np.deg2rad(yaw_deg)
    mu = np.linalg.eigvals(K + lam * (np.cos(al) * Ax + np.sin(al) * Ay))
    g = np.sqrt(max(ca, 0.0) * max(lam, 0.0))
    root = np.sqrt(g**2 - 4.0 * mu.astype(complex))
    s = np.concatenate([0.5 * (-g + root), 0.5 * (-g - root)])
    j = int(np.argmax(s.real))
    return float(s[j].real), float(abs(s[j].imag))


def flutter_scan(K, Ax, Ay, yaw_deg=0.0, ca=0.0, lam_step=5.0, lam_max=2.0e4, rtol=1e-10):
    """Smallest lambda with Re(s) > 1e-9 sqrt(max omega^2): upward scan, then bisection.

    Returns
    -------
    lambda_cr, omega_f : float
        Critical lambda [-] and flutter frequency [omega0].
    """
    tiny = 1e-9 * np.sqrt(np.max(np.abs(np.diag(K))))
    unstable = lambda lam: max_growth(lam, K, Ax, Ay, yaw_deg, ca)[0] > tiny   # noqa: E731
    lo, hi = 0.0, lam_step
    while not unstable(hi):
        lo, hi = hi, hi + lam_step
        if hi > lam_max:
            raise RuntimeError(f"no flutter found below lambda = {lam_max}")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi, max_growth(hi, K, Ax, Ay, yaw_deg, ca)[1]


def ritz_flutter_clamped(n_terms, a_over_b=1.0, nu=0.3, yaw_deg=0.0, ca=0.0, mn_max=None, n_lowest=None,
                         **scan):
    """Critical lambda of the clamped isotropic Kirchhoff plate under first-order piston theory.

    Parameters
    ----------
    n_terms : int
        Ritz functions per direction (n_terms^2 unknowns).
    a_over_b : float
        Aspect ratio a/b [-].
    nu : float
        Poisson ratio [-].
    yaw_deg : float
        Flow angle from the x axis [deg].
    ca : float
        Aerodynamic damping coefficient c_a = g_a^2 / lambda [-].
    mn_max : (int, int) or None
        If given, project onto the lowest plate mode of each label (m, n), m <= M, n <= N
        (like the FE modal model with ``modes.mn_max``); None keeps the whole Ritz space.
    n_lowest : int or None
        If given (and mn_max is None), project onto the lowest n_lowest plate modes (the FE's
        ``modes.count`` selection; cut it in a frequency gap).

    Returns
    -------
    dict
        ``lambda_cr``, ``omega_f`` [omega0], ``omega`` (the retained modes' frequencies [omega0]),
        ``mn`` (their labels), ``label_margin`` (min top/second coefficient ratio of them).
    """
    K, M, Ax, Ay, labels = clamped_plate_matrices(n_terms, a_over_b, nu)
    om2, V, mn, margin = plate_modes(K, M, labels)
    if mn_max is not None:
        idx = select_mn(mn, mn_max)
    else:
        idx = np.arange(om2.size if n_lowest is None else n_lowest)
    P = V[:, idx]
    Kr, Axr, Ayr = np.diag(om2[idx]), P.T @ Ax @ P, P.T @ Ay @ P
    lam, om = flutter_scan(Kr, Axr, Ayr, yaw_deg, ca, **scan)
    return {"lambda_cr": lam, "omega_f": om, "omega": np.sqrt(om2[idx]), "mn": mn[idx],
            "label_margin": float(margin[idx].min())}


# ---------------------------------------------------------------------------
# 3. SS plate with FSDT (Mindlin) and rotary inertia: exact modal Galerkin
# ---------------------------------------------------------------------------

def fsdt_flutter_ss(a_over_b, h_over_a, n_x_modes, n_y_modes, nu=0.3, kappa=5.0 / 6.0,
                    yaw_deg=0.0, ca=0.0, n_lowest=None, **scan):
    """Critical lambda of the hard-SS isotropic Mindlin plate, modal Galerkin on the exact modes.

    For each (m, n) the lowest (flexural) root of the 3 x 3 Navier problem in (W, X, Y) gives
    the mode ``w = W sin sin``, rotations ``X cos(m pi xi) sin(n pi eta)``,
    ``Y sin cos``. With W = 1 the modal mass is ``(1 + (I2/I0)(X^2 + Y^2)) / 4`` and the modal
    stiffness ``omega^2`` times that; the aerodynamic matrices and the damping act on w only and
    are the Kirchhoff ones. Everything is nondimensional with ``D = E h^3/(12 (1-nu^2))``:
    lengths / a, frequencies / omega0.

    ``h_over_a = 0`` is the Kirchhoff limit (no shear, no rotary inertia).
    ``n_lowest`` keeps only the lowest n_lowest of the n_x_modes * n_y_modes modes (the FE's
    ``modes.count`` selection; cut it in a frequency gap).

    Returns
    -------
    lambda_cr, omega_f : float
    """
    r = float(a_over_b)
    if h_over_a == 0.0:
        h_over_a = None
    pairs = [(m, n) for m in range(1, n_x_modes + 1) for n in range(1, n_y_modes + 1)]
    om2, mass = [], []
    for m, n in pairs:
        al, be = m * np.pi, n * np.pi * r
        if h_over_a is None:
            om2.append((al**2 + be**2) ** 2)
            mass.append(1.0)
            continue
        # nondimensional: D = 1, I0 = 1 (rho h), a = 1
        Gs = kappa * 6.0 * (1.0 - nu) / h_over_a**2     # kappa G h a^2 / D, G = E/(2(1+nu))
        I2 = h_over_a**2 / 12.0                          # rho h^3/12 / (rho h a^2)
        S = np.array([[Gs * (al**2 + be**2), Gs * al, Gs * be],
                      [Gs * al, al**2 + 0.5 * (1 - nu) * be**2 + Gs, 0.5 * (1 + nu) * al * be],
                      [Gs * be, 0.5 * (1 + nu) * al * be, be**2 + 0.5 * (1 - nu) * al**2 + Gs]])
        w2, vec = sla.eigh(S, np.diag([1.0, I2, I2]))
        v = vec[:, 0] / vec[0, 0]
        om2.append(w2[0])
        mass.append(1.0 + I2 * (v[1] ** 2 + v[2] ** 2))
    om2, mass = np.array(om2), np.array(mass)

    def coupling(N):
        i = np.arange(1, N + 1)[:, None]
        j = np.arange(1, N + 1)[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where((i + j) % 2 == 1, 4.0 * i * j / (i**2 - j**2), 0.0)

    Ax = np.kron(coupling(n_x_modes), np.eye(n_y_modes))
    Ay = r * np.kron(np.eye(n_x_modes), coupling(n_y_modes))
    # mass-normalise: q = sqrt(mass) q~; the damping acts on the w-mass (1) only
    s = 1.0 / np.sqrt(mass)
    Kt = np.diag(om2)
    Axt, Ayt = s[:, None] * Ax * s[None, :], s[:, None] * Ay * s[None, :]
    Gt = np.diag(1.0 / mass)
    keep = np.argsort(om2, kind="stable")[:n_lowest] if n_lowest is not None else np.arange(om2.size)
    ix = np.ix_(keep, keep)
    return _flutter_general(Kt[ix], Axt[ix], Ayt[ix], Gt[ix], yaw_deg, ca, **scan)


def _flutter_general(K, Ax, Ay, G, yaw_deg, ca, lam_step=5.0, lam_max=2.0e4, rtol=1e-10):
    """Flutter scan of ``c'' + g G c' + (K + lam A) c = 0`` (unit mass) by the 2N state matrix."""
    N = K.shape[0]
    al = np.deg2rad(yaw_deg)
    tiny = 1e-9 * np.sqrt(np.max(np.diag(K)))

    def growth(lam):
        g = np.sqrt(ca * lam)
        S = np.block([[np.zeros((N, N)), np.eye(N)],
                      [-(K + lam * (np.cos(al) * Ax + np.sin(al) * Ay)), -g * G]])
        ev = np.linalg.eigvals(S)
        j = int(np.argmax(ev.real))
        return float(ev[j].real), float(abs(ev[j].imag))

    lo, hi = 0.0, lam_step
    while growth(hi)[0] <= tiny:
        lo, hi = hi, hi + lam_step
        if hi > lam_max:
            raise RuntimeError(f"no flutter found below lambda = {lam_max}")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if growth(mid)[0] > tiny else (mid, hi)
    return hi, growth(hi)[1]
