"""Cache faults on real artifacts: each damaged file is detected (a warning naming it), rebuilt, and
the rebuilt artifact equals a clean build, dataset for dataset and byte for byte.

Tiny case: 6x4 MIN3 mesh, 3 modes (1,1)..(3,1), LCO by harmonic balance at W/h = 0.2, 0.4.
Faults: truncation, flipped bytes (in a dataset, in an attribute, and at 24 spread offsets),
wrong schema version, foreign key, foreign kind, a non-HDF5 or empty file, a directory at the
artifact path, leftover temporary files; unusable, missing and read-only cache directories;
``--no-cache``; two processes building the same artifact at once; a writer killed by SIGKILL.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from panelflutter_cli.store import cache as cache
from panelflutter_cli.store.artifacts import STALE_TMP_S, WRITE_DELAY_ENV, read_h5_verified, write_h5_atomic
from panelflutter_cli.cli.main import cli
from panelflutter_cli.case import load_case
from panelflutter_cli.stages.lco import LCO
from panelflutter_cli.stages.modal import modal_key

TINY = {
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "aluminum", "thickness": 1.27e-3}]},
    "mesh": {"nx": 6, "ny": 4}, "modes": {"count": 3, "mn_max": [3, 1]},   # (3,1) needs nx >= 6 (fe/modes.py)
    "aero": {"yaw_deg": 0.0, "lambda": 0.0, "ca": 0.01}, "damping": {"modal_zeta": 0.01},
    "lco": {"method": "lum-ntf", "amplitudes": [0.2, 0.4]},
}
FLUTTER = [str(Path(sys.executable).with_name("flutter"))]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def contents(path: Path) -> tuple[dict, dict]:
    """All datasets and attributes of an HDF5 file."""
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in f}, {k: f.attrs[k] for k in f.attrs}


def assert_same_artifact(path: Path, ref: Path, same_bytes: bool = True) -> None:
    (d1, a1), (d2, a2) = contents(path), contents(ref)
    assert sorted(d1) == sorted(d2) and a1 == a2
    for k in d1:
        np.testing.assert_array_equal(d1[k], d2[k], err_msg=k)
    if same_bytes:
        assert path.read_bytes() == ref.read_bytes()


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean cache built once: case file, cache dir, artifact paths by kind."""
    root = tmp_path_factory.mktemp("clean")
    case_path = root / "tiny.yaml"
    case_path.write_text(yaml.safe_dump(TINY))
    r = run("lco", case_path, "--cache-dir", root / "cache", "--json")
    assert r.exit_code == 0, r.output
    case = load_case(case_path)
    paths = {"modal": cache.artifact_path(root / "cache", "modal", modal_key(case)),
             "lco": cache.artifact_path(root / "cache", "lco", LCO.key(case))}
    assert sorted(p.name for p in (root / "cache").iterdir()) == sorted(p.name for p in paths.values())
    return {"case": case_path, "dir": root / "cache", "paths": paths, "json": json.loads(r.stdout)}


@pytest.fixture
def work(clean, tmp_path):
    """A copy of the clean cache to damage; returns (cache dir, artifact paths by kind)."""
    d = tmp_path / "cache"
    shutil.copytree(clean["dir"], d)
    return d, {k: d / p.name for k, p in clean["paths"].items()}


def _flip(path: Path, offset: int, n: int = 4) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        b = fh.read(n)
        fh.seek(offset)
        fh.write(bytes(x ^ 0xFF for x in b))


