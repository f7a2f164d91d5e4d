"""Flutter boundary against Mach number: linearised potential flow beside first-order piston theory.

The SS isotropic square of ``isotropic_square.yaml`` (a = b = 0.305 m, h = 1.27 mm, aluminium, no
structural damping, the 16 modes (1,1)..(4,4); quick mode: 9 modes (1,1)..(3,3) on a 12 x 12 mesh
and a coarser force quadrature) at yaw 0 and 45 deg, M from 1.1 to 5, at a stated flight condition:
sea level (ISA: air density 1.225 kg/m^3, speed of sound 340.294 m/s; stated here: a case's ``aero.flight``
fixes q and rho, this study a flow speed). At each Mach number the flow speed is ``U = M c``; the dynamic pressure
(the air density) is varied, so ``lambda = 2 q a^3 / (beta D110)`` and ``c_a = lambda (a omega0 / U)^2``
move together (:func:`panelflutter_cli.aero.flutter.boundary_at_speed`); ``q_cr = lambda_cr beta
D110 / (2 a^3)`` [Pa], beside the sea-level ``q = rho U^2 / 2``.

For each (M, yaw): the generalised forces and their rational fit (:mod:`panelflutter_cli.aero`, fit
error and lag roots reported), lambda_cr of piston theory, of potential flow (any growing eigenvalue:
``lambda_cr``) and of its coupled-mode flutter (eigenvalues shared by modes, :data:`SINGLE_SHARE`), the
modes whose aerodynamic damping is negative at vanishing dynamic pressure (single-mode flutter,
``Im Q_rr(k_r) < 0`` at their own reduced frequency k_r = omega_r a / U) and the fastest single-mode
growth rate at half the piston-theory lambda_cr (with the structural damping ratio that would cancel it).
Then one time-domain LCO in the single-mode region, started in the unstable mode: its shape.
"""
from __future__ import annotations

import sys
import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.aero.flutter import (SINGLE_SHARE, boundary_at_speed, interpolant, mode_share, pk_boundary,
                                            pk_roots, unstable_roots)
from panelflutter_cli.aero.model import AeroSettings, PotentialFlow, tabulate, with_aero
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.stages.base import stage_blas

NAME = "potential_flow_mach"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
#: Beyond the paper (the lead's reproduce split reads this).
IS_PAPER = False
RHO_SEA_LEVEL, C_SEA_LEVEL = 1.225, 340.294
ALTITUDE = "sea level (ISA: rho = 1.225 kg/m^3, c = 340.294 m/s)"
YAWS = (0.0, 45.0)
MACH_FULL = (1.1, 1.15, 1.2, 1.25, 1.3, 1.35, 1.4, 1.45, 1.5, 1.55, 1.6, 1.7, 1.8, 2.0, 2.5, 3.0, 4.0, 5.0)
MACH_QUICK = (1.2, 1.4, 2.0, 4.0)
#: A lag-state boundary counts as confirmed when the p-k root there is this close to neutral (|Re s| / |s|).
PK_CONFIRM = 1e-3
#: Relative agreement asked of the coupled-mode lambda_cr of the two theories.
AGREE = 0.05
#: Reference dynamic pressure of the single-mode growth rates, as a fraction of piston theory's lambda_cr.
LAMBDA_REF_RATIO = 0.5
#: The time-domain single-mode LCO: Mach number, lambda, start amplitude (x h in the unstable mode).
LCO_FULL = (1.55, 200.0, 0.05)
LCO_QUICK = (1.35, 150.0, 0.05)


def _setup(quick: bool):
    if quick:
        ov = ["mesh.nx=12", "mesh.ny=12", "modes.count=9", "modes.mn_max=[3,3]"]
        return common.case("isotropic_square", ov), 0.75, 0, MACH_QUICK, LCO_QUICK
    return common.case("isotropic_square", ["mesh.nx=16", "mesh.ny=16"]), 1.0, 0, MACH_FULL, LCO_FULL


def _settings(model, u_over_a: float, quadrature: float, n_k: int) -> AeroSettings:
    base = AeroSettings(1.2 * float(model.omega.max()) / u_over_a, n_k=n_k)
    res = base.resolution if quadrature == 1.0 else base.resolution.scaled(quadrature)
    return AeroSettings(base.k_max, n_k=n_k, resolution=res)


