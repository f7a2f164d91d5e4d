"""Determinism: the same case gives bitwise-identical artifacts in separate processes.

Artifacts may carry nothing volatile: no wall-clock timings (they go to the log), no HDF5
object timestamps (``track_times=False``). Tiny case: 4x4 mesh, 3 modes, LCO at W/h 0.2, 0.4.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from panelflutter_cli.store.artifacts import load_meta, write_h5_atomic

from conftest import TINY_CASE  # noqa: E402

TINY = dict(TINY_CASE, lco={"method": "both", "amplitudes": [0.2, 0.4], "t_end": 2.0})
FLUTTER = str(Path(sys.executable).with_name("flutter"))


def _two_runs(tmp_path, *args) -> tuple[Path, Path]:
    """Run ``flutter <args> CASE --cache-dir run<i>`` in two processes at once; returns the cache dirs."""
    case = tmp_path / "tiny.yaml"
    case.write_text(yaml.safe_dump(TINY))
    dirs = [tmp_path / "run1", tmp_path / "run2"]
    procs = [subprocess.Popen([FLUTTER, *args, str(case), "--cache-dir", str(d)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE) for d in dirs]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    return dirs[0], dirs[1]


def _volatile_attrs(path: Path) -> list[str]:
    """Attribute or JSON keys that look like timings."""
    found = []
    with h5py.File(path, "r") as f:
        for name, v in f.attrs.items():
            keys = [name]
            if isinstance(v, str) and v.startswith("{"):
                keys += _all_keys(json.loads(v))
            found += [k for k in keys if "wall" in k or k.startswith("t_") and k.endswith("_s")]
    return found


def _all_keys(obj) -> list[str]:
    if isinstance(obj, dict):
        return list(obj) + [k for v in obj.values() for k in _all_keys(v)]
    if isinstance(obj, list):
        return [k for v in obj for k in _all_keys(v)]
    return []


def test_modal_and_lco_artifacts_are_bitwise_identical_across_processes(tmp_path):
    d1, d2 = _two_runs(tmp_path, "lco")
    names = sorted(p.name for p in d1.iterdir())
    assert [n.split("-")[0] for n in names] == ["lco", "modal"] and names == sorted(p.name for p in d2.iterdir())
    for n in names:
        assert (d1 / n).read_bytes() == (d2 / n).read_bytes(), n
        assert _volatile_attrs(d1 / n) == [], n
        with h5py.File(d1 / n, "r") as f:
            assert not any(f[k].id.get_create_plist().get_obj_track_times() for k in f), n
    meta = load_meta(d1 / next(n for n in names if n.startswith("modal")))
    assert set(meta) == {"case", "build_info"} and "n_elements" in meta["build_info"]


def test_write_h5_atomic_is_byte_stable_over_time(tmp_path):
    data = {"x": np.linspace(0, 1, 7), "k": np.arange(4, dtype=np.int64)}
    write_h5_atomic(tmp_path / "a.h5", data, {"summary": "{}"}, key="k", kind="t")
    time.sleep(1.1)  # HDF5 object timestamps have 1 s resolution: a stored time would differ now
    write_h5_atomic(tmp_path / "b.h5", data, {"summary": "{}"}, key="k", kind="t")
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


@pytest.mark.slow  # a closed-loop numba compile can take 10-40 s when its cache is cold
def test_simulation_artifact_bitwise_identical(tmp_path):
    d1, d2 = _two_runs(tmp_path, "simulate")
    (p1,), (p2,) = sorted(d1.glob("simulation-*.h5")), sorted(d2.glob("simulation-*.h5"))
    assert p1.read_bytes() == p2.read_bytes()
