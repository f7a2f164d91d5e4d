"""Shared helpers of the paper studies: case loading, cached modal models, output files."""
from __future__ import annotations

import hashlib
import inspect
import json
import os
import pickle
from pathlib import Path

import numpy as np

from panelflutter_cli.store.atomic import replace_atomically
from panelflutter_cli.store.cache import cache_dir as _resolve_cache_dir
from panelflutter_cli.case import load_case
from panelflutter_cli.plots.common import case_title, save_figure
from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.stages.modal import MODAL

STUDIES = Path(__file__).resolve().parent
REPO = STUDIES.parent
CONFIGS = REPO / "configs"
OUT = STUDIES / "out"


def cache_dir() -> Path:
    """Artifact cache of the studies: ``$FLUTTER_CACHE_DIR`` if set, else ``studies/.cache`` (created)."""
    return _resolve_cache_dir(os.environ.get("FLUTTER_CACHE_DIR") or STUDIES / ".cache")


def out_dir() -> Path:
    """Output directory ``studies/out/`` (created)."""
    OUT.mkdir(parents=True, exist_ok=True)
    return OUT


def case(name: str, overrides=()):
    """Load ``configs/<name>.yaml`` with ``--set``-style overrides, e.g. ``["mesh.nx=6"]``."""
    return load_case(CONFIGS / f"{name}.yaml", list(overrides))


def model_of(case_obj):
    """Cached modal model of a case (built on first use)."""
    return load_or_run(MODAL, case_obj, cache_dir())[0].model


def mesh_overrides(quick: bool, full: int = 12, coarse: int = 6) -> list[str]:
    """``mesh.nx/ny`` overrides: the paper's 12x12 mesh, or 6x6 in quick mode."""
    n = coarse if quick else full
    return [f"mesh.nx={n}", f"mesh.ny={n}"]


def _memo_key(name: str, params, fn) -> str:
    """sha256 of what a memoised result depends on (:func:`memo`)."""
    from panelflutter_cli.store.cache import source_fingerprint
    from panelflutter_cli.versions import package_versions

    h = hashlib.sha256()
    for part in (name, json.dumps(params, sort_keys=True, default=repr), source_fingerprint(),
                 json.dumps(package_versions(), sort_keys=True)):
        h.update(part.encode() + b"\0")
    for f in sorted({Path(inspect.getsourcefile(fn)).resolve(), Path(__file__).resolve(),
                     *CONFIGS.glob("*.yaml")}):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def memo(name: str, params, fn):
    """``fn()``, computed once per input: a study's result that no artifact stage keeps (plain data:
    dicts, lists, numbers, numpy arrays), read back from ``<cache>/studies/<name>-<key>.pkl`` on a
    warm run.

    The key (:func:`_memo_key`) covers ``name``, ``params`` (JSON, sorted keys), the package's source
    fingerprint, the numerical packages' versions, the file that defines ``fn`` (the study), this file
    and every case file of ``configs/``: any change of code, cases or versions computes afresh.
    ``FLUTTER_NO_MEMO=1`` computes without reading (and still writes). The file is written atomically,
    so an interrupted study leaves none half-written.
    """
    path = cache_dir() / "studies" / f"{name}-{_memo_key(name, params, fn)[:24]}.pkl"
    if path.is_file() and not os.environ.get("FLUTTER_NO_MEMO"):
        try:
            return pickle.loads(path.read_bytes())
        except Exception:   # unreadable (another Python, a truncated copy): compute afresh
            pass
    value = fn()
    path.parent.mkdir(parents=True, exist_ok=True)
    with replace_atomically(path, lambda exc: exc) as tmp:
        tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    return value


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if np.iscomplexobj(obj):
            return {"real": _jsonable(obj.real), "imag": _jsonable(obj.imag)}
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return {"real": obj.real, "imag": obj.imag}
    return obj


def save_json(name: str, obj) -> Path:
    """Write ``studies/out/<name>.json`` (numpy arrays as lists, non-finite floats as null)."""
    path = out_dir() / f"{name}.json"
    text = json.dumps(_jsonable(obj), indent=1)
    with replace_atomically(path, lambda exc: exc) as tmp:   # an interrupted study leaves no half-written file
        tmp.write_text(text)
    return path


def save_png(fig, name: str, cases=()) -> Path:
    """Save a matplotlib figure as ``studies/out/<name>.png`` and close it; ``cases`` (the names of the case
    files the figure shows) head its title (:func:`panelflutter_cli.plots.common.case_title`)."""
    if cases:
        title = fig._suptitle.get_text() if fig._suptitle is not None else ""
        fig.suptitle(case_title(tuple(cases), title), y=1.0, va="bottom", fontsize=10)
    path = out_dir() / f"{name}.png"
    with replace_atomically(path, lambda exc: exc) as tmp:
        save_figure(fig, tmp, dpi=120, format="png")
    return path


