"""Shared helpers of the benchmarks: alternating repetitions, medians, case loading."""
from __future__ import annotations

import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def alternate(fns: dict, repeats: int = 3) -> dict:
    """Run each callable ``repeats`` times, alternating between them; return {name: (median_s, last_result)}."""
    times = {k: [] for k in fns}
    last = {}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.perf_counter()
            last[k] = f()
            times[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(v), last[k]) for k, v in times.items()}


def load_model(case_name: str, overrides=()):
    """Modal model of a shipped case, built in-process (cached artifacts are not used)."""
    from panelflutter_cli.case import load_case
    from panelflutter_cli.rom.build import build_modal_model
    case = load_case(CONFIGS / case_name, list(overrides))
    return case, build_modal_model(case)[0]
