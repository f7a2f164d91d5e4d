"""Independent Ritz/Galerkin references for the simply supported isotropic plate (tests only).

Nothing here imports the finite-element code: numpy and scipy only, so that the
FE results can be checked against it.

Two references:

* :func:`duffing_gamma` -- single-mode (1,1) Duffing coefficient of a von Karman
  plate, in-plane field solved by Ritz.
* :func:`galerkin_flutter_ss` -- classical linear panel flutter with first-order
  piston theory (paper eq. 9), Galerkin on ``sin(m pi x/a) sin(n pi y/b)``.
"""
from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------------------
# 1. Single-mode Duffing coefficient
# ---------------------------------------------------------------------------

#: in-plane boundary conditions understood by :func:`duffing_gamma`
EDGE_CONDITIONS = ("immovable", "normal_immovable")


def _family(kind, n_terms, length, parity):
    """Wave numbers of a 1-D trigonometric family with the wanted parity about L/2.

    Parameters
    ----------
    kind : {"sin", "cos"}
        ``sin(k pi s / L)`` with k >= 1 or ``cos(k pi s / L)`` with k >= 0.
    n_terms : int
        Number of retained terms.
    length : float
        Interval length L [m].
    parity : {+1, -1}
        +1 keeps functions symmetric about L/2, -1 antisymmetric ones.

    Returns
    -------
    k : ndarray, shape (n_terms,)
        Integer wave numbers.
    """
    # sin(k pi (L - s)/L) = -(-1)^k sin(.),  cos(k pi (L - s)/L) = (-1)^k cos(.)
    start = 1 if kind == "sin" else 0
    k = np.arange(start, start + 2 * n_terms + 2)
    sign = -((-1.0) ** k) if kind == "sin" else (-1.0) ** k
    return k[sign == parity][:n_terms]


def _eval_family(kind, k, s, length):
    """Values and first derivatives of a trigonometric family at points ``s``.

    Returns
    -------
    f, df : ndarray, shape (len(k), len(s))
        Function values [-] and derivatives [1/m].
    """
    arg = np.outer(k, s) * np.pi / length
    kk = (k * np.pi / length)[:, None]
    if kind == "sin":
        return np.sin(arg), kk * np.cos(arg)
    return np.cos(arg), -kk * np.sin(arg)


