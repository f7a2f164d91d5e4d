"""Control stage: closed-loop simulation and the lambda_max search of a case, with cached artifacts.

Protocol (stated in every output): the open-loop LCO at lambda is first converged by
:func:`panelflutter_cli.lco_time.lco_time` (peak-amplitude criterion); the closed-loop run starts
from that state, runs open loop until ``simulation.control_on`` (the estimator runs from t = 0),
then applies the controller with |V| <= ``piezo.v_max``; the LCO counts as suppressed when
W_max/h over the last 10 % of ``simulation.duration`` is below ``simulation.wmax_tol``.
"""
from __future__ import annotations

import json
from functools import lru_cache

import numpy as np

from .artifacts import read_h5_verified, write_h5_atomic
from .cache import artifact_key, artifact_path
from .closedloop import lambda_max as _bisect, simulate as _simulate
from .config import section_digest
from .errors import NumericalError
from .flutter import flutter_boundary
from .lco_time import lco_time
from .pipeline import modal_key

CONTROL_SECTIONS = ["aero", "control", "sensors", "simulation", "piezo"]


def displacement_matrix(model, points) -> np.ndarray:
    """Rows mapping q to w at each point (bilinear interpolation on the node grid), (p, n)."""
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    xs, ys = np.unique(x), np.unique(y)
    W = model.w_modes.reshape(ys.size, xs.size, -1)
    rows = []
    for px, py in points:
        i = int(np.clip(np.searchsorted(xs, px) - 1, 0, xs.size - 2))
        j = int(np.clip(np.searchsorted(ys, py) - 1, 0, ys.size - 2))
        tx = (px - xs[i]) / (xs[i + 1] - xs[i]); ty = (py - ys[j]) / (ys[j + 1] - ys[j])
        rows.append((1 - tx) * (1 - ty) * W[j, i] + tx * (1 - ty) * W[j, i + 1]
                    + (1 - tx) * ty * W[j + 1, i] + tx * ty * W[j + 1, i + 1])
    return np.array(rows)


def io_plan(model, case):
    """Actuator indices (into the model's patches) and the sensor matrix or ``'charge'``."""
    names = list(model.patch_names)
    act = list(range(len(names))) if case.control.actuators is None else [names.index(n) for n in case.control.actuators]
    if case.sensors.kind == "displacement":
        sensors = displacement_matrix(model, case.sensors.points)
    elif case.sensors.patches is None and case.control.actuators is None:
        sensors = "charge"
    else:
        sel = act if case.sensors.patches is None else [names.index(n) for n in case.sensors.patches]
        sensors = model.Cq[sel]
    return act, sensors


def sim_kwargs(model, case) -> dict:
    """Keyword arguments of :func:`panelflutter_cli.closedloop.simulate` from the case."""
    act, sensors = io_plan(model, case)
    c = case.control
    return dict(actuators=act, sensors=sensors, r=c.r, v_max=float(case.v_max() or np.inf),
                sample_rate_hz=c.sample_rate_hz, linearization=c.ekf_linearization,
                wmax_tol=case.simulation.wmax_tol, re_scale=c.re_scale, design_lam=c.design_lambda)


class OpenLoopLCO:
    """Memoised converged open-loop LCO states of one model and flight condition (yaw, ca)."""

    def __init__(self, model, yaw_deg, ca, t_max=3.0, progress=None):
        self.model, self.yaw, self.ca, self.t_max, self.progress = model, yaw_deg, ca, t_max, progress
        self._memo = {}

    def __call__(self, lam: float) -> np.ndarray:
        lam = float(lam)
        if lam not in self._memo:
            r = lco_time(self.model, lam, self.yaw, self.ca, t_max=self.t_max)
            if r.status in ("diverged", "not_converged"):
                raise NumericalError(f"stage simulate: open-loop LCO at lambda={lam:.2f} {r.status}: {r.message}")
            self._memo[lam] = r
            if self.progress:
                self.progress(f"open-loop LCO lambda={lam:.1f}: W/h={r.amplitude:.4f} ({r.status}, {r.t_final:.2f} s)")
        return self._memo[lam].x_final

    def amplitude(self, lam: float) -> float:
        self(lam)
        return self._memo[float(lam)].amplitude


def protocol_text(case) -> dict:
    s = case.simulation
    return {"open_loop": "LCO converged by time integration (relative change of W_max/h < 1e-4 over 3 periods)",
            "control_on_s": s.control_on, "duration_s": s.duration,
            "criterion": f"W_max/h over the last 10% of the horizon < {s.wmax_tol:g}",
            "v_max_V": float(case.v_max() or np.inf), "controller": case.control.controller,
            "sample_rate_hz": case.control.sample_rate_hz}