def point(model, mach: float, yaw: float, quadrature: float, n_k: int) -> tuple[dict, object]:
    """One (M, yaw): forces, fit, boundaries, single-mode modes and growth. Returns (row, model with aero)."""
    t0 = time.perf_counter()
    U = mach * C_SEA_LEVEL
    ua = U / model.a
    beta = np.sqrt(mach**2 - 1.0)
    tab = tabulate(model, mach, yaw, _settings(model, ua, quadrature, n_k))
    pf = with_aero(model, PotentialFlow(mach, yaw, tab.fit))
    step = 20.0 if quadrature < 1.0 else 10.0
    b_pis = boundary_at_speed(model, yaw, ua, lam_step=step)
    b_any = boundary_at_speed(pf, yaw, ua, lam_step=step)
    b_cpl = boundary_at_speed(pf, yaw, ua, lam_step=step, kind="coupled")
    qf = interpolant(tab.k, tab.Q)
    r2 = (model.omega0 / ua) ** 2
    pk_check = _pk_check(model, qf, mach, b_cpl, r2, tab.k.max())
    pk_any = pk_boundary(model, qf, mach, ua, tab.k.max(), lam_step=step)
    k_r = model.omega / ua
    damp = np.array([qf(min(k, tab.k.max()))[r, r].imag for r, k in enumerate(k_r)])
    single = [list(map(int, model.mn[r])) for r in np.flatnonzero(damp < 0)]
    lam_ref = LAMBDA_REF_RATIO * b_pis.lambda_cr
    roots = [(s, j, sh) for s, j, sh in unstable_roots(pf, lam_ref, yaw, r2 * lam_ref) if sh >= SINGLE_SHARE]
    grow = ({"sigma_per_s": roots[0][0].real, "frequency_hz": roots[0][0].imag / (2 * np.pi),
             "mode": list(map(int, model.mn[roots[0][1]])), "share": roots[0][2],
             "zeta_to_cancel": roots[0][0].real / abs(roots[0][0])} if roots else None)
    q_of = lambda lam: lam * beta * model.D110 / (2 * model.a**3)
    row = {"mach": mach, "yaw_deg": yaw, "U": U, "k_max": float(tab.k.max()), "n_lags": int(tab.fit.poles.size),
           "fit_error": tab.fit.max_error, "n_samples": tab.n_samples,
           "lambda_cr_piston": b_pis.lambda_cr, "lambda_cr_potential_any": b_any.lambda_cr,
           "lambda_cr_potential": b_cpl.lambda_cr, "frequency_hz_piston": b_pis.frequency_hz,
           "frequency_hz_potential": b_cpl.frequency_hz, "modes_piston": [list(m) for m in b_pis.mn],
           "modes_potential": [list(m) for m in b_cpl.mn], "modes_potential_any": [list(m) for m in b_any.mn],
           "kind": "single-mode" if b_any.lambda_cr < b_cpl.lambda_cr else "coupled",
           "q_cr_piston_kpa": q_of(b_pis.lambda_cr) / 1e3, "q_cr_potential_kpa": q_of(b_cpl.lambda_cr) / 1e3,
           "q_cr_potential_any_kpa": q_of(b_any.lambda_cr) / 1e3, "q_sea_level_kpa": 0.5 * RHO_SEA_LEVEL * U**2 / 1e3,
           "pk_check": pk_check, "confirmed": bool(pk_check < PK_CONFIRM), "lambda_cr_pk_any": pk_any,
           "n_k": int(tab.k.size), "single_mode_at_zero_q": single, "lambda_ref": lam_ref, "single_mode_growth": grow,
           "t_table_s": tab.t_table_s, "t_fit_s": tab.t_fit_s,
           "wall_s": time.perf_counter() - t0}
    print(f"  M {mach:g} yaw {yaw:g}: piston {b_pis.lambda_cr:.1f}, potential {b_cpl.lambda_cr:.1f} "
          f"(any {b_any.lambda_cr:.1f}), {tab.fit.poles.size} lags, fit {100 * tab.fit.max_error:.2g} %, "
          f"single-mode {single}, {row['wall_s']:.1f} s", file=sys.stderr, flush=True)
    return row, pf


