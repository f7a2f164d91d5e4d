"""LCO stage: flutter boundary plus LCO curves of a case (frequency and/or time domain), kind ``lco``."""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.progress import advance
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.lco_freq import lco_at_lambdas, lco_curve
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.dynamics.continuation import Settings
from panelflutter_cli.dynamics.panel_hb import lco_branches
from panelflutter_cli.rom.piston import PistonTheory
from panelflutter_cli.dynamics.panel_params import lco_in_temperature, lco_in_yaw
from panelflutter_cli.dynamics.validity import SLOPE_LIMIT, SLOPE_VALID, amplitude_limit, valid_amplitude
from panelflutter_cli.stages.base import Stage, StageRun, stage_blas
from panelflutter_cli.stages.lco_results import (LcoBifurcation, LcoBranch, LcoCurve, branches_from_h5,
                                                 branches_h5)
from panelflutter_cli.stages.lco_thermal import (HeatedState, check_harmonic_balance, heated_analysis, is_heated,
                                                 static_or_lco)
from panelflutter_cli.stages.aero import model_with_aero
from panelflutter_cli.stages.modal import MODAL, ModalResult

METHODS = ("lum-ntf", "time", "continuation")


def _check_amplitudes(model, case) -> None:
    """Refuse ``lco.amplitudes`` beyond the von Karman range (:mod:`panelflutter_cli.dynamics.validity`)."""
    amps = case.lco.amplitudes or ()
    limit = amplitude_limit(model.h, model.a, model.b)
    bad = [a for a in amps if a > limit]
    if bad:
        raise CaseError(f"lco.amplitudes: {bad} beyond the range of the von Karman plate model for this "
                        f"panel; allowed: W_max/h <= {limit:.3g} (slope pi W/min(a, b) <= {SLOPE_LIMIT} rad; "
                        f"results beyond W_max/h = {valid_amplitude(model.h, model.a, model.b):.3g} are flagged)")


def harmonic_balance(model, case, progress=None):
    """The harmonic-balance LCO points of the case: at ``lco.lambda`` if given, else along the
    amplitude grid. Returns ``(points, flutter)`` of :mod:`panelflutter_cli.dynamics.lco_freq`."""
    lc, yaw, ca = case.lco, case.aero.yaw_deg, case.aero.ca
    if lc.lam is not None:
        return lco_at_lambdas(model, yaw, ca, lc.lam, lc.harmonics, progress)
    return lco_curve(model, yaw, ca, lc.amplitude_grid, lc.harmonics, progress)


def _freq(model, case, progress):
    _check_amplitudes(model, case)
    def cb(k, n, p):
        advance(progress, "lco lum-ntf", k, n)
        progress(f"lum-ntf {k}/{n}: lambda={p.lam:.1f} W/h={p.wmax_over_h:.3f}")

    cb = cb if progress else None
    pts, fl = harmonic_balance(model, case, cb)
    valid = valid_amplitude(model.h, model.a, model.b)
    beyond = [p.wmax_over_h for p in pts if p.converged and p.wmax_over_h > valid]
    if beyond and progress:
        progress(f"warning: {len(beyond)} LCO point(s) with W_max/h > {valid:.3g} (up to {max(beyond):.3g}) lie beyond "
                 f"the moderate-rotation range of the von Karman model (slope pi W/min(a, b) > {SLOPE_VALID} rad): "
                 f"flagged beyond_valid_range")
    bad = [p for p in pts if not p.converged]
    if len(bad) == len(pts):
        raise NumericalError(f"stage lco (lum-ntf): harmonic balance did not converge at any point "
                             f"(first residual {bad[0].residual:.2e})")
    ended = [p for p in bad if p.note != "beyond the von Karman range"]
    if ended and progress:
        progress(f"warning: the harmonic-balance branch could not be continued to {len(ended)} of {len(pts)} points "
                 f"(last residual {ended[0].residual:.2e}; an internal resonance of the LCO with a higher mode "
                 f"ends the branch): those points are NaN and flagged converged=false")
    if len(ended) < len(bad) and progress:
        progress(f"warning: {len(bad) - len(ended)} of {len(pts)} requested lambdas lie beyond the LCO branch up to "
                 f"W_max/h = {amplitude_limit(model.h, model.a, model.b):.3g} (the von Karman range of this "
                 f"panel): NaN, flagged converged=false")
    return pts, fl