def run_simulation(model, case, lam=None, progress=None, ol: OpenLoopLCO | None = None):
    """Closed-loop simulation at ``lam`` (default ``aero.lambda``) from the converged LCO."""
    lam = case.aero.lam if lam is None else lam
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    ol = ol or OpenLoopLCO(model, yaw, ca, progress=progress)
    x0 = ol(lam)
    ctl = case.control.controller
    try:
        return _simulate(model, lam, yaw, ca, controller=ctl, duration=case.simulation.duration,
                         control_on=case.simulation.control_on if ctl != "none" else case.simulation.duration,
                         x0=x0, **sim_kwargs(model, case))
    except NumericalError as exc:
        raise NumericalError(f"stage simulate ({ctl} design at lambda={lam:.2f}): {exc}") from exc


def find_lambda_max(model, case, progress=None, ol: OpenLoopLCO | None = None) -> dict:
    """Expanding search then bisection for lambda_max of the case's controller (see module protocol)."""
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    ol = ol or OpenLoopLCO(model, yaw, ca, progress=progress)
    fl = flutter_boundary(model, yaw, ca)
    kw = sim_kwargs(model, case)
    sim = case.simulation
    ctl = case.control.controller

    def ok(lam):
        try:
            r = _simulate(model, lam, yaw, ca, controller=ctl, duration=sim.duration, control_on=sim.control_on,
                          x0=ol(lam), **kw)
        except NumericalError as exc:
            if progress:
                progress(f"lambda={lam:.1f}: design failed ({exc})")
            return False
        if progress:
            progress(f"lambda={lam:.1f}: {'suppressed' if r.suppressed else 'NOT suppressed'} "
                     f"(W/h {r.wmax_before:.3f} -> {r.wmax_after:.2e}, peak {r.peak_voltage:.0f} V)")
        return bool(r.suppressed)

    if sim.search_lambda is not None:
        lo, hi = map(float, sim.search_lambda)
    else:
        lo = 1.1 * fl.lambda_cr
        if not ok(lo):
            return {"lambda_max": float(fl.lambda_cr), "lambda_cr": fl.lambda_cr, "bracket": [fl.lambda_cr, lo],
                    "monotone_ok": True, "history": [], "message": "not suppressed at 1.1 lambda_cr",
                    "protocol": protocol_text(case)}
        hi = lo * 1.3
        while ok(hi):
            lo, hi = hi, hi * 1.3
            if hi > 2e4:
                raise NumericalError("stage lambda_max: suppressed up to lambda = 2e4; no upper bracket")
    res = _bisect(model, yaw, ca, lo, hi, controller=ctl, control_on=sim.control_on, duration=sim.duration,
                  lam_tol=sim.search_tol, max_iter=30, x0_provider=ol, **kw)
    return {"lambda_max": res.lambda_max, "lambda_cr": fl.lambda_cr, "bracket": list(res.bracket),
            "monotone_ok": res.monotone_ok, "history": res.history, "message": res.message,
            "protocol": protocol_text(case)}


def sim_key(case, extra: dict | None = None) -> str:
    return artifact_key("simulation", {"modal": modal_key(case), "sections": section_digest(case, CONTROL_SECTIONS),
                                       "extra": extra or {}})


def save_simulation(path, key, res, summary: dict) -> None:
    ds = {"t": res.t, "q": res.q, "voltages": res.voltages, "est_error": res.est_error, "wmax_over_h": res.wmax_h}
    write_h5_atomic(path, ds, {"summary": json.dumps(summary, default=float)}, key=key, kind="simulation")


def load_summary(path, key, kind):
    got = read_h5_verified(path, key, kind)
    return None if got is None else json.loads(got[1]["summary"])


def save_lambda_max(path, key, out: dict) -> None:
    hist = [{k: v for k, v in h.items() if k != "wall_s"} for h in out["history"]]
    out = dict(out, history=hist)
    ds = {"lam": np.array([h["lam"] for h in hist], float),
          "suppressed": np.array([bool(h["suppressed"]) for h in hist])}
    write_h5_atomic(path, ds, {"summary": json.dumps(out, default=float)}, key=key, kind="lambda_max")


def cached_path(cache_dir, no_cache, kind, key):
    return artifact_path(cache_dir, kind, key) if (cache_dir is not None and not no_cache) else None
