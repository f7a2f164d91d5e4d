"""What the "not suppressed" verdicts of the x1.3-grid + bisection lambda_max search were.

The search of :func:`panelflutter_cli.stages.lambda_max.find_lambda_max` scores every lambda whose
verdict is not "suppressed" alike. This script re-evaluates each such lambda of the Fig. 8 and
Fig. 10 sweeps (read from their ``sweep_point`` artifacts: evaluated lambdas, verdicts and
W_max/h after) with the same case and classifies it:

* ``open-loop not converged``: the open-loop response at lambda settles on no periodic LCO within
  the search's ``t_max`` (the search records "design failed: stage simulate: open-loop LCO ...");
* ``no design``: the Riccati design fails (no stabilising solution);
* ``slow decay``: the closed loop runs and decays (``wmax_after < 0.5 wmax_before`` and a decay rate
  of at least :data:`MIN_RATE`) but stays above ``simulation.wmax_tol`` at the horizon;
* ``reduced LCO``: ``wmax_after < 0.5 wmax_before`` but the response no longer decays (rate below
  :data:`MIN_RATE`: a smaller oscillation that persists, a real failure);
* ``diverged``; ``not suppressed`` (the LCO persists or grows); ``suppressed`` (the re-run suppresses:
  the stored verdict is not reproduced, see ``reproduced``).

``reproduced`` compares W_max/h after with the stored one (1 %): the saturated transients near a
failure are chaotic, so a re-run on another process layout can end elsewhere.

Usage: ``python -m studies.old_search_failures SWEEP_CACHE_DIR [FIGURE_JSON_DIR]`` (the artifacts'
directory; the directory of the figures' JSON outputs, default ``studies/out``); the modal models
come from :func:`studies.common.cache_dir`.
"""
from __future__ import annotations

import dataclasses
import importlib
import json
import sys
import time
from pathlib import Path

import h5py
import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.stages.base import stage_blas
from panelflutter_cli.stages.control import OpenLoopLCO, sim_kwargs
from panelflutter_cli.stages.sweep_plan import point_case, with_configurations

#: Fraction of the open-loop LCO amplitude below which a run that misses the criterion counts as decaying.
DECAY_FRACTION = 0.5
#: Smallest fitted decay rate [1/s] of a "slow decay" (from W/h 0.05 it reaches 1e-3 within 8 s).
MIN_RATE = 0.5
FIGURES = {"fig08": ("fig08_lambda_max_isotropic", "isotropic_square_piezo"),
           "fig10": ("fig10_lambda_max_composite", "composite_rect_piezo")}


@dataclasses.dataclass(frozen=True)
class Verdict:
    """One re-evaluated "not suppressed" lambda of a search.

    Attributes
    ----------
    figure, configuration : str
    yaw_deg, lam : float
    kind : str
        One of the classes of the module notes.
    wmax_before, wmax_after, decay_rate : float
        W_max/h of the LCO and at the horizon, fitted decay rate [1/s] (NaN without a run).
    stored_wmax_after : float
        W_max/h after in the sweep artifact (the reproduction check).
    sets_lambda_max, first_grid_failure : bool
        The point is the upper end of the final bisection bracket / of the x1.3 grid bracket.
    reproduced : bool
        The re-run's W_max/h after matches the stored one within 1 % (or both are NaN).
    message : str
    """

    figure: str
    configuration: str
    yaw_deg: float
    lam: float
    kind: str
    wmax_before: float
    wmax_after: float
    decay_rate: float
    stored_wmax_after: float
    sets_lambda_max: bool
    first_grid_failure: bool
    reproduced: bool
    message: str


def classify(model, case_pt, lam: float, ol: OpenLoopLCO) -> tuple:
    """``(kind, wmax_before, wmax_after, decay_rate, message)`` of the closed-loop run at ``lam``."""
    nan = float("nan")
    sim = case_pt.simulation
    try:
        x0 = ol(lam)
    except NumericalError as exc:
        return "open-loop not converged", nan, nan, nan, str(exc)
    if ol.amplitude(lam) == 0.0:
        return "suppressed (no LCO)", 0.0, 0.0, nan, ""
    try:
        r = simulate(model, lam, case_pt.aero.yaw_deg, case_pt.aero.ca, controller=case_pt.control.controller,
                     duration=sim.duration, control_on=sim.control_on, x0=x0, **sim_kwargs(model, case_pt))
    except NumericalError as exc:
        return "no design", nan, nan, nan, str(exc)
    if r.status != "ok":
        kind = "diverged"
    elif r.suppressed:
        kind = "suppressed"
    elif r.wmax_after < DECAY_FRACTION * r.wmax_before:
        kind = "slow decay" if r.decay_rate >= MIN_RATE else "reduced LCO"
    else:
        kind = "not suppressed"
    return kind, r.wmax_before, r.wmax_after, r.decay_rate, r.message


