"""Fig. 5: flutter deflection shapes of the SS isotropic square at W_max/h = 1, yaw 0, 15, 30, 45 deg.

16 modes (1,1)..(4,4), 12x12 mesh, c_a = 0.01. The shape is w(x, y) at the instant of the period
at which max |w| is reached, reconstructed from all harmonic-balance coefficients X.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.plots.modes import flutter_shapes

NAME = "fig05_flutter_shapes"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
YAWS = (0, 15, 30, 45)
N_THETA = 720


def q_of_theta(X: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Modal history q(theta), shape (n_theta, n), from HB coefficients X (2H+1, n).

    X rows: mean, then (cos, sin) for h = 1..H.
    """
    H = (X.shape[0] - 1) // 2
    cols = [np.ones_like(theta)]
    for h in range(1, H + 1):
        cols += [np.cos(h * theta), np.sin(h * theta)]
    return np.column_stack(cols) @ X


def grid_of(nodes: np.ndarray):
    """Index array (ny+1, nx+1) mapping the structured node grid to node numbers, and x, y axes."""
    xs, ys = np.unique(nodes[:, 0].round(12)), np.unique(nodes[:, 1].round(12))
    ix = np.searchsorted(xs, nodes[:, 0].round(12))
    iy = np.searchsorted(ys, nodes[:, 1].round(12))
    idx = np.full((ys.size, xs.size), -1)
    idx[iy, ix] = np.arange(nodes.shape[0])
    if (idx < 0).any():
        raise ValueError("nodes are not a structured grid")
    return idx, xs, ys


def shape_at_max(model, X: np.ndarray) -> dict:
    """Deflection at the instant of max |w| over nodes and the period (in units of h)."""
    th = 2 * np.pi * np.arange(N_THETA) / N_THETA
    w = q_of_theta(X, th) @ model.w_modes.T                  # (n_theta, n_nodes)
    k, i = np.unravel_index(np.argmax(np.abs(w)), w.shape)
    idx, xs, ys = grid_of(model.nodes)
    # the LCO phase is arbitrary: show the instant at which the peak is positive
    W = np.sign(w[k, i]) * w[k][idx] / model.h
    return {"theta_max": th[k], "node_max": int(i), "x_max": model.nodes[i], "w_over_h": W,
            "x": xs / model.a, "y": ys / model.b, "wmax_over_h": float(np.abs(w).max() / model.h)}


def main(quick: bool = False) -> dict:
    """Compute the shapes; writes ``studies/out/fig05_flutter_shapes.json``."""
    ov = common.mesh_overrides(True) + ["modes.mn_max=[3,3]", "modes.count=9"] if quick else []
    c = common.case("isotropic_square", ov)
    model = common.model_of(c)
    res = {"quick": quick, "n_modes": model.n, "mesh": [c.mesh.nx, c.mesh.ny], "shapes": {}}
    summary = []
    for yaw in (YAWS[::3] if quick else YAWS):
        pts, fl = lco_curve(model, yaw, c.aero.ca, [0.5, 1.0] if quick else [0.25, 0.5, 0.75, 1.0],
                            harmonics=c.lco.harmonics)
        p = pts[-1]
        s = shape_at_max(model, p.X)
        s.update({"lambda": p.lam, "frequency_hz": p.frequency_hz, "converged": all(q.converged for q in pts),
                  "lambda_cr": fl.lambda_cr, "modal_participation": np.abs(p.Q) / np.abs(p.Q).max(),
                  "mn": model.mn})
        res["shapes"][str(yaw)] = s
        summary.append((f"Fig5 yaw {yaw}: lambda at W/h=1", p.lam if s["converged"] else np.nan, None))
        summary.append((f"Fig5 yaw {yaw}: max at (x/a, y/b)", f"({s['x_max'][0] / model.a:.2f}, {s['x_max'][1] / model.b:.2f})", None))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """Contour plots of w/h, one per yaw, flow direction arrow."""
    common.save_png(flutter_shapes(res), NAME, cases=("isotropic_square",))


if __name__ == "__main__":
    plot(common.cli_main(main))