@dataclasses.dataclass(frozen=True)
class LcoResult:
    """Flutter boundary and LCO curves of a case.

    Attributes
    ----------
    lambda_cr, flutter_frequency_hz : float
        Linear flutter boundary and its frequency [Hz] (lambda_cr infinite when there is none).
    flutter_modes : list of [m, n]
    method : {"lum-ntf", "time", "both"}
    valid_wmax_over_h : float
        Largest W_max/h of the moderate-rotation range.
    curves : dict of str -> LcoCurve
        Per method (``lum-ntf`` and/or ``time``).
    yaw_deg, ca : float
        Flight condition (stored as the artifact's ``meta``).
    lambda_cr_note : str or None
        Why there is no flutter boundary.
    branches : tuple of LcoBranch
        ``lco.method: continuation`` only (its first branch is also the ``continuation`` curve).
    bifurcations : tuple of LcoBifurcation
    piston_theory : str
        Third-order piston theory: its description (:meth:`PistonTheory.describe`), stored in ``meta``;
        empty for first order.
    parameter : {"lambda", "yaw_deg", "delta_T"}
        The continuation parameter (``lco.continuation_parameter``).
    thermal : HeatedState or None
        A heated case (``thermal.delta_T`` or ``thermal.gradient`` nonzero): its temperature and the
        equilibrium flutter is analysed about (:mod:`panelflutter_cli.stages.lco_thermal`).
    aero_theory : str
        Potential flow: its description (:meth:`panelflutter_cli.aero.model.PotentialFlow.describe`),
        stored in ``meta``; empty for piston theory.
    """

    lambda_cr: float
    flutter_frequency_hz: float
    flutter_modes: list
    method: str
    valid_wmax_over_h: float
    curves: dict
    yaw_deg: float
    ca: float
    lambda_cr_note: str | None = None
    branches: tuple = ()
    bifurcations: tuple = ()
    piston_theory: str = ""
    parameter: str = "lambda"
    thermal: HeatedState | None = None
    aero_theory: str = ""

    def to_h5(self):
        ds = {}
        for m, c in self.curves.items():
            ds.update(c.to_h5(m.replace("-", "_")))
        summary = {"lambda_cr": self.lambda_cr, "flutter_frequency_hz": self.flutter_frequency_hz,
                   "flutter_modes": self.flutter_modes, "method": self.method,
                   "valid_wmax_over_h": self.valid_wmax_over_h}
        if self.lambda_cr_note is not None:
            summary["lambda_cr_note"] = self.lambda_cr_note
        if "time" in self.curves:
            summary["time_status"] = list(self.curves["time"].status)
        if self.branches:
            ds.update(branches_h5(self.branches, self.bifurcations))
            summary["branch_stop"] = [b.stop for b in self.branches]
            summary["branch_origin"] = [[b.origin, b.parent, b.period_multiple] for b in self.branches]
            summary["continuation_parameter"] = self.parameter
            summary["bifurcation_kinds"] = [[f.kind, f.note] for f in self.bifurcations]
        if self.thermal is not None:
            summary["thermal"] = self.thermal.to_json()
        meta = {"yaw_deg": self.yaw_deg, "ca": self.ca}
        if self.piston_theory:
            meta["piston_theory"] = self.piston_theory
        if self.aero_theory:
            meta["aero_theory"] = self.aero_theory
        return ds, {"summary": json.dumps(summary), "meta": json.dumps(meta, default=str)}, None

    def headline(self) -> dict:
        """``flutter cache ls`` numbers."""
        return {"lambda_cr": self.lambda_cr, "flutter_frequency_hz": self.flutter_frequency_hz, "method": self.method,
                "yaw_deg": self.yaw_deg}

    def dataset_attrs(self) -> dict:
        """The time-domain convergence record is sampled at the peaks of W_max/h (not uniformly)."""
        return {"time_record_t": {"sampling": "times of the W_max/h peaks (not uniform)"}} if "time" in self.curves else {}

    @classmethod
    def from_h5(cls, ds, attrs) -> "LcoResult":
        s, meta = json.loads(attrs["summary"]), json.loads(attrs["meta"])
        curves = {m: LcoCurve.from_h5(ds, m.replace("-", "_"), s.get("time_status"))
                  for m in METHODS if f"{m.replace('-', '_')}_lambda" in ds}
        return cls(s["lambda_cr"], s["flutter_frequency_hz"], s["flutter_modes"], s["method"],
                   s["valid_wmax_over_h"], curves, meta["yaw_deg"], meta["ca"], s.get("lambda_cr_note"),
                   *branches_from_h5(ds, s), meta.get("piston_theory", ""),
                   s.get("continuation_parameter", "lambda"), HeatedState.from_json(s.get("thermal")),
                   meta.get("aero_theory", ""))


