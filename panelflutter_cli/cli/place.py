"""``flutter place CASE``: NFCG / NKFEG maps, best cells and rectangles per yaw, grouped configuration."""
from __future__ import annotations

import json
import time
from pathlib import Path

import click
import numpy as np

from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options, nonempty_path
from panelflutter_cli.errors import CaseError

PLACEMENT_SECTIONS = ["placement", "aero", "control", "sensors"]


def placement_key(case) -> str:
    """Artifact key: modal key + the placement, aero, control and sensors sections."""
    from panelflutter_cli.store.cache import artifact_key
    from panelflutter_cli.case.digest import section_digest
    from panelflutter_cli.stages.modal import modal_key

    return artifact_key("placement", {"modal": modal_key(case),
                                      "sections": section_digest(case, PLACEMENT_SECTIONS)})


def _compute(model, case) -> dict:
    from panelflutter_cli import placement as pl

    res = pl.place(model, case)
    confs = pl.configurations(res, pl.is_self_sensing(case), case.placement.group_cover)
    return {"yaw_deg": [r.yaw_deg for r in res],
            "nfcg": np.array([r.nfcg for r in res]), "nkfeg": np.array([r.nkfeg for r in res]),
            "actuator_cells": [list(r.actuator_cells) for r in res],
            "sensor_cells": [list(r.sensor_cells) for r in res],
            "actuator_rect": [list(r.actuator_rect) for r in res],
            "sensor_rect": [list(r.sensor_rect) for r in res],
            "residuals": [[r.lqr_residual, r.kalman_residual] for r in res],
            "configurations": confs}


def _save(path, key, out) -> None:
    from panelflutter_cli.store.artifacts import write_h5_atomic

    ds = {"yaw_deg": np.asarray(out["yaw_deg"], float), "nfcg": out["nfcg"], "nkfeg": out["nkfeg"],
          "actuator_cells": np.asarray(out["actuator_cells"], int), "sensor_cells": np.asarray(out["sensor_cells"], int),
          "actuator_rect": np.asarray(out["actuator_rect"], int), "sensor_rect": np.asarray(out["sensor_rect"], int)}
    summ = {k: out[k] for k in ("residuals", "configurations")}
    write_h5_atomic(path, ds, {"summary": json.dumps(summ)}, key=key, kind="placement")


def _load(path, key):
    from panelflutter_cli.store.artifacts import read_h5_verified

    got = read_h5_verified(path, key, "placement")
    if got is None:
        return None
    ds, attrs = got
    out = {"yaw_deg": ds["yaw_deg"].tolist(), "nfcg": ds["nfcg"], "nkfeg": ds["nkfeg"]}
    for k in ("actuator_cells", "sensor_cells", "actuator_rect", "sensor_rect"):
        out[k] = ds[k].tolist()
    out.update(json.loads(attrs["summary"]))
    return out


def _pngs(case, out, out_dir: Path) -> list[Path]:
    from panelflutter_cli.plots.placement import placement_maps

    return placement_maps(case.name, out["yaw_deg"], out["nfcg"], out["nkfeg"], out["actuator_rect"],
                          out["sensor_rect"], case.mesh.nx, case.mesh.ny, case.panel.a, case.panel.b, out_dir)


def _fragment_file(case, out, path: Path) -> None:
    from panelflutter_cli.placement import case_fragment

    path.write_text(case_fragment(case.name, case.placement.lam, out["yaw_deg"], case.placement.n_elements,
                                  out["configurations"]))


@cli.command("place")
@click.option("--out-dir", type=click.Path(file_okay=False), default="flutter-out", callback=nonempty_path,
              show_default=True, help="Directory of the heat-map PNGs and the case fragment.")
@case_options
def place(run: Run, out_dir: Path) -> None:
    """NFCG/NKFEG placement (keys placement.yaw_deg, placement.lambda, placement.n_elements, placement.re_mode).

    Scores within 1e-9 relative (placement.TIE_RTOL) are ties: mirror-image cells go lowest cell
    index first, mirror-image rectangles to the lowest corner (j0, then i0, then narrowest), so the
    rectangles and the grouped configuration are the same on every machine.
    """
    from panelflutter_cli.stages import control as cs
    from panelflutter_cli.stages.modal import load_or_build_modal
    from panelflutter_cli.placement import placement_case

    t0 = time.perf_counter()
    case = run.case
    if not case.patches():
        raise CaseError(f"{run.case_path}: placement needs piezoelectric patches; set piezo.patches: all-cells")
    if case.piezo.patches != "all-cells":
        run.progress("note: placement uses one patch per cell (piezo.patches: all-cells), not the case's patches")
    case = placement_case(case)
    model, _, _ = load_or_build_modal(case, run.cache_dir, run.no_cache)
    key = placement_key(case)
    path = cs.cached_path(run.cache_dir, run.no_cache, "placement", key)
    out = _load(path, key) if path else None
    cached = out is not None
    if out is None:
        out = _compute(model, case)
        if path:
            _save(path, key, out)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CaseError(f"--out-dir {str(out_dir)!r} cannot be created: {exc.strerror or exc}") from None
    pngs = _pngs(case, out, out_dir)
    frag = out_dir / f"{case.name}-placement.yaml"
    _fragment_file(case, out, frag)
    confs = out["configurations"]
    payload = {"artifact": None if path is None else str(path), "cached": cached,
               "lambda": case.placement.lam, "n_elements": case.placement.n_elements,
               "yaw_deg": out["yaw_deg"], "nfcg": out["nfcg"], "nkfeg": out["nkfeg"],
               "actuator_cells": out["actuator_cells"], "sensor_cells": out["sensor_cells"],
               "actuator_rect": out["actuator_rect"], "sensor_rect": out["sensor_rect"],
               "grouped": confs["grouped"], "configurations": confs,
               "png": [str(p) for p in pngs], "fragment": str(frag), "wall_s": time.perf_counter() - t0}
    nx = case.mesh.nx
    lines = [f"placement at lambda = {case.placement.lam:g}, ca = {case.aero.ca:g}, r = {case.control.r:g}, "
             f"{case.placement.n_elements} cells (cell c = i + {nx} j)",
             f"{'yaw':>5}  {'actuator rect (NFCG)':<34} {'sensor rect (NKFEG)':<34}"]

    def span(cells):
        i = [c % nx for c in cells]
        j = [c // nx for c in cells]
        return f"i {min(i)}-{max(i)}, j {min(j)}-{max(j)}"

    for k, yaw in enumerate(out["yaw_deg"]):
        lines.append(f"{yaw:5g}  {span(out['actuator_rect'][k]):<34} {span(out['sensor_rect'][k]):<34}")
    g = confs["grouped"]
    lines.append("grouped: " + ", ".join(f"{p['name']} ({len(p['cells'])} cells, {span(p['cells'])})"
                                         for p in g["patches"]))
    lines.append(f"fragment {frag}; {len(pngs)} PNG in {out_dir}")
    lines.append(f"artifact {payload['artifact']} ({'cache hit' if cached else 'computed'}, {payload['wall_s']:.2f} s)")
    run.emit(payload, "\n".join(lines))