def _gauss(n, length):
    """Gauss-Legendre points [m] and weights [m] on ``[0, length]``."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * length * (x + 1.0), 0.5 * length * w


def membrane_quartic_coefficient(a, b, h, E, nu, n_terms=24, edges="immovable"):
    """Minimised membrane energy per W^4 for ``w = W sin(pi x/a) sin(pi y/b)``.

    The in-plane field is ``u = W^2 sum U_kl f_k(x) g_l(y)`` (v likewise) and the
    energy ``U_m = 1/2 int (e_m + e_theta)^T A (e_m + e_theta) dA`` is minimised
    over the coefficients; ``U_m = C W^4`` exactly, and C is returned.

    Parameters
    ----------
    a, b : float
        Plate length along x and width along y [m].
    h : float
        Thickness [m].
    E, nu : float
        Young's modulus [Pa] and Poisson ratio [-].
    n_terms : int
        Ritz terms per direction and per in-plane field (after the parity
        selection, so the problem has ``2 n_terms**2`` unknowns).
    edges : {"immovable", "normal_immovable"}
        ``"immovable"``: u = v = 0 on all edges, basis ``sin sin`` for both u and v.
        ``"normal_immovable"``: only the normal displacement vanishes (u = 0 on
        x = 0, a; v = 0 on y = 0, b), tangential motion free (Chu & Herrmann);
        basis ``sin(k pi x/a) cos(l pi y/b)`` for u and ``cos sin`` for v.

    Returns
    -------
    C : float
        Membrane energy coefficient [J/m^4]: ``U_m = C W^4``.
    C0 : float
        The same with u = v = 0 everywhere (fully restrained) [J/m^4].
    """
    if edges not in EDGE_CONDITIONS:
        raise ValueError(f"`edges` must be one of {EDGE_CONDITIONS}, got {edges!r}.")
    if n_terms < 1:
        raise ValueError("`n_terms` must be a positive integer.")
    A11 = E * h / (1.0 - nu**2)
    A12 = nu * A11
    A66 = E * h / (2.0 * (1.0 + nu))
    # u is odd about x = a/2 and even about y = b/2; v the reverse (w^2 is even-even)
    if edges == "immovable":
        ux, uy, vx, vy = "sin", "sin", "sin", "sin"
    else:
        ux, uy, vx, vy = "sin", "cos", "cos", "sin"
    ku = _family(ux, n_terms, a, -1), _family(uy, n_terms, b, +1)
    kv = _family(vx, n_terms, a, +1), _family(vy, n_terms, b, -1)
    kmax = max(int(np.max(k)) for k in (*ku, *kv)) + 2
    nq = 2 * kmax + 40  # Gauss is exponentially accurate for these trig integrands
    x, wx = _gauss(nq, a)
    y, wy = _gauss(nq, b)

    # 1-D basis values: (value, derivative) for u and v in x and y
    Fu, dFu = _eval_family(ux, ku[0], x, a)
    Gu, dGu = _eval_family(uy, ku[1], y, b)
    Fv, dFv = _eval_family(vx, kv[0], x, a)
    Gv, dGv = _eval_family(vy, kv[1], y, b)

    def ix(p, q):
        return (p * wx) @ q.T

    def iy(p, q):
        return (p * wy) @ q.T

    # u_x = dFu (x) Gu, u_y = Fu (x) dGu, v_x = dFv (x) Gv, v_y = Fv (x) dGv
    Kuu = A11 * np.kron(ix(dFu, dFu), iy(Gu, Gu)) + A66 * np.kron(ix(Fu, Fu), iy(dGu, dGu))
    Kvv = A11 * np.kron(ix(Fv, Fv), iy(dGv, dGv)) + A66 * np.kron(ix(dFv, dFv), iy(Gv, Gv))
    Kuv = A12 * np.kron(ix(dFu, Fv), iy(Gu, dGv)) + A66 * np.kron(ix(Fu, dFv), iy(dGu, Gv))

    # von Karman slope terms for W = 1, each a product of 1-D factors
    pa, pb = np.pi / a, np.pi / b
    sx, cx = np.sin(pa * x), np.cos(pa * x)
    sy, cy = np.sin(pb * y), np.cos(pb * y)
    # p_x = th_x^2/2, p_y = th_y^2/2, p_xy = th_x th_y
    px = (0.5 * pa**2 * cx**2, sy**2)
    py = (0.5 * pb**2 * sx**2, cy**2)
    pxy = (pa * pb * cx * sx, sy * cy)

    def load(p, F, G):
        return np.kron((F * wx) @ p[0], (G * wy) @ p[1])

    fu = (A11 * load(px, dFu, Gu) + A12 * load(py, dFu, Gu) + A66 * load(pxy, Fu, dGu))
    fv = (A12 * load(px, Fv, dGv) + A11 * load(py, Fv, dGv) + A66 * load(pxy, dFv, Gv))

    def ii(p, q):
        return float(np.sum(p[0] * q[0] * wx) * np.sum(p[1] * q[1] * wy))

    C0 = 0.5 * (A11 * (ii(px, px) + ii(py, py)) + 2.0 * A12 * ii(px, py) + A66 * ii(pxy, pxy))
    K = np.block([[Kuu, Kuv], [Kuv.T, Kvv]])
    f = np.concatenate([fu, fv])
    # U = C0 + f.c + c.K.c/2, minimum at c = -K^-1 f
    C = C0 - 0.5 * f @ np.linalg.solve(K, f)
    return float(C), float(C0)


def duffing_gamma(a, b, h, E, nu, n_terms=24, edges="immovable"):
    """Duffing coefficient of mode (1,1) of a simply supported von Karman plate.

    With ``w = W sin(pi x/a) sin(pi y/b)`` and classical bending, the Lagrange
    equation is ``W'' + omega^2 (W + gamma W^3 / h^2) = 0`` with
    ``omega^2 = D pi^4 (1/a^2 + 1/b^2)^2 / (rho h)``; here
    ``gamma = 16 C h^2 / (a b D pi^4 (1/a^2 + 1/b^2)^2)`` where ``U_m = C W^4``
    (:func:`membrane_quartic_coefficient`). gamma does not depend on rho.

    Parameters
    ----------
    a, b, h : float
        Length, width, thickness [m].
    E, nu : float
        Young's modulus [Pa], Poisson ratio [-].
    n_terms : int
        Ritz terms per direction (see :func:`membrane_quartic_coefficient`).
    edges : {"immovable", "normal_immovable"}
        In-plane edge condition (the FE model's simply supported edges are ``"immovable"``).

    Returns
    -------
    gamma : float
        Dimensionless cubic coefficient [-].
    """
    C, _ = membrane_quartic_coefficient(a, b, h, E, nu, n_terms, edges)
    D = E * h**3 / (12.0 * (1.0 - nu**2))
    return 16.0 * C * h**2 / (a * b * D * np.pi**4 * (1.0 / a**2 + 1.0 / b**2) ** 2)


def linear_frequency_squared(a, b, h, E, nu, rho):
    """Squared circular frequency [rad^2/s^2] of mode (1,1): ``D pi^4 (1/a^2+1/b^2)^2/(rho h)``."""
    D = E * h**3 / (12.0 * (1.0 - nu**2))
    return D * np.pi**4 * (1.0 / a**2 + 1.0 / b**2) ** 2 / (rho * h)


# ---------------------------------------------------------------------------
# 2. Linear panel flutter, Galerkin
# ---------------------------------------------------------------------------

def _coupling(n):
    """``X[i, m] = 2 int_0^1 sin(i pi s) d/ds sin(m pi s) ds`` for i, m = 1..n.

    Equals ``4 i m / (i^2 - m^2)`` when i + m is odd, else 0 (antisymmetric).
    """
    i = np.arange(1, n + 1)[:, None]
    m = np.arange(1, n + 1)[None, :]
    odd = (i + m) % 2 == 1
    with np.errstate(divide="ignore", invalid="ignore"):
        X = np.where(odd, 4.0 * i * m / (i**2 - m**2), 0.0)
    return X


def galerkin_matrices(a_over_b, n_x_modes, n_y_modes=1):
    """Nondimensional Galerkin matrices of the SS plate under piston theory.

    Modes ``sin(m pi xi) sin(n pi eta)`` (xi = x/a, eta = y/b), ordered with n
    fastest: index ``(m-1) * n_y_modes + (n-1)``. Normalised by the modal mass
    ``int phi^2 = 1/4``, the equations in tau = omega0 t read
    ``q'' + g_a q' + (K + lam (cos a Ax + sin a Ay)) q = 0``.

    Returns
    -------
    K : ndarray, shape (N, N)
        ``diag(pi^4 (m^2 + (a/b)^2 n^2)^2)``, N = n_x_modes * n_y_modes.
    Ax, Ay : ndarray, shape (N, N)
        Aerodynamic stiffness for flow along x and along y (Ay includes a/b).
    modes : ndarray, shape (N, 2)
        (m, n) of each degree of freedom.
    """
    r = float(a_over_b)
    m, n = np.meshgrid(np.arange(1, n_x_modes + 1), np.arange(1, n_y_modes + 1), indexing="ij")
    modes = np.column_stack([m.ravel(), n.ravel()])
    K = np.diag(np.pi**4 * (modes[:, 0] ** 2 + r**2 * modes[:, 1] ** 2) ** 2)
    Ax = np.kron(_coupling(n_x_modes), np.eye(n_y_modes))
    Ay = r * np.kron(np.eye(n_x_modes), _coupling(n_y_modes))
    return K, Ax, Ay, modes


def growth_rate(lam, K, Ax, Ay, yaw_deg=0.0, ca=0.0):
    """Largest real part and its imaginary part of the damped modal eigenvalues.

    Returns
    -------
    sigma, omega : float
        Re and |Im| of the eigenvalue s (in units of omega0) with largest Re.
    """
    al = np.deg2rad(yaw_deg)
    Kl = K + lam * (np.cos(al) * Ax + np.sin(al) * Ay)
    g = np.sqrt(ca * lam)
    N = K.shape[0]
    S = np.block([[np.zeros((N, N)), np.eye(N)], [-Kl, -g * np.eye(N)]])
    s = np.linalg.eigvals(S)
    j = np.argmax(s.real)
    return float(s[j].real), float(abs(s[j].imag))


def galerkin_flutter_ss(a_over_b, n_x_modes, n_y_modes=1, yaw_deg=0.0, ca=0.0,
                        lam_step=2.0, lam_max=2.0e4, rtol=1e-10):
    """Critical dynamic pressure of a SS isotropic Kirchhoff plate (piston theory).

    lambda_cr is the smallest lambda = 2 q a^3/(beta D) at which the damped
    modal system (g_a = sqrt(ca lambda)) has an eigenvalue with positive real
    part: a scan from 0 in steps of ``lam_step`` then bisection.

    Parameters
    ----------
    a_over_b : float
        Aspect ratio a/b [-], a along x.
    n_x_modes, n_y_modes : int
        Number of half-waves m = 1..n_x_modes, n = 1..n_y_modes.
    yaw_deg : float
        Flow yaw angle [deg] from the x axis.
    ca : float
        Aerodynamic damping coefficient c_a = g_a^2/lambda [-].

    Returns
    -------
    lambda_cr : float
        Critical nondimensional dynamic pressure [-].
    omega_f : float
        Flutter frequency / omega0, omega0 = sqrt(D/(rho h a^4)) [-].
    """
    K, Ax, Ay, _ = galerkin_matrices(a_over_b, n_x_modes, n_y_modes)
    scale = np.sqrt(np.max(np.diag(K)))

    def unstable(lam):
        sig, _ = growth_rate(lam, K, Ax, Ay, yaw_deg, ca)
        # undamped eigenvalues are imaginary only up to round-off of |s| ~ scale
        return sig > 1e-9 * scale

    lo = 0.0
    hi = lam_step
    while not unstable(hi):
        lo, hi = hi, hi + lam_step
        if hi > lam_max:
            raise RuntimeError(f"no flutter found below lambda = {lam_max}")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    _, om = growth_rate(hi, K, Ax, Ay, yaw_deg, ca)
    return hi, om
