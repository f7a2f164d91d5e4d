"""Control stage: closed-loop simulation and the lambda_max search of a case, with cached artifacts.

Protocol (stated in every output): the open-loop LCO at lambda is first converged by
:func:`panelflutter_cli.dynamics.lco_time.lco_time` (peak-amplitude criterion); the closed-loop run starts
from that state, runs open loop until ``simulation.control_on`` (the estimator runs from t = 0),
then applies the controller with |V| <= ``piezo.v_max``; the LCO counts as suppressed when
W_max/h over the last 10 % of ``simulation.duration`` is below ``simulation.wmax_tol``.
"""
from __future__ import annotations

import json
from contextlib import contextmanager

import numpy as np
import scipy.linalg  # noqa: F401  (loads scipy's own BLAS before stage_blas limits it)
from threadpoolctl import threadpool_limits

from panelflutter_cli.store.artifacts import read_h5_verified, write_h5_atomic
from panelflutter_cli.store.cache import artifact_key, artifact_path
from panelflutter_cli.case.digest import section_digest
from panelflutter_cli.control.closedloop import simulate as _simulate
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.stages.modal import modal_key

CONTROL_SECTIONS = ["aero", "control", "sensors", "simulation", "piezo"]
#: BLAS threads of every stage computation that feeds a result (main process and workers alike).
#: OpenBLAS results change in the last bits with the thread count, and joblib's loky workers run with
#: cpu_count // n_jobs threads; the closed-loop transients amplify such differences (measured with
#: ``configs/sweep_isotropic.yaml``, opt0 at yaw 45: the W_max/h histories at lambda 1880 differ by
#: O(1) between 1 and 2 threads), so every stage runs with this fixed count.
STAGE_BLAS_THREADS = 1


@contextmanager
def stage_blas():
    """Run the enclosed computation with :data:`STAGE_BLAS_THREADS` BLAS threads in every loaded
    BLAS library (numpy's and scipy's; numba's LAPACK calls go through scipy's)."""
    with threadpool_limits(limits=STAGE_BLAS_THREADS, user_api="blas"):
        yield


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


def check_sample_rate(model, case) -> None:
    """Refuse a controller rate below twice the highest retained mode frequency (exit 2).

    A sampled controller cannot act on a mode above its Nyquist frequency; the default 10 kHz is
    about ten times the highest mode of the 16-mode panels.
    """
    c = case.control
    f_max = float(np.max(model.omega)) / (2 * np.pi)
    if c.controller != "none" and c.sample_rate_hz < 2.0 * f_max:
        raise CaseError(f"control.sample_rate_hz: {c.sample_rate_hz:g} Hz is below twice the highest retained "
                        f"mode frequency ({f_max:.1f} Hz); allowed: >= {2.0 * f_max:.0f} Hz "
                        f"(about 10 x, the default 10000 Hz, is advisable)")


def sim_kwargs(model, case) -> dict:
    """Keyword arguments of :func:`panelflutter_cli.control.closedloop.simulate` from the case."""
    check_sample_rate(model, case)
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
    ctl = case.control.controller
    with stage_blas():
        x0 = ol(lam)
        try:
            return _simulate(model, lam, yaw, ca, controller=ctl, duration=case.simulation.duration,
                             control_on=case.simulation.control_on if ctl != "none" else case.simulation.duration,
                             x0=x0, **sim_kwargs(model, case))
        except NumericalError as exc:
            raise NumericalError(f"stage simulate ({ctl} design at lambda={lam:.2f}): {exc}") from exc


def find_lambda_max(model, case, progress=None, ol: OpenLoopLCO | None = None, cache_dir=None) -> dict:
    """Expanding search then bisection for lambda_max of the case's controller (see module protocol).

    Starts at 1.1 lambda_cr (or ``simulation.search_lambda``), multiplies lambda by 1.3 until the
    LCO is not suppressed, then bisects to ``simulation.search_tol``. Every evaluated lambda is
    stored as its own artifact in ``cache_dir`` (kind ``lambda_max_point``), so an interrupted search
    resumes from its finished points. ``lambda_max`` is the lower end of the first failing bracket
    (failure windows narrower than the x1.3 search grid can be missed);
    ``lambda_suppressed_max`` the largest evaluated lambda that was suppressed (the two differ when
    suppression is not monotone). The bracket ends are checked (suppressed at the low end, not at
    the high end) and two probes at 1.15 and 1.3 times the first failure must fail too, else
    ``monotone_ok`` is False and the message names the lambdas suppressed again; a lambda whose open-loop response decays (no LCO) counts as
    suppressed and says so in its status.

    Well-posedness: near lambda_max the saturated closed-loop transient is chaotic, so the verdict at a
    lambda inside the final bisection bracket can flip with round-off (another machine, another BLAS
    thread count), and the bisection endpoints move by up to the search grid step. The result therefore
    also carries ``grid_bracket`` = [last suppressed, first failing] lambda of the expanding x1.3 grid
    (1.1 lambda_cr x 1.3^k, or ``simulation.search_lambda``): its ends are fixed numbers and only the
    verdicts at them, made with W_max/h far from ``wmax_tol`` except by chance, can change. Records
    compare ``grid_bracket``; ``bracket`` / ``lambda_max`` are the bisection's, to ``search_tol``.
    The whole search runs with :data:`STAGE_BLAS_THREADS` BLAS threads.

    Returns
    -------
    dict
        ``lambda_max``, ``bracket`` (bisection, [suppressed, not suppressed]), ``grid_bracket``,
        ``lambda_cr``, ``monotone_ok``, ``message``, ``history`` (every evaluation), ``protocol``,
        ``lambda_suppressed_max``.
    """
    with stage_blas():
        return _find_lambda_max(model, case, progress, ol, cache_dir)


