"""LQR and steady Kalman-filter gains from continuous algebraic Riccati equations (paper eqs. 25-28).

Conventions
-----------
* LQR: ``u = -K x`` with ``K = R^-1 B^T S`` and ``A^T S + S A - S B R^-1 B^T S + Q = 0``.
* Kalman: the *filter* gain of the continuous filter
  ``x_hat' = A x_hat + B u + K_e (y - C x_hat)``, ``K_e = P C^T R_e^-1`` with
  ``A P + P A^T - P C^T R_e^-1 C P + Q_e = 0`` (not a discrete predictor gain).

Solution and checks
-------------------
1. PBH test (`pbh_report`) of every unstable or marginal eigenvalue of ``A``: when one of them
   cannot be controlled (LQR) or observed (Kalman), no stabilising solution exists and
   `NumericalError` names those modes, their (m, n) labels and symmetry family.
2. ``scipy.linalg.solve_continuous_are`` (Schur method) on symmetrised weights.
3. One Newton-Kleinman step: with ``K_0 = R^-1 B^T S_0`` and the closed-loop matrix
   ``F = A - B K_0`` (Hurwitz when ``S_0`` is stabilising), solve the Lyapunov equation
   ``F^T S_1 + S_1 F + Q + K_0^T R K_0 = 0``; ``S_1`` is kept only if its Lyapunov residual
   passes and its Riccati residual is lower than that of ``S_0``.  Its Riccati residual is
   exactly the Lyapunov residual minus ``(S_1 - S_0) G (S_1 - S_0)``, ``G = B R^-1 B^T``:
   round-off of a backward-stable Lyapunov solve plus a term quadratic in the Schur error.
4. Acceptance: the backward-error residual (`riccati_residual`) is at most `residual_tol` and
   ``A - B K`` is Hurwitz.

Residual measure (a normwise backward error: the residual relative to the size of its terms)::

    rho(S) = ||A^T S + S A - S G S + Q||_F / (||A^T S||_F + ||S A||_F + ||S G S||_F + ||Q||_F)

It is 0 for the exact solution, at most 1 for any S, and unchanged (up to round-off) when
Q and R are scaled together, the states are scaled uniformly (``x -> alpha x``) or rotated
(``x -> U x``, U orthogonal), or the inputs are scaled (a non-uniform state scaling does change
it, which is why it is evaluated in the omega-scaled coordinates of
`panelflutter_cli.control.statespace`); the former ``||.||_F / ||Q||_F`` grew
with ``||S A|| / ||Q||`` (1e9 for weakly sensed models), so round-off looked like failure.
The Lyapunov check uses the same form, ``||F^T X + X F + W||_F / (||F^T X||_F + ||X F||_F + ||W||_F)``.

Threshold: the Schur-based (Bartels-Stewart) Lyapunov solve of step 3 works with orthogonal
transformations, so its residual is of order ``c N eps`` of these terms with c a small constant,
whatever the conditioning; the quadratic term is of order ``(eps cond)^2``.  `residual_tol` is ``RESIDUAL_C N eps`` with
``RESIDUAL_C = 1000``: 7.1e-12 for the 32-state (16-mode) models.  Measured (see
``tests/test_lqr.py::test_residual_margin_on_real_design_models`` for the recipe) on the LE/TE and
composite piezo design models at several lambdas and yaws, 1 and 2 BLAS threads and 1e-13
relative perturbations of the modal matrices (108 designs): at most 0.8 N eps after the Newton
step (1.0 N eps on the 9-mode quick model), so the threshold is 1000 times the largest measured
value.  The bare Schur solve alone measured up to
1.5e5 N eps (the 100-sensor Kalman filter of the all-cells placement model): the Newton step
is what makes those designs pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from panelflutter_cli.errors import NumericalError

EPS = float(np.finfo(float).eps)

RESIDUAL_C = 1000.0
"""Residual threshold in units of ``N eps`` (see the module notes)."""

PBH_TOL = 1e-8
"""Relative PBH margin at or below which an eigenvalue counts as uncontrollable / unobservable.