def _pk_check(model, qf, mach, b, r2, k_max) -> float:
    """|Re s| / |s| of the p-k root (no fit) nearest the fitted boundary's flutter frequency, at its lambda_cr:
    about 0 when the lag-state boundary is the harmonic one (nan without a boundary)."""
    if not np.isfinite(b.lambda_cr):
        return float("nan")
    roots = pk_roots(model, qf, mach, b.lambda_cr, r2 * b.lambda_cr, k_max)
    j = int(np.argmin(np.abs(np.abs(roots.imag) / (2 * np.pi) - b.frequency_hz)))
    return float(abs(roots[j].real) / abs(roots[j]))


def agreement_mach(rows: list[dict], yaw: float) -> dict:
    """The Mach number above which the coupled-mode lambda_cr of the two theories agree within :data:`AGREE`:
    the first grid M from which every larger one agrees, and the crossing interpolated linearly in M."""
    sel = sorted((r for r in rows if r["yaw_deg"] == yaw), key=lambda r: r["mach"])
    dev = [abs(r["lambda_cr_potential"] / r["lambda_cr_piston"] - 1.0) for r in sel]
    k = len(sel)
    while k > 0 and dev[k - 1] <= AGREE:
        k -= 1
    if k == len(sel):
        return {"grid": None, "interpolated": None}
    grid = sel[k]["mach"]
    if k == 0:
        return {"grid": grid, "interpolated": grid}
    m0, m1, d0, d1 = sel[k - 1]["mach"], grid, dev[k - 1], dev[k]
    return {"grid": grid, "interpolated": m0 + (AGREE - d0) / (d1 - d0) * (m1 - m0) if d1 != d0 else grid}


def high_mach_rate(rows: list[dict], yaw: float, m_min: float = 2.0) -> float | None:
    """Slope of log |lambda_pot / lambda_pis - 1| against log M over M >= m_min (None with < 2 points)."""
    sel = [r for r in rows if r["yaw_deg"] == yaw and r["mach"] >= m_min]
    d = np.array([abs(r["lambda_cr_potential"] / r["lambda_cr_piston"] - 1.0) for r in sel])
    if len(sel) < 2 or not np.all(d > 0):
        return None
    return float(np.polyfit(np.log([r["mach"] for r in sel]), np.log(d), 1)[0])


def single_mode_lco(model, spec, quadrature: float, n_k: int) -> dict:
    """Time-domain LCO at (M, lambda) of ``spec`` (yaw 0), started at ``amp x h`` in the fastest-growing
    single mode there."""
    mach, lam, amp = spec
    ua = mach * C_SEA_LEVEL / model.a
    r2 = (model.omega0 / ua) ** 2
    tab = tabulate(model, mach, 0.0, _settings(model, ua, quadrature, n_k))
    pf = with_aero(model, PotentialFlow(mach, 0.0, tab.fit))
    roots = unstable_roots(pf, lam, 0.0, r2 * lam)
    if not roots:
        return {"mach": mach, "lambda": lam, "status": "stable (no growing eigenvalue)"}
    s, j, share = roots[0]
    q0 = np.zeros(model.n)
    q0[j] = amp * model.h
    t0 = time.perf_counter()
    res = lco_time(pf, lam, 0.0, r2 * lam, q0=q0, t_max=6.0)
    jl, share_lco = mode_share(res.Q, model.omega) if np.all(np.isfinite(res.Q)) else (j, float("nan"))
    return {"mach": mach, "lambda": lam, "ca": r2 * lam, "unstable_roots": [
                {"sigma_per_s": z.real, "frequency_hz": z.imag / (2 * np.pi), "mode": list(map(int, model.mn[i])),
                 "share": sh} for z, i, sh in roots],
            "start_mode": list(map(int, model.mn[j])), "status": res.status.time_status, "wmax_over_h": res.amplitude,
            "frequency_hz": res.frequency / (2 * np.pi), "lco_mode": list(map(int, model.mn[jl])),
            "lco_share": share_lco, "t_final": res.t_final, "peak_t": res.peak_t, "peak_amp": res.peak_amp,
            "n_states": 2 * model.n + tab.fit.poles.size * model.n, "wall_s": time.perf_counter() - t0}