def truncate(path, other):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def flip_dataset(path, other):
    with h5py.File(path, "r") as f:
        name = sorted(f)[0]
        off, size = f[name].id.get_offset(), f[name].id.get_storage_size()
    _flip(path, off + size // 2)


def flip_attribute(path, other):
    """Damage the JSON attribute text (meta / summary) in place: not covered by a datasets-only checksum."""
    raw = path.read_bytes()
    i = raw.find(b'"case"') if b'"case"' in raw else raw.find(b'"lambda_cr"')
    assert i > 0
    _flip(path, i + 2, 1)


def wrong_schema(path, other):
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = cache.SCHEMA_VERSION - 1


def foreign_key(path, other):
    with h5py.File(path, "r+") as f:
        f.attrs["key"] = "0" * 64


def foreign_kind(path, other):
    shutil.copyfile(other, path)  # the other stage's (valid) artifact under this name


def not_hdf5(path, other):
    path.write_text("this is not an HDF5 file\n")


def empty(path, other):
    path.write_bytes(b"")


FAULTS = [(truncate, "unreadable"), (flip_dataset, "checksum mismatch"), (flip_attribute, "checksum mismatch"),
          (wrong_schema, "schema_version is 1, expected 2"), (foreign_key, "key is '000"),
          (foreign_kind, "kind is"), (not_hdf5, "unreadable"), (empty, "unreadable")]


@pytest.mark.parametrize("kind", ["modal", "lco"])
@pytest.mark.parametrize("damage, why", FAULTS, ids=[f.__name__ for f, _ in FAULTS])
def test_damaged_artifact_is_reported_and_rebuilt_equal_to_clean(clean, work, kind, damage, why):
    d, paths = work
    other = paths["lco" if kind == "modal" else "modal"]
    damage(paths[kind], other)
    r = run("lco", clean["case"], "--cache-dir", d, "--json")
    assert r.exit_code == 0, r.output
    assert f"warning: artifact {paths[kind]} ignored: {why}" in r.stderr and "rebuilding it" in r.stderr
    assert "Traceback" not in r.output
    assert r.stderr.count("warning: artifact") == 1  # the other artifact was trusted as it is
    out = json.loads(r.stdout)
    assert out["cached"] is (kind == "modal")  # damaged LCO -> recomputed; damaged modal only
    assert out["lambda_cr"] == clean["json"]["lambda_cr"] and out["curve"] == clean["json"]["curve"]
    for k in ("modal", "lco"):
        assert_same_artifact(paths[k], clean["paths"][k])
    assert sorted(os.listdir(d)) == sorted(p.name for p in paths.values())  # no temp files left


@pytest.mark.parametrize("kind", ["modal", "lco"])
def test_no_byte_flip_anywhere_is_trusted_wrongly(clean, tmp_path, kind):
    """Flip 4 bytes at 24 offsets spread over the file: each copy is rejected, or reads back identical."""
    ref = clean["paths"][kind]
    key = modal_key(load_case(clean["case"])) if kind == "modal" else LCO.key(load_case(clean["case"]))
    want = read_h5_verified(ref, key, kind)
    size = ref.stat().st_size
    outcomes = {"rejected": 0, "identical": 0}
    for j in range(24):
        p = tmp_path / f"{j}.h5"
        shutil.copyfile(ref, p)
        _flip(p, j * (size - 4) // 23)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a rejected copy warns; whether it was rejected is checked below
            got = read_h5_verified(p, key, kind)
        if got is None:
            outcomes["rejected"] += 1
            continue
        outcomes["identical"] += 1  # the flip hit unused space: what is read is exactly the clean data
        assert got[1] == want[1] and sorted(got[0]) == sorted(want[0])
        for k in got[0]:
            np.testing.assert_array_equal(got[0][k], want[0][k])
    print(f"\n{kind}: 24 flipped copies: {outcomes}")
    assert outcomes["rejected"] >= 5  # observed: modal 13+, lco 7 (its 10 kB file is mostly unused space)


def test_directory_at_artifact_path_is_a_clear_error(clean, work):
    d, paths = work
    paths["lco"].unlink()
    paths["lco"].mkdir()
    r = run("lco", clean["case"], "--cache-dir", d)
    assert r.exit_code == 2, r.output
    assert f"warning: artifact {paths['lco']} ignored: unreadable" in r.stderr
    assert f"error: cannot write artifact {paths['lco']}" in r.stderr and "Traceback" not in r.output


def test_leftover_temp_files_are_never_read_and_stale_ones_removed(clean, work):
    d, paths = work
    paths["modal"].unlink()
    young = d / f".{paths['modal'].name}.young.tmp"
    stale = d / f".{paths['modal'].name}.stale.tmp"
    shutil.copyfile(clean["paths"]["lco"], young)  # a valid HDF5 file, but a temp: must not be read
    stale.write_bytes(b"\x89HDF\r\n half-written")
    old = time.time() - STALE_TMP_S - 60
    os.utime(stale, (old, old))
    r = run("build-modal", clean["case"], "--cache-dir", d, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["cached"] is False
    assert f"warning: removed stale temporary file {stale}" in r.stderr
    assert not stale.exists() and young.exists()  # a young one may belong to a concurrent writer
    assert_same_artifact(paths["modal"], clean["paths"]["modal"])


def test_no_cache_reads_and_writes_nothing(clean, work):
    d, paths = work
    not_hdf5(paths["modal"], None)
    before = {p: p.read_bytes() for p in paths.values()}
    r = run("lco", clean["case"], "--cache-dir", d, "--no-cache", "--json")
    assert r.exit_code == 0 and "warning" not in r.stderr, r.output
    out = json.loads(r.stdout)
    assert out["artifact"] is None and out["cached"] is False and out["curve"] == clean["json"]["curve"]
    assert {p: p.read_bytes() for p in paths.values()} == before  # the damaged file was not even looked at


def test_missing_cache_dir_is_created(clean, tmp_path):
    d = tmp_path / "new" / "deeper" / "cache"
    r = run("build-modal", clean["case"], "--cache-dir", d)
    assert r.exit_code == 0, r.output
    assert_same_artifact(d / clean["paths"]["modal"].name, clean["paths"]["modal"])


@pytest.mark.parametrize("command", ["build-modal", "lco", "simulate"])
def test_cache_dir_below_a_file_exits_2(clean, tmp_path, command):
    (tmp_path / "plain").write_text("")
    bad = tmp_path / "plain" / "cache"
    r = run(command, clean["case"], "--cache-dir", bad)
    assert r.exit_code == 2 and f"cache directory '{bad}' cannot be created or written" in r.stderr, r.output


def test_existing_unwritable_cache_dir_exits_2_even_as_root(clean):
    """sysfs refuses new files even to root: an existing directory that cannot be written."""
    import tempfile
    try:
        os.close(tempfile.mkstemp(dir="/sys")[0])
        pytest.skip("/sys is writable here: no unwritable directory available to root")
    except OSError:
        pass
    r = run("build-modal", clean["case"], "--cache-dir", "/sys")
    assert r.exit_code == 2 and "cache directory '/sys' cannot be created or written" in r.stderr, r.output


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores chmod 555; covered by the /sys test above")
def test_chmod_555_cache_dir_exits_2(clean, tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        r = run("build-modal", clean["case"], "--cache-dir", d)
    finally:
        d.chmod(0o755)
    assert r.exit_code == 2 and "cannot be created or written" in r.stderr


def _env(**extra):
    env = dict(os.environ)
    env.pop(WRITE_DELAY_ENV, None)
    env.update(extra)
    return env


def test_two_processes_building_the_same_artifact(clean, tmp_path):
    """Both writers sleep 1 s inside write_h5_atomic, so their writes overlap; both succeed, one file stays."""
    d = tmp_path / "shared"
    cmd = FLUTTER + ["build-modal", str(clean["case"]), "--cache-dir", str(d), "--json"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(**{WRITE_DELAY_ENV: "1"}))
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert [json.loads(o)["artifact"] for o, _ in outs] == [str(d / clean["paths"]["modal"].name)] * 2
    assert os.listdir(d) == [clean["paths"]["modal"].name]  # one file, no temp files
    # same datasets and attributes; not the same bytes: the delay hook's mid-write flush moves HDF5 blocks
    assert_same_artifact(d / clean["paths"]["modal"].name, clean["paths"]["modal"], same_bytes=False)


def _kill_mid_write(cmd, d: Path, env) -> list[Path]:
    """Start ``cmd``, wait until its temp file holds data, SIGKILL it; returns the temp files left."""
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            tmps = [t for t in d.glob(".*.tmp") if t.stat().st_size > 0]
            if tmps:
                break
            assert p.poll() is None, "writer ended before it was killed"
            time.sleep(0.05)
        else:
            pytest.fail("no temp file appeared")
        time.sleep(0.2)  # inside the sleep of the hook: datasets flushed, attributes (key, checksum) not yet
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait(timeout=30)
    assert p.returncode == -signal.SIGKILL
    return sorted(d.glob(".*.tmp"))


def test_sigkill_mid_write_leaves_nothing_trusted(clean, tmp_path):
    d = tmp_path / "cache"
    d.mkdir()
    final = d / clean["paths"]["modal"].name
    cmd = FLUTTER + ["build-modal", str(clean["case"]), "--cache-dir", str(d)]
    left = _kill_mid_write(cmd, d, _env(**{WRITE_DELAY_ENV: "60"}))
    assert not final.exists() and len(left) == 1 and left[0].name.startswith(f".{final.name}.")
    # the next run does not trust the half-written temp file: it builds and stores a clean artifact
    r = run("build-modal", clean["case"], "--cache-dir", d, "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["cached"] is False, r.output
    assert_same_artifact(final, clean["paths"]["modal"])
    # once stale, the leftover is removed by the next write in that directory
    old = time.time() - STALE_TMP_S - 60
    os.utime(left[0], (old, old))
    final.unlink()
    r = run("build-modal", clean["case"], "--cache-dir", d)
    assert r.exit_code == 0 and f"removed stale temporary file {left[0]}" in r.stderr
    assert os.listdir(d) == [final.name]


def test_sigkill_while_overwriting_keeps_the_old_valid_file(clean, tmp_path):
    """A large (8 MB) write over an existing valid artifact is killed: the old file is untouched."""
    d = tmp_path / "cache"
    d.mkdir()
    final = d / clean["paths"]["modal"].name
    shutil.copyfile(clean["paths"]["modal"], final)
    code = (f"import numpy as np; from panelflutter_cli.store.artifacts import write_h5_atomic; "
            f"write_h5_atomic({str(final)!r}, {{'junk': np.ones(10**6)}}, {{}}, key='k', kind='modal')")
    left = _kill_mid_write([sys.executable, "-c", code], d, _env(**{WRITE_DELAY_ENV: "60"}))
    assert len(left) == 1 and left[0].stat().st_size >= 8 * 10**6
    assert_same_artifact(final, clean["paths"]["modal"])
    r = run("build-modal", clean["case"], "--cache-dir", d, "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["cached"] is True and "warning" not in r.stderr