Round-off puts the margin of an exactly uncontrollable mode at 1e-15..1e-14 (y-symmetric LE/TE
patches, n-even modes); the controllable unstable modes of the 108 measured designs (see
`residual_tol`) have margins >= 0.029 (and >= 0.038 on the 6 x 6 quick model).
The same tolerance, times ``||A||_2``, defines a marginal eigenvalue (``Re >= -PBH_TOL ||A||``).
"""

FAMILY_TOL = 1e-6
"""An eigenvector lies in a parity family when the rest carries at most this amplitude fraction."""

# family -> (shape of its modes, input/output layout that cannot reach them)
FAMILIES = {
    "n even": ("antisymmetric about y = b/2", "mirror-symmetric about y = b/2"),
    "n odd": ("symmetric about y = b/2", "antisymmetric about y = b/2"),
    "m even": ("antisymmetric about x = a/2", "mirror-symmetric about x = a/2"),
    "m odd": ("symmetric about x = a/2", "antisymmetric about x = a/2"),
}


def _sym(M: np.ndarray) -> np.ndarray:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    return 0.5 * (M + M.T)


def _check_square(M: np.ndarray, n: int, name: str) -> None:
    if M.shape != (n, n):
        raise ValueError(f"`{name}` must have shape ({n}, {n}), got {M.shape}.")


def _fro(M) -> float:
    return float(np.linalg.norm(M))


def residual_tol(n_states: int) -> float:
    """Default acceptance threshold of `riccati_residual`: ``RESIDUAL_C * N * eps`` (module notes)."""
    return RESIDUAL_C * max(int(n_states), 1) * EPS


def riccati_residual(A, B, Q, R, S) -> float:
    """Backward-error residual of ``A^T S + S A - S B R^-1 B^T S + Q = 0``.

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    Q : ndarray, shape (N, N)
    R : ndarray, shape (m, m)
    S : ndarray, shape (N, N)

    Returns
    -------
    float
        ``||res||_F / (||A^T S||_F + ||S A||_F + ||S G S||_F + ||Q||_F)`` with
        ``G = B R^-1 B^T``; 0 when every term vanishes.
    """
    A, B, Q, R, S = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (A, B, Q, R, S))
    SB = S @ B
    ATS, SA, SGS = A.T @ S, S @ A, SB @ np.linalg.solve(R, SB.T)
    den = _fro(ATS) + _fro(SA) + _fro(SGS) + _fro(Q)
    return _fro(ATS + SA - SGS + Q) / den if den > 0 else 0.0


def lyapunov_residual(F, X, W) -> float:
    """Backward-error residual of ``F^T X + X F + W = 0``, shapes (N, N).

    ``||F^T X + X F + W||_F / (||F^T X||_F + ||X F||_F + ||W||_F)`` (0 when all terms vanish).
    """
    FTX, XF = F.T @ X, X @ F
    den = _fro(FTX) + _fro(XF) + _fro(W)
    return _fro(FTX + XF + W) / den if den > 0 else 0.0


# ----------------------------------------------------------------------------- PBH diagnostics

@dataclass(frozen=True)
class PBHMode:
    """One unstable or marginal eigenvalue of the design model and its PBH margins.

    Attributes
    ----------
    eigenvalue : complex
        Eigenvalue of ``A`` [1/s] (one of each conjugate pair, ``Im >= 0``).
    modes : tuple of (str, float)
        Labels of the modes carrying at least 10 % of the eigenvector (largest first) and their
        shares (energy fractions in the state coordinates; ``|x_r|^2 + |x_n+r|^2`` per mode in
        the second-order layout).
    families : tuple of str
        Parity families (keys of `FAMILIES`) that hold the whole eigenvector (all but
        `FAMILY_TOL` of its amplitude).
    ctrb, obsv : float or None
        Relative PBH margins ``sigma_min([A/a - s/a I, B/||B||])`` and
        ``sigma_min([A/a - s/a I; C/||C||])`` with ``a = ||A||_2`` (None when B / C not given);
        0 when the eigenvalue is uncontrollable / unobservable.
    """

    eigenvalue: complex
    modes: tuple
    families: tuple
    ctrb: float | None
    obsv: float | None

    @property
    def label(self) -> str:
        """Dominant mode label."""
        return self.modes[0][0]

    def describe(self) -> str:
        """E.g. ``"(2,2) 58% + (1,2) 41% at 85.1+-1224.4j 1/s"``."""
        s = self.eigenvalue
        ev = f"{s.real:.4g}" + (f"+-{s.imag:.5g}j" if s.imag > 0 else "")
        return " + ".join(f"{lab} {100 * w:.0f}%" for lab, w in self.modes) + f" at {ev} 1/s"


@dataclass(frozen=True)
class PBHReport:
    """PBH (Popov-Belevitch-Hautus) tests of the unstable and marginal eigenvalues of ``A``.

    Attributes
    ----------
    critical : tuple of PBHMode
        Every eigenvalue with ``Re >= -tol ||A||_2`` (one of each conjugate pair).
    tol : float
        Margin at or below which a test fails.
    input_share, output_share : dict of str to float
        For each parity family, ``||B rows of its modes||_F / ||B||_F`` and
        ``||C columns of its modes||_F / ||C||_F`` (empty without (m, n) labels or B / C).
    """

    critical: tuple
    tol: float
    input_share: dict
    output_share: dict

    @property
    def uncontrollable(self) -> tuple:
        """Critical eigenvalues whose controllability margin is at most `tol`."""
        return tuple(c for c in self.critical if c.ctrb is not None and c.ctrb <= self.tol)

    @property
    def unobservable(self) -> tuple:
        """Critical eigenvalues whose observability margin is at most `tol`."""
        return tuple(c for c in self.critical if c.obsv is not None and c.obsv <= self.tol)

    @property
    def stabilizable(self) -> bool:
        return not self.uncontrollable

    @property
    def detectable(self) -> bool:
        return not self.unobservable

    def cause(self, kind: str) -> str:
        """Why the failing modes cannot be reached: ``kind`` "control" or "observe"."""
        bad = self.uncontrollable if kind == "control" else self.unobservable
        if not bad:
            return ""
        share = self.input_share if kind == "control" else self.output_share
        who, what = ("actuators", "force on") if kind == "control" else ("sensors", "output from")
        common = set(FAMILIES)
        for c in bad:
            common &= set(c.families)
        # families the inputs (outputs) do not reach explain the failure; name the others only
        # when none does
        blind = [f for f in sorted(common) if f in share and share[f] <= self.tol]
        parts = []
        for fam in blind or sorted(common):
            shape, layout = FAMILIES[fam]
            if fam in blind:
                parts.append(f"family {fam} (modes {shape}): the {who} act as if {layout} "
                             f"(their {what} the {fam.replace(' ', '-')} modes is {share[fam]:.1e} of the total)")
            else:
                parts.append(f"family {fam} (modes {shape})")
        return "; ".join(parts)

    def summary(self, kind: str) -> str:
        """One-sentence PBH verdict for an error message (``kind`` "control" or "observe")."""
        if not self.critical:
            return "PBH: the design model has no unstable or marginal eigenvalue"
        bad = self.uncontrollable if kind == "control" else self.unobservable
        verb = "controlled by the actuators" if kind == "control" else "observed by the sensors"
        if bad:
            msg = (f"{len(bad)} unstable or marginal mode{'s' if len(bad) > 1 else ''} cannot be {verb} (PBH margin <= {self.tol:.0e}): "
                   + "; ".join(f"{c.describe()} (margin {self._m(c, kind):.1e})" for c in bad))
            cause = self.cause(kind)
            return msg + (f"; {cause}" if cause else "")
        weakest = min(self.critical, key=lambda c: self._m(c, kind))
        return (f"PBH: every unstable or marginal mode ({len(self.critical)}) can be {verb}; the least is "
                f"{weakest.describe()} (margin {self._m(weakest, kind):.1e})")

    @staticmethod
    def _m(c: PBHMode, kind: str) -> float:
        v = c.ctrb if kind == "control" else c.obsv
        return float("nan") if v is None else v


def _label_strings(mode_labels, n_groups: int) -> tuple[list, list]:
    """Label strings and (m, n) pairs (None where unlabelled) of the mode groups."""
    if mode_labels is None:
        return [f"state {k}" for k in range(n_groups)], [None] * n_groups
    labs = list(mode_labels)
    strings, pairs = [], []
    for k, lab in enumerate(labs):
        if isinstance(lab, str):
            strings.append(lab); pairs.append(None)
            continue
        mn = tuple(int(v) for v in np.asarray(lab).ravel()[:2])
        if len(mn) == 2 and min(mn) >= 1:
            strings.append(f"({mn[0]},{mn[1]})"); pairs.append(mn)
        else:
            strings.append(f"mode {k} (unlabelled)"); pairs.append(None)
    return strings, pairs


def _in_family(fam: str, mn) -> bool:
    if mn is None:
        return False
    v = mn[0] if fam.startswith("m") else mn[1]
    return (v % 2 == 0) == fam.endswith("even")


def pbh_report(A, B=None, C=None, mode_labels=None, tol: float = PBH_TOL) -> PBHReport:
    """PBH rank tests of the unstable and marginal eigenvalues of a design model.

    For each eigenvalue ``s`` of ``A`` with ``Re s >= -tol ||A||_2`` the smallest singular value
    of ``[A - s I, B]`` (controllability) and of ``[A - s I; C]`` (observability) is computed
    after scaling ``A`` and ``s`` by ``||A||_2`` and ``B``, ``C`` to unit 2-norm, so that the
    margin is a relative distance to an uncontrollable / unobservable pair (invariant under time,
    input and output scaling and orthogonal state changes; the design model's omega scaling
    makes the states comparable).

    Parameters
    ----------
    A : array_like, shape (N, N)
        System matrix [1/s].
    B : array_like, shape (N, m), optional
        Input matrix (controllability tests when given).
    C : array_like, shape (p, N), optional
        Output matrix (observability tests when given).
    mode_labels : None, sequence of length N/2 or N
        Labels of the modes: (m, n) integer pairs (``ModalModel.mn``; 0 or negative = unlabelled)
        or strings.  Length ``N/2``: the second-order layout of
        `panelflutter_cli.control.statespace.design_model` (states r and N/2 + r are mode r's
        ``omega_r q_r`` and ``q_r'``); length N: one label per state.  None: "state k".
    tol : float
        Margin at or below which a test fails (default `PBH_TOL`).

    Returns
    -------
    PBHReport
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[0]
    _check_square(A, N, "A")
    n_lab = N if mode_labels is None else len(mode_labels)
    if n_lab not in (N, N // 2) or (n_lab == N // 2 and 2 * n_lab != N):
        raise ValueError(f"`mode_labels` must have length {N // 2} (modes) or {N} (states), got {n_lab}.")
    groups = [np.array([r, n_lab + r]) if n_lab != N else np.array([r]) for r in range(n_lab)]
    strings, pairs = _label_strings(mode_labels, n_lab)
    a = float(np.linalg.norm(A, 2)) or 1.0
    Bh = Ch = None
    if B is not None:
        B = np.asarray(B, dtype=float).reshape(N, -1)
        nb = float(np.linalg.norm(B, 2))
        Bh = B / nb if nb > 0 else B
    if C is not None:
        C = np.asarray(C, dtype=float).reshape(-1, N)
        nc = float(np.linalg.norm(C, 2))
        Ch = C / nc if nc > 0 else C
    ev, V = np.linalg.eig(A)
    I = np.eye(N)
    crit = []
    for k in np.argsort(-ev.real, kind="stable"):
        s = ev[k]
        if s.real < -tol * a or s.imag < 0:
            continue
        Ms = A / a - (s / a) * I
        ctrb = None if Bh is None else float(np.linalg.svd(np.hstack([Ms, Bh.astype(complex)]), compute_uv=False)[-1])
        obsv = None if Ch is None else float(np.linalg.svd(np.vstack([Ms, Ch.astype(complex)]), compute_uv=False)[-1])
        p = np.array([np.sum(np.abs(V[g, k]) ** 2) for g in groups])
        p = p / p.sum()
        order = np.argsort(-p, kind="stable")
        modes = tuple((strings[r], float(p[r])) for r in order if p[r] >= 0.1) or ((strings[order[0]], float(p[order[0]])),)
        fams = tuple(f for f in FAMILIES
                     if np.sqrt(sum(p[r] for r in range(n_lab) if not _in_family(f, pairs[r]))) <= FAMILY_TOL)
        crit.append(PBHMode(eigenvalue=complex(s), modes=modes, families=fams, ctrb=ctrb, obsv=obsv))
    in_share, out_share = {}, {}
    if any(pr is not None for pr in pairs):
        for f in FAMILIES:
            rows = [i for r in range(n_lab) if _in_family(f, pairs[r]) for i in groups[r]]
            if not rows:
                continue
            if B is not None and _fro(B) > 0:
                in_share[f] = _fro(B[rows]) / _fro(B)
            if C is not None and _fro(C) > 0:
                out_share[f] = _fro(C[:, rows]) / _fro(C)
    return PBHReport(critical=tuple(crit), tol=float(tol), input_share=in_share, output_share=out_share)


# ----------------------------------------------------------------------------- Riccati solves

def _hurwitz(M: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(M))) and float(np.linalg.eigvals(M).real.max()) < 0.0


def kleinman_step(A, B, Q, R, S0):
    """One Newton-Kleinman step for ``A^T S + S A - S B R^-1 B^T S + Q = 0``.

    With ``K_0 = R^-1 B^T S_0`` and ``F = A - B K_0`` solves the Lyapunov equation
    ``F^T S_1 + S_1 F + Q + K_0^T R K_0 = 0`` (Bartels-Stewart).  The step is Newton's method on
    the Riccati operator: ``S_1 - S`` is quadratic in ``S_0 - S`` near the stabilising solution S.

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    Q : ndarray, shape (N, N)
    R : ndarray, shape (m, m)
    S0 : ndarray, shape (N, N)
        Current iterate; ``A - B K_0`` must be Hurwitz.

    Returns
    -------
    S1 : ndarray, shape (N, N) or None
        Symmetrised new iterate; None when ``A - B K_0`` is not Hurwitz (the step is undefined).
    lyap : float
        `lyapunov_residual` of the solve (nan when not attempted).
    """
    K0 = np.linalg.solve(R, B.T @ S0)
    F = A - B @ K0
    if not _hurwitz(F):
        return None, float("nan")
    W = Q + K0.T @ R @ K0
    S1 = solve_continuous_lyapunov(F.T, -W)
    S1 = 0.5 * (S1 + S1.T)
    return S1, lyapunov_residual(F, S1, W)


def _care(A, B, Q, R, tol, name: str, report: PBHReport, kind: str):
    """Schur solve plus one Newton-Kleinman step; returns ``(S, residual)`` or raises."""
    try:
        S0 = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NumericalError(f"{name} Riccati solve failed (Schur method: {exc}); {report.summary(kind)}") from exc
    S0 = 0.5 * (S0 + S0.T)
    res0 = riccati_residual(A, B, Q, R, S0)
    S, res, res1, note = S0, res0, float("nan"), ""
    try:
        S1, lyap = kleinman_step(A, B, Q, R, S0)
    except (np.linalg.LinAlgError, ValueError) as exc:
        S1, note = None, f"; the Lyapunov solve failed ({exc})"
    if S1 is None and not note:
        note = "; not attempted: A - B K of the Schur solution is not Hurwitz"
    elif S1 is not None:
        res1 = riccati_residual(A, B, Q, R, S1)
        if lyap > tol:
            note = f"; its Lyapunov residual {lyap:.2e} exceeds {tol:.1e}"
        elif res1 < res0:
            S, res = S1, res1
    stabilising = _hurwitz(A - B @ np.linalg.solve(R, B.T @ S))
    if not np.isfinite(res) or res > tol or not stabilising:
        what = "" if stabilising else "; the solution is not stabilising"
        raise NumericalError(
            f"{name} Riccati residual (backward error) {res:.2e} exceeds {tol:.1e}{what} "
            f"(Schur solve {res0:.2e}, one Newton-Kleinman step {res1:.2e}{note}); {report.summary(kind)}")
    return S, res


def _no_solution(name: str, report: PBHReport, kind: str) -> NumericalError:
    return NumericalError(f"{name}: no stabilising Riccati solution exists: {report.summary(kind)}")


def lqr(A, B, Q, R, tol: float | None = None, mode_labels=None):
    """Continuous LQR gain.

    Parameters
    ----------
    A : array_like, shape (N, N)
    B : array_like, shape (N, m)
    Q : array_like, shape (N, N)
        State weight, symmetric positive semidefinite (symmetrised here).
    R : array_like, shape (m, m) or float
        Control weight, symmetric positive definite; a scalar means ``R I``.
    tol : float, optional
        Largest accepted `riccati_residual` (default `residual_tol` (N)).
    mode_labels : optional
        Mode labels for the PBH diagnostics (see `pbh_report`).

    Returns
    -------
    K : ndarray, shape (m, N)
        Gain, ``u = -K x``.
    S : ndarray, shape (N, N)
        Stabilising Riccati solution.
    residual : float
        Backward-error Riccati residual.

    Raises
    ------
    NumericalError
        An unstable or marginal mode that the inputs cannot control (named with its label and
        family), a failed solve, a residual above `tol`, or a non-stabilising solution.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    N, m = B.shape
    Q = _sym(Q)
    R = _sym(R * np.eye(m) if np.ndim(R) == 0 else R)
    _check_square(A, N, "A")
    _check_square(Q, N, "Q")
    _check_square(R, m, "R")
    tol = residual_tol(N) if tol is None else float(tol)
    report = pbh_report(A, B, None, mode_labels)
    if not report.stabilizable:
        raise _no_solution("LQR", report, "control")
    S, res = _care(A, B, Q, R, tol, "LQR", report, "control")
    K = np.linalg.solve(R, B.T @ S)
    return K, S, res


def measurement_noise(C, mode: str = "diag", eps: float = 1e-6) -> np.ndarray:
    """Sensor-noise weight ``R_e`` from ``C C^T`` (paper eq. 33).

    ``C C^T`` is singular when there are more sensors than states (100 charges,
    32 states), so by default its diagonal is used.

    Parameters
    ----------
    C : array_like, shape (p, N)
        Output matrix (physical coordinates, so that R_e does not depend on scaling).
    mode : {"diag", "reg", "full"}
        ``"diag"`` (default): ``diag(C C^T)``; ``"reg"``: ``C C^T + eps trace(C C^T)/p I``;
        ``"full"``: ``C C^T`` itself (only when nonsingular).
    eps : float
        Relative regularisation for ``"reg"``.

    Returns
    -------
    ndarray, shape (p, p)
    """
    C = np.atleast_2d(np.asarray(C, dtype=float))
    G = C @ C.T
    if mode == "diag":
        Re = np.diag(np.diag(G))
    elif mode == "reg":
        Re = G + eps * np.trace(G) / G.shape[0] * np.eye(G.shape[0])
    elif mode == "full":
        Re = G
    else:
        raise ValueError("`mode` must be 'diag', 'reg' or 'full'.")
    if np.any(np.diag(Re) <= 0):
        raise ValueError("R_e has a zero diagonal entry: a sensor sees no mode.")
    return _sym(Re)


def kalman(A, C, Qe, Re, tol: float | None = None, mode_labels=None):
    """Steady continuous Kalman filter gain (filter convention ``K_e = P C^T R_e^-1``).

    Parameters
    ----------
    A : array_like, shape (N, N)
    C : array_like, shape (p, N)
    Qe : array_like, shape (N, N)
        Process-noise intensity (noise enters every state).
    Re : array_like, shape (p, p) or float
        Measurement-noise intensity, positive definite (see `measurement_noise`).
    tol : float, optional
        Largest accepted backward-error residual of the filter Riccati equation
        (default `residual_tol` (N)).
    mode_labels : optional
        Mode labels for the PBH diagnostics (see `pbh_report`).

    Returns
    -------
    Ke : ndarray, shape (N, p)
    P : ndarray, shape (N, N)
        Steady error covariance.
    residual : float

    Raises
    ------
    NumericalError
        An unstable or marginal mode that the sensors cannot observe (named with its label and
        family), a failed solve, a residual above `tol`, or a non-stabilising solution.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, N)
    p = C.shape[0]
    Qe = _sym(Qe)
    Re = _sym(Re * np.eye(p) if np.ndim(Re) == 0 else Re)
    _check_square(A, N, "A")
    _check_square(Qe, N, "Qe")
    _check_square(Re, p, "Re")
    tol = residual_tol(N) if tol is None else float(tol)
    report = pbh_report(A, None, C, mode_labels)
    if not report.detectable:
        raise _no_solution("Kalman", report, "observe")
    # duality: the filter Riccati equation is the LQR one for (A^T, C^T)
    P, res = _care(A.T, C.T, Qe, Re, tol, "Kalman", report, "observe")
    Ke = np.linalg.solve(Re, C @ P).T
    return Ke, P, res