def run_lco(model, case, progress=None) -> LcoResult:
    """Compute the LCO results of ``case`` on ``model`` (methods of ``lco.method``)."""
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    method = case.lco.method
    theory = PistonTheory.of_case(case.aero)
    if theory.order == 3 and (method != "time" or case.lco.lam is None):
        raise CaseError(f"aero.theory: third-order piston theory needs lco.method: time and the lambdas in "
                        f"lco.lambda (got lco.method: {method}"
                        f"{', no lco.lambda' if case.lco.lam is None else ''}); allowed with third-order: "
                        f"lco.method time with lco.lambda given")
    if case.aero.theory == "potential-flow":
        check_potential_flow(case)
    if is_heated(case) and (method != "time" or case.lco.lam is None):
        check_harmonic_balance(model, case, method)
    heated = heated_analysis(model, case) if is_heated(case) else None
    fl = flutter_boundary(model, yaw, ca) if heated is None else heated.flutter
    state = None if heated is None else heated.state
    force = None if heated is None else heated.force
    model = model if heated is None else heated.model        # the heated stiffness about q = 0
    curves = {}
    lams = None
    if method == "continuation":
        return dataclasses.replace(_continuation(model, case, fl, progress), thermal=state)
    if method in ("lum-ntf", "both"):
        pts, _ = _freq(model, case, progress)
        c = LcoCurve(np.array([p.lam for p in pts]), np.array([p.wmax_over_h for p in pts]),
                     np.array([p.frequency_hz for p in pts]), np.array([p.Q for p in pts]),
                     converged=np.array([p.converged for p in pts]), residual=np.array([p.residual for p in pts]))
        curves["lum-ntf"] = c
        lams = c.lam[c.converged]
    if method in ("time", "both"):
        if lams is None:
            if case.lco.lam is not None:
                lams = np.asarray(case.lco.lam, float)
            else:
                lams = np.array([p.lam for p in _freq(model, case, None)[0] if p.converged], float)
        rows = []
        for k, L in enumerate(lams):
            if progress:
                progress(f"time {k + 1}/{len(lams)}: integrating lambda={L:.1f} (up to t = {case.lco.t_end:g} s)")
            r = lco_time(model, float(L), yaw, ca, t_max=case.lco.t_end, tol=case.lco.rtol, theory=theory, F=force)
            r = r if heated is None else static_or_lco(model, r)
            if not r.status.settled:
                raise NumericalError(f"stage lco (time) at lambda={L:.2f}: {r.message}")
            rows.append(r)
            advance(progress, "lco time", k + 1, len(lams))
            if progress:
                progress(f"time {k + 1}/{len(lams)}: lambda={L:.1f} W/h={r.amplitude:.4f} ({r.status.time_status}, t={r.t_final:.2f} s)")
        curves["time"] = LcoCurve(
            np.asarray(lams, float), np.array([r.amplitude for r in rows]),
            np.array([r.frequency / (2 * np.pi) if r.amplitude > 0 else np.nan for r in rows]),
            np.array([r.Q for r in rows]), status=tuple(r.status.time_status for r in rows),
            t_final=np.array([r.t_final for r in rows]), peak_t=tuple(r.peak_t for r in rows),
            peak_amp=tuple(r.peak_amp for r in rows))
    return LcoResult(fl.lambda_cr, fl.frequency_hz, [list(x) for x in fl.mn], method,
                     valid_amplitude(model.h, model.a, model.b), curves, yaw, ca,
                     None if np.isfinite(fl.lambda_cr) else fl.note,
                     piston_theory=theory.describe() if theory.order == 3 else "", thermal=state,
                     aero_theory=model.aero.describe() if model.aero is not None else "")


