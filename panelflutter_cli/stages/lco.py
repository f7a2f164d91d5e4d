"""LCO stage: flutter boundary plus LCO curves of a case (frequency and/or time domain), cached."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panelflutter_cli.store.artifacts import read_h5_verified, write_h5_atomic
from panelflutter_cli.store.cache import artifact_key, artifact_path
from panelflutter_cli.case.digest import section_digest
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.lco_freq import lco_at_lambdas, lco_curve
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.stages.modal import modal_key
from panelflutter_cli.dynamics.validity import SLOPE_LIMIT, SLOPE_VALID, amplitude_limit, valid_amplitude

KIND = "lco"


def lco_key(case) -> str:
    """Key of the LCO artifact: the modal key plus the aero and lco sections."""
    return artifact_key(KIND, {"modal": modal_key(case), "sections": section_digest(case, ["aero", "lco"])})


def _check_amplitudes(model, case) -> None:
    """Refuse ``lco.amplitudes`` beyond the von Karman range (:mod:`panelflutter_cli.dynamics.validity`)."""
    amps = case.lco.amplitudes or ()
    limit = amplitude_limit(model.h, model.a, model.b)
    bad = [a for a in amps if a > limit]
    if bad:
        raise CaseError(f"lco.amplitudes: {bad} beyond the range of the von Karman plate model for this "
                        f"panel; allowed: W_max/h <= {limit:.3g} (slope pi W/min(a, b) <= {SLOPE_LIMIT} rad; "
                        f"results beyond W_max/h = {valid_amplitude(model.h, model.a, model.b):.3g} are flagged)")


def _freq(model, case, progress):
    lc = case.lco
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    _check_amplitudes(model, case)
    cb = (lambda k, n, p: progress(f"lum-ntf {k}/{n}: lambda={p.lam:.1f} W/h={p.wmax_over_h:.3f}")) if progress else None
    if lc.lam is not None:
        pts, fl = lco_at_lambdas(model, yaw, ca, lc.lam, lc.harmonics, cb)
    else:
        pts, fl = lco_curve(model, yaw, ca, lc.amplitude_grid, lc.harmonics, cb)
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


def run_lco(model, case, progress=None) -> dict:
    """Compute the LCO results of ``case`` on ``model``.

    Returns
    -------
    dict with ``lambda_cr``, ``flutter_frequency_hz``, ``flutter_modes``, ``method`` and, per method
    (``lum-ntf`` and/or ``time``), ``lambda``, ``wmax_over_h``, ``frequency_hz``, ``Q`` (k, n) complex,
    plus for time: ``status``, ``peak_t``/``peak_amp`` convergence records and ``t_final``.
    """
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    method = case.lco.method
    fl = flutter_boundary(model, yaw, ca)
    out = {"lambda_cr": fl.lambda_cr, "flutter_frequency_hz": fl.frequency_hz,
           "flutter_modes": [list(x) for x in fl.mn], "method": method,
           "valid_wmax_over_h": valid_amplitude(model.h, model.a, model.b)}
    if not np.isfinite(fl.lambda_cr):
        out["lambda_cr_note"] = fl.note
    lams = None
    if method in ("lum-ntf", "both"):
        pts, _ = _freq(model, case, progress)
        out["lum-ntf"] = {"lambda": np.array([p.lam for p in pts]),
                          "wmax_over_h": np.array([p.wmax_over_h for p in pts]),
                          "frequency_hz": np.array([p.frequency_hz for p in pts]),
                          "Q": np.array([p.Q for p in pts]), "residual": np.array([p.residual for p in pts]),
                          "converged": np.array([p.converged for p in pts])}
        lams = out["lum-ntf"]["lambda"][out["lum-ntf"]["converged"]]
    if method in ("time", "both"):
        if lams is None:
            if case.lco.lam is not None:
                lams = np.asarray(case.lco.lam, float)
            else:
                lams = np.array([p.lam for p in _freq(model, case, None)[0] if p.converged], float)
        rows = []
        for k, L in enumerate(lams):
            r = lco_time(model, float(L), yaw, ca, t_max=case.lco.t_end, tol=case.lco.rtol)
            if r.status in ("diverged", "not_converged"):
                raise NumericalError(f"stage lco (time) at lambda={L:.2f}: {r.message}")
            rows.append(r)
            if progress:
                progress(f"time {k + 1}/{len(lams)}: lambda={L:.1f} W/h={r.amplitude:.4f} ({r.status}, t={r.t_final:.2f} s)")
        out["time"] = {"lambda": np.asarray(lams, float), "wmax_over_h": np.array([r.amplitude for r in rows]),
                       "frequency_hz": np.array([r.frequency / (2 * np.pi) if r.amplitude > 0 else np.nan for r in rows]),
                       "Q": np.array([r.Q for r in rows]), "status": [r.status for r in rows],
                       "t_final": np.array([r.t_final for r in rows]),
                       "peak_t": [r.peak_t for r in rows], "peak_amp": [r.peak_amp for r in rows]}
    return out


def save_lco(path: Path, key: str, res: dict, meta: dict) -> None:
    """Write the LCO artifact (flat datasets ``<method>_<name>``, ragged records with offsets)."""
    ds = {}
    for m in ("lum-ntf", "time"):
        if m not in res:
            continue
        p = m.replace("-", "_")
        r = res[m]
        for name in ("lambda", "wmax_over_h", "frequency_hz", "t_final", "residual", "converged"):
            if name in r:
                ds[f"{p}_{name}"] = np.asarray(r[name], float)
        ds[f"{p}_Q_real"], ds[f"{p}_Q_imag"] = np.real(r["Q"]), np.imag(r["Q"])
        if "peak_t" in r:
            lens = np.array([len(x) for x in r["peak_t"]], np.int64)
            ds[f"{p}_record_offsets"] = np.concatenate([[0], np.cumsum(lens)])
            ds[f"{p}_record_t"] = np.concatenate(r["peak_t"]) if lens.sum() else np.zeros(0)
            ds[f"{p}_record_wmax_over_h"] = np.concatenate(r["peak_amp"]) if lens.sum() else np.zeros(0)
    summary = {k: res[k] for k in ("lambda_cr", "flutter_frequency_hz", "flutter_modes", "method",
                                   "valid_wmax_over_h", "lambda_cr_note") if k in res}
    if "time" in res:
        summary["time_status"] = res["time"]["status"]
    write_h5_atomic(path, ds, {"summary": json.dumps(summary), "meta": json.dumps(meta, default=str)},
                    key=key, kind=KIND)


def load_lco(path: Path, key: str) -> dict | None:
    """Read a verified LCO artifact back into the dict form of :func:`run_lco` (None if absent/invalid)."""
    got = read_h5_verified(path, key, KIND)
    if got is None:
        return None
    ds, attrs = got
    res = json.loads(attrs["summary"])
    for m in ("lum-ntf", "time"):
        p = m.replace("-", "_")
        if f"{p}_lambda" not in ds:
            continue
        r = {n: ds[f"{p}_{n}"] for n in ("lambda", "wmax_over_h", "frequency_hz")}
        if f"{p}_converged" in ds:
            r["converged"] = ds[f"{p}_converged"].astype(bool)
        r["Q"] = ds[f"{p}_Q_real"] + 1j * ds[f"{p}_Q_imag"]
        if m == "time":
            r["status"] = res.get("time_status", [])
            off = ds[f"{p}_record_offsets"]
            r["peak_t"] = [ds[f"{p}_record_t"][off[i]:off[i + 1]] for i in range(len(off) - 1)]
            r["peak_amp"] = [ds[f"{p}_record_wmax_over_h"][off[i]:off[i + 1]] for i in range(len(off) - 1)]
        res[m] = r
    return res


def load_or_run_lco(model, case, cache_dir, no_cache=False, progress=None):
    """Cached :func:`run_lco`: returns ``(result, path, cached)``."""
    use = cache_dir is not None and not no_cache
    key = lco_key(case)
    path = artifact_path(cache_dir, KIND, key) if use else None
    if use:
        res = load_lco(path, key)
        if res is not None:
            return res, path, True
    res = run_lco(model, case, progress)
    if use:
        save_lco(path, key, res, {"yaw_deg": case.aero.yaw_deg, "ca": case.aero.ca})
    return res, path, False