def print_summary(rows) -> None:
    """Print ``(quantity, ours, paper)`` rows as a small table."""
    print(f"{'quantity':<44} {'ours':>12} {'paper':>12}")
    for q, ours, paper in rows:
        print(f"{q:<44} {_fmt(ours):>12} {_fmt(paper):>12}")


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}" if np.isfinite(v) else "nan"
    return str(v)


def cli_main(main) -> dict:
    """Run ``main(quick=...)`` with a ``--quick`` flag from sys.argv and print its summary."""
    import sys

    quick = "--quick" in sys.argv[1:]
    res = main(quick=quick)
    print_summary(res.get("summary", []))
    return res


# ---------------------------------------------------------------------------- layout searches (studies/layout_*.py)
#: Quick-mode settings of the layout studies: a 6 x 6 mesh, 4 modes, short horizons, a tiny search.
LAYOUT_QUICK = ["mesh.nx=6", "mesh.ny=6", "modes.count=4", "modes.mn_max=null", "simulation.duration=0.1",
                "simulation.lambda_step=0.05",
                "simulation.recheck_duration=0.2", "optimize.population=4", "optimize.generations=1",
                "placement.n_elements=4"]


def campaign() -> bool:
    """Whether the studies with a campaign size run at it: ``--campaign`` on the command line or
    ``FLUTTER_CAMPAIGN=1`` (``make reproduce-campaign``: hours on 2 cores; the layout searches over seven
    yaws and the complete yaw schedule). Otherwise their full mode is the smaller one that
    ``make reproduce-all`` runs within its budget."""
    import sys

    return "--campaign" in sys.argv[1:] or os.environ.get("FLUTTER_CAMPAIGN") == "1"


def full_name(name: str, quick: bool) -> str:
    """File stem of the outputs of a study with a campaign size: ``name``, ``name_quick`` or ``name_campaign``."""
    return name + ("_quick" if quick else "_campaign" if campaign() else "")


def study_jobs(default: int = 2) -> int:
    """Worker processes of a study's sweep: the cores ``run_all.py`` gave its child
    (``FLUTTER_STUDY_CORES``), else ``default`` (the study run on its own)."""
    try:
        return max(1, int(os.environ["FLUTTER_STUDY_CORES"]))
    except (KeyError, ValueError):
        return default


def run_layout_search(case_obj, jobs: int = 2):
    """``flutter optimize`` of a case in the studies' cache: the OptimizationResult and the run's wall time [s]."""
    import time

    from panelflutter_cli.stages.optimize import run_optimization

    t0 = time.perf_counter()
    res = run_optimization(case_obj, cache_dir(), jobs=jobs, progress=print)[0]
    return res, time.perf_counter() - t0


def layout_record(res, quick: bool, wall_s: float) -> dict:
    """What the layout studies save: the result's JSON, the per-yaw verdicts of the verified layouts, the
    machine's load average and the wall time of this call."""
    out = res.to_json()
    out["search_summary"] = out.pop("summary")
    out.update(quick=quick, study_wall_s=wall_s, load_average=list(os.getloadavg()), grid=list(res.grid),
               references={k: int(v) for k, v in res.summary["references"].items()},
               layouts_all=res.layout_rows())
    return out


def bracket_of(res, i: int, j: int) -> list:
    """``[lambda_max, first failure]`` of layout ``i`` at yaw index ``j`` ([nan, nan] for ``i`` = -1: none)."""
    if i < 0:
        return [float("nan")] * 2
    return [float(res.lambda_max[i, j]), float(res.first_failure[i, j])]


def min_bracket_ratio(res, i: int, scale=None) -> list:
    """``[min over yaw of lambda_max, of first failure] / lambda_cr_host(yaw)`` of layout ``i``
    (``scale``: one lambda_cr for every yaw instead, e.g. the host's at yaw 0)."""
    if i < 0:
        return [float("nan")] * 2
    s = res.lambda_cr_host if scale is None else np.full(res.yaw_deg.size, float(scale))
    return [float(np.min(res.lambda_max[i] / s)), float(np.min(res.first_failure[i] / s))]


def save_layout_study(name: str, out: dict, res, quick: bool, case: str | None = None) -> dict:
    """Write a layout study's JSON (``name`` or ``name_quick``) and keep its
    :class:`panelflutter_cli.stages.optimize_result.OptimizationResult` and its case's name (the figure's
    title) for :func:`plot_layout_study`."""
    out["campaign"] = campaign() and not quick
    save_json(full_name(name, quick), out)
    out["_result"], out["_case"] = res, case
    return out


def plot_layout_study(out: dict, name: str) -> None:
    """The optimisation figure of a layout study (front or proxy against verdict, the best layouts)."""
    from panelflutter_cli.plots.optimize import optimization_figure

    res = out["_result"]
    save_png(optimization_figure(res, case=out.get("_case")), full_name(name, out["quick"]))