def _artifacts(sweep_cache: Path) -> list[dict]:
    out = []
    for f in sorted(sweep_cache.glob("sweep_point-*.h5")):
        with h5py.File(f, "r") as h:
            if "wmax_after" not in h:
                continue
            s = json.loads(h.attrs["summary"])
            out.append(dict(task=str(h.attrs["task"]), summary=s, lam=h["lam"][()], suppressed=h["suppressed"][()],
                            wmax_after=h["wmax_after"][()]))
    return out


def recount(sweep_cache, out_dir=None, progress=print, only=None) -> list[Verdict]:
    """Re-evaluate every "not suppressed" lambda of the Fig. 8 and Fig. 10 sweep artifacts in ``sweep_cache``.

    The figure of an artifact is the one whose stored ``lambda_cr_piezo`` (the figure's JSON in
    ``out_dir``, default ``studies/out``) matches its lambda_cr at its yaw. ``only``: task labels
    (e.g. ``"yaw 30 deg grouped"``) to restrict to.
    """
    arts = [a for a in _artifacts(Path(sweep_cache)) if only is None or a["task"] in only]
    out_dir = common.OUT if out_dir is None else Path(out_dir)
    verdicts = []
    for fig, (name, config) in FIGURES.items():
        out = json.loads((out_dir / f"{name}.json").read_text())
        yaws = out["yaw_deg"]
        mod = importlib.import_module(f"studies.{name}")
        case = with_configurations(common.case(config, mod.overrides(False)), out["configurations"], yaws)
        for a in arts:
            yaw = float(a["task"].split()[1])
            conf = a["task"].split()[3]
            k = yaws.index(yaw)
            if not np.isclose(a["summary"]["lambda_cr"], out["lambda_cr_piezo"][k], rtol=1e-9):
                continue
            cp = point_case(case, yaw, out["configurations"][conf])
            model = common.model_of(cp)
            ol = OpenLoopLCO(model, yaw, cp.aero.ca)
            hi, ghi = a["summary"]["bracket"][1], a["summary"]["grid_bracket"][1]
            for lam, sup, wa in zip(a["lam"], a["suppressed"], a["wmax_after"]):
                if sup:
                    continue
                t0 = time.perf_counter()
                with stage_blas():
                    kind, wb, wa_new, rate, msg = classify(model, cp, float(lam), ol)
                same = bool(np.isclose(wa_new, wa, rtol=0.01) or (np.isnan(wa_new) and np.isnan(wa)))
                v = Verdict(fig, conf, yaw, float(lam), kind, wb, wa_new, rate, float(wa), bool(lam == hi),
                            bool(lam == ghi), same, msg)
                verdicts.append(v)
                progress(f"{fig} yaw {yaw:g} {conf} lambda {lam:.1f}: {kind} (W/h {wb:.3g} -> {wa_new:.3g}, "
                         f"stored {wa:.3g}, rate {rate:.3g}/s) [{time.perf_counter() - t0:.1f} s]")
    return verdicts


def counts(verdicts: list[Verdict]) -> dict:
    """Per figure: class -> number of points, for all points, those that set lambda_max / the grid bracket,
    and those whose stored verdict the re-run did not reproduce."""
    out = {}
    for fig in FIGURES:
        vs = [v for v in verdicts if v.figure == fig]
        out[fig] = {what: {k: sum(1 for v in sel if v.kind == k) for k in sorted({v.kind for v in sel})}
                    for what, sel in (("all", vs), ("sets_lambda_max", [v for v in vs if v.sets_lambda_max]),
                                      ("first_grid_failure", [v for v in vs if v.first_grid_failure]),
                                      ("not_reproduced", [v for v in vs if not v.reproduced]))}
    return out


if __name__ == "__main__":
    vs = recount(Path(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else None)
    res = {"verdicts": [dataclasses.asdict(v) for v in vs], "counts": counts(vs)}
    common.save_json("old_search_failures", res)
    print(json.dumps(res["counts"], indent=1))