def _find_lambda_max(model, case, progress, ol, cache_dir) -> dict:
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    ol = ol or OpenLoopLCO(model, yaw, ca, progress=progress)
    fl = flutter_boundary(model, yaw, ca)
    kw = sim_kwargs(model, case)
    sim = case.simulation
    ctl = case.control.controller
    history = []

    def evaluate(lam) -> dict:
        try:
            x0 = ol(lam)
            if ol.amplitude(lam) == 0.0:
                return dict(lam=lam, suppressed=True, wmax_before=0.0, wmax_after=0.0, peak_voltage=0.0,
                            status="no open-loop LCO (decayed)")
            r = _simulate(model, lam, yaw, ca, controller=ctl, duration=sim.duration, control_on=sim.control_on,
                          x0=x0, **kw)
        except NumericalError as exc:
            return dict(lam=lam, suppressed=False, wmax_before=float("nan"), wmax_after=float("nan"),
                        peak_voltage=0.0, status=f"design failed: {exc}")
        return dict(lam=lam, suppressed=bool(r.suppressed), wmax_before=float(r.wmax_before),
                    wmax_after=float(r.wmax_after), peak_voltage=float(r.peak_voltage), status=r.status)

    def ok(lam) -> bool:
        lam = float(lam)
        key = sim_key(case, {"lambda_max_point": lam})
        path = cached_path(cache_dir, False, "lambda_max_point", key) if cache_dir is not None else None
        h = load_summary(path, key, "lambda_max_point") if path is not None else None
        if h is None:
            h = evaluate(lam)
            if path is not None:
                write_h5_atomic(path, {"lam": np.array([lam])}, {"summary": json.dumps(h, default=float)},
                                key=key, kind="lambda_max_point")
        history.append(h)
        if progress:
            verdict = "suppressed" if h["suppressed"] else "NOT suppressed"
            progress(f"lambda={lam:.1f}: {verdict} ({h['status']}; W/h {h['wmax_before']:.3f} -> "
                     f"{h['wmax_after']:.2e}, peak {h['peak_voltage']:.0f} V)")
        return bool(h["suppressed"])

    base = {"lambda_cr": fl.lambda_cr, "protocol": protocol_text(case), "lambda_suppressed_max": float("nan")}
    if sim.search_lambda is None and not fl.found:
        nan = float("nan")
        return dict(base, lambda_max=nan, bracket=[nan, nan], grid_bracket=[nan, nan], monotone_ok=True,
                    history=history, lambda_cr_note=fl.note,
                    message=f"lambda_max undefined: {fl.note}; give simulation.search_lambda to search anyway")
    if sim.search_lambda is not None:
        lo, hi = map(float, sim.search_lambda)
        ok_lo, ok_hi = ok(lo), ok(hi)
        if not ok_lo or ok_hi:
            msg = (f"monotonicity violated at the bracket: suppressed({lo:g}) = {ok_lo}, "
                   f"suppressed({hi:g}) = {ok_hi}")
            return dict(base, lambda_max=hi if ok_hi else float("nan"), bracket=[lo, hi], grid_bracket=[lo, hi],
                        monotone_ok=False, history=history, message=msg)
    else:
        lo = 1.1 * fl.lambda_cr
        if not ok(lo):
            return dict(base, lambda_max=float(fl.lambda_cr), bracket=[fl.lambda_cr, lo],
                        grid_bracket=[float(fl.lambda_cr), lo], monotone_ok=True,
                        history=history, message="not suppressed at 1.1 lambda_cr")
        hi = lo * 1.3
        while ok(hi):
            lo, hi = hi, hi * 1.3
            if hi > 2e4:
                raise NumericalError("stage lambda_max: suppressed up to lambda = 2e4; no upper bracket")
    grid = [float(lo), float(hi)]
    steps = 0
    while hi - lo > sim.search_tol and steps < 40:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        steps += 1
    msg = f"expanding search + bisection: {steps} steps, bracket width {hi - lo:.4g}"
    # the bisection assumes suppression is monotone in lambda: probe above the bracket
    again = [lam for lam in (1.15 * hi, 1.3 * hi) if ok(lam)]
    if again:
        msg += (f"; NOT monotone: suppressed again at lambda = {', '.join(f'{x:.1f}' for x in again)} "
                f"above the first failure at {hi:.1f}")
    return dict(base, lambda_max=lo, bracket=[lo, hi], grid_bracket=grid, monotone_ok=not again, history=history,
                message=msg,
                lambda_suppressed_max=max(h["lam"] for h in history if h["suppressed"]))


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