def check_potential_flow(case) -> None:
    """What ``flutter lco`` runs with potential flow (exit 2 otherwise): the linear flutter boundary, the
    harmonic balance (``lco.method: lum-ntf`` or ``both``: the lag states eliminated per harmonic,
    :meth:`panelflutter_cli.dynamics.panel_hb.PanelOscillator.harmonic_terms`), the continuation in lambda
    (its Floquet multipliers by Hill's method with the lag states as unknowns, :mod:`panelflutter_cli.dynamics.floquet`)
    and the LCO by time integration (``time``) of the unheated panel.

    The continuation in yaw or delta_T is refused (the aerodynamic table is built at the case's yaw and Mach
    number for the unheated modes); so is the heated panel (``stages/lco_thermal.py`` builds its own matrices).
    """
    if case.lco.method == "continuation" and case.lco.continuation_parameter != "lambda":
        raise CaseError(f"lco.continuation_parameter: aero.theory: potential-flow continues in lambda only (got "
                        f"{case.lco.continuation_parameter}: the generalised forces are tabulated at the case's yaw "
                        f"and for the unheated modes); allowed with potential-flow: lambda")
    if is_heated(case):
        raise CaseError("aero.theory: potential-flow analyses the unheated panel only (thermal.delta_T and "
                        "thermal.gradient must be 0)")


def continuation_settings(lc) -> Settings:
    """Continuation controls of the ``lco`` section (``lam_max`` as a multiple of lambda_cr)."""
    return Settings(ds=lc.continuation_step, ds_max=lc.continuation_step_max, lam_max=lc.continuation_lambda_max,
                    max_points=lc.continuation_points, harmonics=min(lc.harmonics, lc.harmonics_max),
                    h_max=lc.harmonics_max, energy_fraction=lc.energy_fraction)


def _continuation(model, case, fl, progress) -> LcoResult:
    yaw, ca, lc = case.aero.yaw_deg, case.aero.ca, case.lco
    param = lc.continuation_parameter
    lam = None if param == "lambda" else _fixed_lambda(case)
    name = {"lambda": "lambda", "yaw_deg": "yaw", "delta_T": "delta_T"}[param]
    done = []

    def cb(p):
        done.append(p)
        advance(progress, "lco continuation", len(done), lc.continuation_points if param == "lambda" else None)
        progress(f"continuation: {name}={p.lam:.{4 if param == 'delta_T' else 2}f} W/h={p.amplitude:.4f} H={p.H}")

    cb = cb if progress else None
    with stage_blas():      # the Hill eigenproblems: 0.9 s instead of 0.01 s each with 2 threads on 2 busy cores
        if param == "yaw_deg":
            _check_in_range(case.aero.yaw_deg, lc.continuation_yaw_range, "aero.yaw_deg", "yaw", "deg")
            pb = lco_in_yaw(model, yaw, ca, lam, lc.continuation_yaw_range, continuation_settings(lc), cb)
        elif param == "delta_T":
            dT, g = _delta_T_start(model, case)
            pb = lco_in_temperature(model, yaw, ca, lam, dT, g, lc.continuation_delta_T_range,
                                    continuation_settings(lc), cb)
            fl = pb.flutter         # of the panel heated by thermal.delta_T, where the branch starts
        else:
            pb = lco_branches(model, yaw, ca, continuation_settings(lc), cb, lc.branch_switching)
    brs = tuple(LcoBranch.of(b, model.n, yaw, lam, param == "delta_T") for b in pb.branches)
    at = {"lambda": lambda b: (b.lam, yaw, None), "yaw_deg": lambda b: (lam, b.lam, None),
          "delta_T": lambda b: (lam, yaw, b.lam)}[param]
    bifs = tuple(LcoBifurcation(b.kind, at(b)[0], b.amplitude, b.omega / (2 * np.pi), b.branch, b.note, *at(b)[1:])
                 for b in pb.bifurcations)
    return LcoResult(fl.lambda_cr, fl.frequency_hz, [list(x) for x in fl.mn], "continuation",
                     valid_amplitude(model.h, model.a, model.b), {"continuation": brs[0].curve()}, yaw, ca,
                     None, brs, bifs, parameter=param)