def main(quick: bool = False) -> dict:
    """Compute the table; writes ``studies/out/potential_flow_mach.json``."""
    t0 = time.perf_counter()
    case, quadrature, n_k, machs, lco_spec = _setup(quick)
    model = common.model_of(case)
    rows = []
    with stage_blas():
        for yaw in YAWS:
            for mach in machs:   # no stage keeps a point: a warm run reads it back (common.memo)
                rows.append(common.memo(f"{NAME}.point", {"quick": quick, "mach": mach, "yaw": yaw},
                                        lambda: point(model, mach, yaw, quadrature, n_k)[0]))
        lco = common.memo(f"{NAME}.lco", {"quick": quick}, lambda: single_mode_lco(model, lco_spec, quadrature, n_k))
    res = {"quick": quick, "altitude": ALTITUDE, "n_modes": model.n, "mesh": [case.mesh.nx, case.mesh.ny],
           "rows": rows, "lco": lco, "agree": AGREE, "single_share": SINGLE_SHARE}
    res["agreement"] = {f"{yaw:g}": agreement_mach(rows, yaw) for yaw in YAWS}
    res["high_mach_rate"] = {f"{yaw:g}": high_mach_rate(rows, yaw) for yaw in YAWS}
    regions = {}
    for yaw in YAWS:
        ms = [r["mach"] for r in rows if r["yaw_deg"] == yaw and r["single_mode_at_zero_q"]]
        regions[f"{yaw:g}"] = [min(ms), max(ms)] if ms else None
    res["single_mode_region"] = regions
    summary = []
    for r in rows:
        tag = f"M={r['mach']:g} yaw {r['yaw_deg']:g}"
        summary.append((f"{tag}: lambda_cr potential flow (coupled) / piston theory",
                        r["lambda_cr_potential"] / r["lambda_cr_piston"], None))
        summary.append((f"(info) {tag}: lambda_cr potential flow, piston theory", r["lambda_cr_potential"],
                        r["lambda_cr_piston"]))
        summary.append((f"(info) {tag}: rational-fit error, lag roots", r["fit_error"], r["n_lags"]))
        summary.append((f"(info) {tag}: p-k check |Re s|/|s| at the boundary, lambda_cr any (lag states, p-k)",
                        r["pk_check"], [r["lambda_cr_potential_any"], r["lambda_cr_pk_any"]]))
    for yaw in YAWS:
        a = res["agreement"][f"{yaw:g}"]
        summary.append((f"yaw {yaw:g}: Mach number above which the theories agree within 5 % (grid)", a["grid"], None))
        summary.append((f"(info) yaw {yaw:g}: single-mode region at vanishing q (Mach range)", regions[f"{yaw:g}"], None))
    if "wmax_over_h" in lco:
        summary.append((f"single-mode LCO at M={lco['mach']:g}, lambda={lco['lambda']:g}: W_max/h", lco["wmax_over_h"], None))
        summary.append((f"(info) single-mode LCO: share of mode {lco['lco_mode']}", lco["lco_share"], None))
    res["summary"] = summary
    res["wall_s"] = time.perf_counter() - t0
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """lambda_cr and q_cr against M (potential flow and piston theory, yaw 0 and 45); the single-mode LCO."""
    import matplotlib.pyplot as plt

    from panelflutter_cli.plots.potential_flow import mach_figure

    fig = mach_figure(res["rows"], f"SS square, {res['n_modes']} modes, {res['altitude'].split(' (')[0]}")
    common.save_png(fig, NAME)
    lco = res["lco"]
    if "peak_t" in lco:
        fig, ax = plt.subplots(figsize=(5.5, 3.5), layout="constrained")
        ax.plot(lco["peak_t"], lco["peak_amp"], ".-", ms=3)
        ax.set(xlabel="t [s]", ylabel=r"$W_{max}/h$ per period",
               title=f"single-mode LCO, M = {lco['mach']:g}, lambda = {lco['lambda']:g}: mode {lco['lco_mode']} "
                     f"({100 * lco['lco_share']:.1f} %)")
        ax.grid(alpha=0.3)
        common.save_png(fig, f"{NAME}_lco")


if __name__ == "__main__":
    plot(common.cli_main(main))
