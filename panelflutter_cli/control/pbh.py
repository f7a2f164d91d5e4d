"""PBH (Popov-Belevitch-Hautus) tests of a design model's unstable and marginal eigenvalues.

An LQR (Kalman) design has a stabilising Riccati solution only when every eigenvalue of ``A``
with ``Re >= 0`` can be controlled by the inputs (observed by the outputs).
:func:`pbh_report` measures, for each such eigenvalue, the relative distance of ``(A, B)``
(``(A, C)``) to an uncontrollable (unobservable) pair, and names the modes that carry its
eigenvector and the parity family they belong to, so that a failed design
(:mod:`panelflutter_cli.control.riccati`) can say which modes the patches cannot reach and why.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.control.matrices import check_square, fro

PBH_TOL = 1e-8
"""Relative PBH margin at or below which an eigenvalue counts as uncontrollable / unobservable.

Round-off puts the margin of an exactly uncontrollable mode at 1e-15..1e-14 (y-symmetric LE/TE
patches, n-even modes); the controllable unstable modes of the 108 measured designs (see
`tests/test_lqr.py::test_residual_margin_on_real_design_models`) have margins >= 0.029 (and >= 0.038 on the
6 x 6 quick model).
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


def label_strings(mode_labels, n_groups: int) -> tuple[list, list]:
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
        ``omega_r q_r`` and ``q_r'``); length n < N/2: that layout in the first 2n states, followed
        by N - 2n further states (the aerodynamic lag states of
        :func:`panelflutter_cli.dynamics.linear.augmented_matrix`) that the mode shares leave out;
        length N: one label per state.  None: "state k".
    tol : float
        Margin at or below which a test fails (default `PBH_TOL`).

    Returns
    -------
    PBHReport
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[0]
    check_square(A, N, "A")
    n_lab = N if mode_labels is None else len(mode_labels)
    if n_lab != N and 2 * n_lab > N:
        raise ValueError(f"`mode_labels` must have length {N} (states) or at most {N // 2} (modes), got {n_lab}.")
    groups = [np.array([r, n_lab + r]) if n_lab != N else np.array([r]) for r in range(n_lab)]
    strings, pairs = label_strings(mode_labels, n_lab)
    a = float(np.linalg.norm(A, 2)) or 1.0
    if B is not None:
        B = np.asarray(B, dtype=float).reshape(N, -1)
    if C is not None:
        C = np.asarray(C, dtype=float).reshape(-1, N)
    ev, V = np.linalg.eig(A)
    crit = []
    for k in np.argsort(-ev.real, kind="stable"):
        s = ev[k]
        if s.real < -tol * a or s.imag < 0:
            continue
        ctrb, obsv = pbh_margins(A, s, B, C)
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
            if B is not None and fro(B) > 0:
                in_share[f] = fro(B[rows]) / fro(B)
            if C is not None and fro(C) > 0:
                out_share[f] = fro(C[:, rows]) / fro(C)
    return PBHReport(critical=tuple(crit), tol=float(tol), input_share=in_share, output_share=out_share)


def pbh_margins(A, s: complex, B=None, C=None, norms=None) -> tuple[float | None, float | None]:
    """Relative PBH margins of the eigenvalue ``s`` of ``A``: ``(ctrb, obsv)``.

    ``sigma_min([A/a - s/a I, B/b])`` and ``sigma_min([A/a - s/a I; C/c])`` with ``(a, b, c)`` the
    2-norms of A, B, C (:func:`pbh_report`), or ``norms`` when given (a subsystem measured on the
    scale of the whole system: :func:`family_margins`); None for a missing B / C, 0 for an
    uncontrollable / unobservable eigenvalue.

    Parameters
    ----------
    A : array_like, shape (N, N)
    s : complex
        An eigenvalue of A [1/s].
    B : array_like, shape (N, m), optional
    C : array_like, shape (p, N), optional
    norms : (float, float, float), optional
        ``(a, b, c)`` in place of the norms of A, B and C.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[0]
    own = lambda X: float(np.linalg.norm(X, 2)) if X is not None and np.size(X) else 0.0
    a, nb, nc = norms if norms is not None else (own(A), own(B), own(C))
    a = a or 1.0
    Ms = A / a - (s / a) * np.eye(N)

    def unit(X, n):
        return (X / n if n > 0 else X).astype(complex)
    ctrb = None if B is None else float(np.linalg.svd(
        np.hstack([Ms, unit(np.asarray(B, dtype=float).reshape(N, -1), nb)]), compute_uv=False)[-1])
    obsv = None if C is None else float(np.linalg.svd(
        np.vstack([Ms, unit(np.asarray(C, dtype=float).reshape(-1, N), nc)]), compute_uv=False)[-1])
    return ctrb, obsv


def family_margins(A, B=None, C=None, norms=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PBH margins (:func:`pbh_margins`) of every eigenvalue of a family's design model.

    The (m, n) families of :func:`pbh_report` generalised to any family basis: ``A, B, C`` are the
    design model of the family-projected modal model (:func:`panelflutter_cli.rom.symmetry.project`),
    whose states are the family's coordinates only; ``norms`` the 2-norms ``(a, b, c)`` of the whole
    design model's A, B, C, so that a family the inputs barely reach (B on it ~1e-12 of B) has a
    margin ~1e-12, as in the whole system.

    Returns
    -------
    eigenvalues : ndarray of complex, shape (k,)
        One of each conjugate pair (``Im >= 0``), largest real part first.
    ctrb, obsv : ndarray, shape (k,)
        Margins (nan for a missing B / C).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag >= 0]
    ev = ev[np.argsort(-ev.real, kind="stable")]
    m = [pbh_margins(A, s, B, C, norms) for s in ev]
    nan = float("nan")
    return (ev, np.array([nan if c is None else c for c, _ in m]), np.array([nan if o is None else o for _, o in m]))
