"""lambda_max stage: the search of :mod:`panelflutter_cli.control.lambda_max` on closed-loop simulations.

Every evaluated lambda is its own artifact (kind ``lambda_max_point``), so an interrupted search
resumes from its finished points; the whole search is the ``lambda_max`` artifact. The verdict at
one lambda follows the protocol of :mod:`panelflutter_cli.stages.control`; a lambda whose open-loop
response decays (no LCO) counts as suppressed and says so in its status, and a failed controller
design counts as not suppressed. The search runs with the stage BLAS thread count
(:func:`panelflutter_cli.stages.base.stage_blas`). The result also carries the linear cap lambda_lin of
the case's controller (:func:`panelflutter_cli.control.stabilizability.linear_cap`, eigenvalues only),
computed once per search.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from panelflutter_cli.control.closedloop import simulate as _simulate
from panelflutter_cli.control.lambda_max import LambdaMaxSearch, search_lambda_max
from panelflutter_cli.control.stabilizability import linear_cap
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.stages.base import Stage, StageRun, load_or_run, stage_blas
from panelflutter_cli.stages.control import CONTROL_SECTIONS, OpenLoopLCO, protocol_text, sim_kwargs
from panelflutter_cli.stages.modal import MODAL, ModalResult


@dataclasses.dataclass(frozen=True)
class LambdaMaxPoint:
    """Verdict of one closed-loop run in the search.

    Attributes
    ----------
    lam : float
    suppressed : bool
    wmax_before, wmax_after : float
        W_max/h of the open-loop LCO and over the last 10 % of the horizon (NaN after a failed design).
    peak_voltage : float
        [V].
    status : str
    """

    lam: float
    suppressed: bool
    wmax_before: float
    wmax_after: float
    peak_voltage: float
    status: str

    def to_h5(self):
        return {"lam": np.array([self.lam])}, {"summary": json.dumps(dataclasses.asdict(self), default=float)}, None

    @classmethod
    def from_h5(cls, datasets, attrs) -> "LambdaMaxPoint":
        return cls(**json.loads(attrs["summary"]))


#: The linear-cap fields of :class:`LambdaMaxResult` (and of its dict / JSON).
LINEAR_CAP_KEYS = ("lambda_lin", "lambda_lin_cause", "lambda_lin_first_failure", "lambda_lin_step")


@dataclasses.dataclass(frozen=True)
class LambdaMaxResult:
    """The search and the protocol it ran under.

    Attributes
    ----------
    search : LambdaMaxSearch
        ``history`` holds :class:`LambdaMaxPoint` records.
    protocol : dict
        :func:`panelflutter_cli.stages.control.protocol_text` of the case.
    lambda_lin, lambda_lin_cause, lambda_lin_first_failure, lambda_lin_step : float, str, float, float
        The linear cap of :func:`panelflutter_cli.control.stabilizability.linear_cap` (last grid lambda
        with a stabilising design and a stable closed-loop linearisation), why the next grid point
        fails, that point and the grid step (NaN / the reason when there is no cap).
    """

    search: LambdaMaxSearch
    protocol: dict
    lambda_lin: float = float("nan")
    lambda_lin_cause: str = ""
    lambda_lin_first_failure: float = float("nan")
    lambda_lin_step: float = float("nan")

    def to_dict(self) -> dict:
        """``lambda_cr, protocol, lambda_suppressed_max, lambda_max, bracket, grid_bracket, monotone_ok,
        history`` (list of dicts), ``lambda_cr_note`` (only when lambda_max is undefined), ``message``,
        ``lambda_lin``, ``lambda_lin_cause``, ``lambda_lin_first_failure``, ``lambda_lin_step``."""
        s = self.search
        out = {"lambda_cr": s.lambda_cr, "protocol": self.protocol, "lambda_suppressed_max": s.lambda_suppressed_max,
               "lambda_max": s.lambda_max, "bracket": list(s.bracket), "grid_bracket": list(s.grid_bracket),
               "monotone_ok": s.monotone_ok, "history": [dataclasses.asdict(h) for h in s.history]}
        if s.lambda_cr_note is not None:
            out["lambda_cr_note"] = s.lambda_cr_note
        out["message"] = s.message
        out.update({k: getattr(self, k) for k in LINEAR_CAP_KEYS})
        return out

    def at_lambda_max(self) -> LambdaMaxPoint | None:
        """The last record evaluated at ``lambda_max`` (None if it was not evaluated)."""
        at = [h for h in self.search.history if h.lam == self.search.lambda_max]
        return at[-1] if at else None

    def to_h5(self):
        hist = self.search.history
        ds = {"lam": np.array([h.lam for h in hist], float), "suppressed": np.array([h.suppressed for h in hist], bool)}
        return ds, {"summary": json.dumps(self.to_dict(), default=float)}, None

    @classmethod
    def from_h5(cls, datasets, attrs) -> "LambdaMaxResult":
        d = json.loads(attrs["summary"])
        search = LambdaMaxSearch(
            lambda_max=d["lambda_max"], bracket=tuple(d["bracket"]), grid_bracket=tuple(d["grid_bracket"]),
            lambda_cr=d["lambda_cr"], monotone_ok=d["monotone_ok"], message=d["message"],
            history=tuple(LambdaMaxPoint(**h) for h in d["history"]),
            lambda_suppressed_max=d["lambda_suppressed_max"], lambda_cr_note=d.get("lambda_cr_note"))
        return cls(search, d["protocol"], **{k: d[k] for k in LINEAR_CAP_KEYS})


def evaluate(model, case, lam: float, ol: OpenLoopLCO, kw: dict) -> LambdaMaxPoint:
    """The closed-loop verdict at ``lam`` (``kw``: :func:`panelflutter_cli.stages.control.sim_kwargs`)."""
    sim = case.simulation
    try:
        x0 = ol(lam)
        if ol.amplitude(lam) == 0.0:
            return LambdaMaxPoint(lam, True, 0.0, 0.0, 0.0, "no open-loop LCO (decayed)")
        r = _simulate(model, lam, case.aero.yaw_deg, case.aero.ca, controller=case.control.controller,
                      duration=sim.duration, control_on=sim.control_on, x0=x0, **kw)
    except NumericalError as exc:
        return LambdaMaxPoint(lam, False, float("nan"), float("nan"), 0.0, f"design failed: {exc}")
    return LambdaMaxPoint(lam, bool(r.suppressed), float(r.wmax_before), float(r.wmax_after),
                          float(r.peak_voltage), r.status)


def _compute_point(run: StageRun, modal: ModalResult) -> LambdaMaxPoint:
    o = run.options
    return evaluate(modal.model, run.case, run.params["lam"], o["ol"], o["kw"])


LAMBDA_MAX_POINT = Stage("lambda_max_point", CONTROL_SECTIONS, _compute_point, LambdaMaxPoint, MODAL)


def find_lambda_max(model, case, progress=None, ol: OpenLoopLCO | None = None, cache_dir=None) -> LambdaMaxResult:
    """:func:`panelflutter_cli.control.lambda_max.search_lambda_max` on the closed loop of ``case``.

    Starts at 1.1 lambda_cr (or ``simulation.search_lambda``) and bisects to ``simulation.search_tol``.
    With ``cache_dir`` every evaluated lambda is read from or written to its ``lambda_max_point``
    artifact. Records compare ``grid_bracket``; ``bracket`` / ``lambda_max`` are the bisection's.
    """
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    modal = ModalResult(model, {})
    with stage_blas():
        ol = ol or OpenLoopLCO(model, yaw, ca, progress=progress)
        fl = flutter_boundary(model, yaw, ca)
        kw = sim_kwargs(model, case)

        def verdict(lam: float) -> LambdaMaxPoint:
            h, _, _ = load_or_run(LAMBDA_MAX_POINT, case, cache_dir, params={"lam": lam}, upstream=modal,
                                  ol=ol, kw=kw)
            if progress:
                progress(f"lambda={lam:.1f}: {'suppressed' if h.suppressed else 'NOT suppressed'} ({h.status}; "
                         f"W/h {h.wmax_before:.3f} -> {h.wmax_after:.2e}, peak {h.peak_voltage:.0f} V)")
            return h

        sim = case.simulation
        search = search_lambda_max(verdict, fl.lambda_cr, sim.search_tol, found=fl.found, note=fl.note,
                                   search_lambda=sim.search_lambda)
        cap = _linear_cap(model, case, fl, kw)
    return LambdaMaxResult(search, protocol_text(case), **cap)


def _linear_cap(model, case, fl, kw: dict) -> dict:
    """The `LINEAR_CAP_KEYS` of the case's controller (reduced-order designs per ``control.reduced_order``)."""
    nan, ctl = float("nan"), case.control.controller
    if ctl == "none" or not fl.found:
        why = "no controller" if ctl == "none" else f"no flutter boundary: {fl.note}"
        return dict(zip(LINEAR_CAP_KEYS, (nan, why, nan, nan)))
    cap = linear_cap(model, fl.lambda_cr, case.aero.yaw_deg, case.aero.ca, ctl, kw["actuators"], kw["sensors"],
                     kw["r"], kw["re_scale"], kw["design_lam"], case.control.reduced_order)
    return dict(zip(LINEAR_CAP_KEYS, (cap.lambda_lin, cap.cause, cap.lambda_fail, cap.step)))


def _compute(run: StageRun, modal: ModalResult) -> LambdaMaxResult:
    return find_lambda_max(modal.model, run.case, run.progress, run.options.get("ol"), run.cache_dir)


LAMBDA_MAX = Stage("lambda_max", CONTROL_SECTIONS, _compute, LambdaMaxResult, MODAL)
