"""Shared fixtures: hypothesis CI profile, random ModalModel, fake modal builder, case writer, the quick reproduction."""
from __future__ import annotations

from pathlib import Path

import importlib
import json

import numpy as np
import pytest
import yaml
from hypothesis import settings

from panelflutter_cli.rom.model import ModalModel

# A numba compile exceeds hypothesis' default 200 ms deadline.
settings.register_profile("ci", deadline=None, derandomize=True, max_examples=50)
settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"

#: Test modules that share the session's quick reproduction (:func:`quick_reproduction`): with
#: ``pytest -n 2 --dist loadgroup`` (``make test``) one worker runs them all, so it is computed once.
REPRODUCTION_MODULES = frozenset({"test_reproduce.py", "test_regression.py"})


def pytest_configure(config):
    """With pytest-xdist (``-n``), compile the numba kernels in the controller before the workers start
    (``flutter cache warm``; a few seconds when they are cached): two workers compiling the same kernel
    at once would each spend the minute, and concurrent first compiles have crashed numba."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        from panelflutter_cli.stages.warm import warm

        warm()


def pytest_collection_modifyitems(config, items):
    """Each module is one ``xdist_group`` (its module-scoped fixtures are built once, on one worker);
    the modules of :data:`REPRODUCTION_MODULES` share one."""
    for item in items:
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group("reproduction" if name in REPRODUCTION_MODULES else name))


def random_modal_model(n: int = 3, n_patch: int = 2, n_nodes: int = 7, seed: int = 0) -> ModalModel:
    """A ModalModel filled with random (physically meaningless) arrays of the right shapes."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    Kqq = rng.standard_normal((n, n, n, n))
    Kqq = sum(Kqq.transpose(0, *p) for p in [(1, 2, 3), (1, 3, 2), (2, 1, 3), (2, 3, 1), (3, 1, 2), (3, 2, 1)]) / 6
    omega = np.sort(rng.uniform(100.0, 7000.0, n))
    return ModalModel(
        M=np.eye(n) + 0.01 * (A @ A.T), K=np.diag(omega**2), Cs=np.diag(0.02 * omega),
        G=rng.standard_normal((n, n)), Ax=rng.standard_normal((n, n)), Ay=rng.standard_normal((n, n)),
        Kq=rng.standard_normal((n, n, n)), Kqq=Kqq,
        Bv=rng.standard_normal((n, n_patch)), Cq=rng.standard_normal((n_patch, n)),
        omega=omega, mn=rng.integers(0, 5, (n, 2)),
        nodes=rng.uniform(0, 0.3, (n_nodes, 2)), w_modes=rng.uniform(-1, 1, (n_nodes, n)),
        a=0.305, b=0.305, h=1.27e-3, D110=13.72, rho_h=3.429,
        patch_names=tuple(f"p{i}" for i in range(n_patch)),
    )


@pytest.fixture
def fake_builder(monkeypatch):
    """Replace the default modal builder (``panelflutter_cli.stages.modal.build_modal``) by a fake;
    returns the list of cases it was called with."""
    from panelflutter_cli.stages import modal

    calls = []

    def build_modal_model(case):
        calls.append(case)
        return random_modal_model(n=min(case.modes.count, 4), n_patch=len(case.patches())), {"fake": True}

    monkeypatch.setattr(modal, "build_modal", build_modal_model)
    return calls


@pytest.fixture
def write_case(tmp_path):
    """Write a case mapping (or raw YAML text) to a file; returns its path."""

    def write(data, name: str = "case.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
        return path

    return write


@pytest.fixture
def minimal_case() -> dict:
    """Smallest valid case mapping: SS aluminium square plate."""
    return {
        "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
                  "layers": [{"material": "aluminum", "thickness": 1.27e-3}]},
        "mesh": {"nx": 4, "ny": 4},
        "modes": {"count": 3},
    }


TINY_CASE = {
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "pzt5a", "thickness": 2.54e-4}, {"material": "aluminum", "thickness": 1.27e-3},
                         {"material": "pzt5a", "thickness": 2.54e-4}]},
    "mesh": {"nx": 4, "ny": 4}, "modes": {"count": 2, "mn_max": [2, 1]},   # 4x4 resolves m <= 2 (fe/modes.py)
    "aero": {"yaw_deg": 0.0, "lambda": 500.0, "ca": 0.01}, "damping": {"modal_zeta": 0.01},
    "piezo": {"patches": [{"name": "le", "cells": [0, 4, 8, 12]}, {"name": "te", "cells": [3, 7, 11, 15]}]},
    "lco": {"method": "lum-ntf", "amplitudes": [0.2, 0.4]},
    "control": {"controller": "lqr", "r": 1.0}, "simulation": {"duration": 0.05, "control_on": 0.01},
}
"""A tiny piezo case (4 x 4 mesh, 2 modes, two patches) shared by the CLI fault and determinism tests."""


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """``run_all.main(["--all", "--quick", "--slots=1", "--out-dir=..."])`` (``make reproduce-quick``, one study
    at a time) once per session in a
    private cache: (exit status, out dir, summary). ``tests/test_reproduce.py`` checks its figures and JSON,
    ``tests/test_regression.py`` its numbers against the records. A reproduction writes only into its output
    folder: the committed pages of its numbers (README, docs), summary and timing records are unchanged after it."""
    tmp = tmp_path_factory.mktemp("reproduce")
    run_all = importlib.import_module("studies.run_all")
    pages = list(importlib.import_module("studies.readme_tables").PAGES)
    committed = [*pages, run_all.SUMMARY_FULL, run_all.TIMINGS]
    before = [p.read_bytes() if p.exists() else None for p in committed]
    mp = pytest.MonkeyPatch()
    mp.setenv("FLUTTER_CACHE_DIR", str(tmp / "cache"))
    try:
        # one study at a time in this worker (--slots=1): the suite's other pytest-xdist worker keeps the
        # second core busy, and two studies side by side beside it made the session's longest setup 313 s
        # instead of about 257 s (the scheduler's child processes are tested on stubs in test_reproduce)
        rc = run_all.main(["--all", "--quick", "--slots=1", f"--out-dir={tmp / 'out'}"])
    finally:
        mp.undo()
    after = [p.read_bytes() if p.exists() else None for p in committed]
    assert after == before, "a reproduction wrote outside its output folder"
    return rc, tmp / "out", json.loads((tmp / "out" / "summary.json").read_text())