def _fixed_lambda(case) -> float:
    """The fixed lambda of a continuation in yaw or delta_T (``aero.lambda``, > 0)."""
    if not case.aero.lam > 0:
        raise CaseError(f"aero.lambda: continuation in {case.lco.continuation_parameter} (lco.continuation_parameter) "
                        f"needs the fixed lambda > 0 (got {case.aero.lam:g})")
    return float(case.aero.lam)


def _check_in_range(value: float, rng, field: str, what: str, unit: str) -> None:
    """CaseError naming ``field`` when the start ``value`` lies outside the continuation range ``rng``."""
    key = "lco.continuation_yaw_range" if what == "yaw" else "lco.continuation_delta_T_range"
    if not rng[0] <= value <= rng[1]:
        raise CaseError(f"{field}: the start of the continuation in {what} ({value:g} {unit}) must lie in "
                        f"{key} [{rng[0]:g}, {rng[1]:g}]")


def _delta_T_start(model, case) -> tuple[float, float]:
    """``(thermal.delta_T, thermal.gradient)`` [K] of a continuation in delta_T, checked: the range is
    given and contains the start, the panel buckles thermally (delta_T_cr, the arclength scale, is
    finite) and the thermal force is zero over the range, so the flat state is the equilibrium the LCO
    surrounds (an unsymmetric stack or a gradient with a thermal moment would need an LCO about a
    static offset that moves with delta_T: refused)."""
    th, rng = case.thermal, case.lco.continuation_delta_T_range
    if rng is None:
        raise CaseError("lco.continuation_delta_T_range: continuation in delta_T needs [lo, hi] [K], lo < hi, "
                        "containing thermal.delta_T")
    _check_in_range(th.delta_T, rng, "thermal.delta_T", "delta_T", "K")
    if not model.has_thermal or not np.isfinite(model.delta_T_cr):
        raise CaseError("lco.continuation_parameter: delta_T needs a panel that a uniform temperature rise buckles "
                        "(delta_T_cr finite; check the materials' alpha and thermal.inplane_edges)")
    tiny = 1e-12 * np.abs(model.K).max() * model.h / model.delta_T_cr    # [N/K]
    if np.abs(model.F_T).max() > tiny:
        raise CaseError("panel.layers: continuation in delta_T needs a stack without thermal moment (symmetric): "
                        f"the uniform rise loads the modes (|F_T| = {np.abs(model.F_T).max():.3g} N/K)")
    if th.gradient != 0 and np.abs(model.F_g).max() > tiny:
        raise CaseError(f"thermal.gradient: continuation in delta_T needs no thermal moment; the gradient "
                        f"{th.gradient:g} K loads the modes (|F_g| = {np.abs(model.F_g).max():.3g} N/K); allowed: 0")
    return float(th.delta_T), float(th.gradient)


def _compute(run: StageRun, modal: ModalResult) -> LcoResult:
    if run.case.aero.theory == "potential-flow":
        check_potential_flow(run.case)           # before the aerodynamic forces are built
    return run_lco(model_with_aero(run, modal), run.case, run.progress)


#: The modal key (which has thermal.inplane_edges) plus the aero and lco sections and the temperature fields
#: (the heated panel and the continuation in delta_T; the thermal-map grid keys do not enter).
LCO = Stage("lco", ("aero", "lco", "thermal.delta_T", "thermal.gradient"), _compute, LcoResult, MODAL)
