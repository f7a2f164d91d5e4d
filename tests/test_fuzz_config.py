"""Fuzzed case files: every input ends in a valid Case or a CaseError (CLI exit 2), never anything else.

Generated inputs: random YAML documents (unicode keys and values, NaN/inf, huge and negative
numbers, deep trees), mutations of a valid case (wrong types, deleted keys, unknown keys),
byte-level damage of the shipped case files, random ``--set`` overrides, and a fixed list of
hostile files (10 MB, binary, alias bombs, recursive aliases, 5000-deep nesting, duplicate keys).
Each test counts the inputs it tried, prints the count (``pytest -s``) and records it as the
``fuzz_inputs`` property (``--junitxml``); the counts are asserted, so a silently skipped
strategy fails the test.
"""
from __future__ import annotations

import copy
import math
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIGS
from panelflutter_cli.cli.main import cli
from panelflutter_cli.case import Case, load_case
from panelflutter_cli.case.yaml_safe import MAX_CASE_BYTES, MAX_YAML_NODES
from panelflutter_cli.errors import CaseError

SECTIONS = ["name", "materials", "panel", "mesh", "modes", "aero", "damping", "piezo", "lco",
            "control", "sensors", "simulation", "placement", "sweep"]
FIELDS = ["a", "b", "boundary", "layers", "material", "thickness", "angle_deg", "nx", "ny", "count",
          "mn_max", "lambda", "yaw_deg", "ca", "modal_zeta", "patches", "cells", "v_max", "kind", "E", "nu",
          "rho", "method", "amplitudes", "t_end", "controller", "points", "duration", "control_on"]
WORDS = ["all-cells", "none", "simply-supported", "clamped", "aluminum", "pzt5a", "lqr", "lqg", "lqr-ekf",
         "lum-ntf", "time", "both", "charge", "displacement", "1e4", "1.0e4", "nan", ".inf", "-.inf", "~",
         "yes", "no", "", " ", "\u00e9\u00e8", "\u2603", "\U0001f600", "\x00", "a\nb", "12:30:00", "2001-01-01"]

scalars = st.one_of(
    st.none(), st.booleans(),
    st.integers(-10**30, 10**30), st.integers(-3, 300),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3),
    st.sampled_from([1e308, -1e308, 5e-324, 0.0, -0.0, 1e-12, 2**63, -(2**63)]),
    st.text(max_size=12), st.sampled_from(WORDS),
)
keys = st.one_of(st.sampled_from(SECTIONS + FIELDS), st.text(max_size=8))
trees = st.recursive(scalars, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                     st.dictionaries(keys, kids, max_size=4)), max_leaves=8)

BASE = {
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "pzt5a", "thickness": 2.54e-4}, {"material": "aluminum", "thickness": 1.27e-3},
                         {"material": "pzt5a", "thickness": 2.54e-4}]},
    "mesh": {"nx": 4, "ny": 4}, "modes": {"count": 3, "mn_max": [2, 2]},
    "aero": {"yaw_deg": 0.0, "lambda": 300.0, "ca": 0.01}, "damping": {"modal_zeta": 0.01},
    "piezo": {"patches": [{"name": "le", "cells": [0, 4]}, {"name": "te", "cells": [3, 7]}]},
    "lco": {"method": "lum-ntf", "amplitudes": [0.2, 0.4]},
    "control": {"controller": "lqr", "r": 1.0}, "simulation": {"duration": 0.3, "control_on": 0.02},
}


def _paths(node, prefix=()):
    """Every path (tuple of keys / indices) of a nested dict/list."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


ALL_PATHS = _paths(BASE)


@st.composite
def mutated_cases(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(ALL_PATHS))
        parent = data
        try:
            for p in path[:-1]:
                parent = parent[p]
            op = draw(st.sampled_from(["perturb", "perturb", "set", "delete", "unknown"]))
            if op == "perturb":  # plausible-looking values: keeps a share of the cases valid
                old = parent[path[-1]]
                parent[path[-1]] = (draw(st.sampled_from([1, 2, 3, 0.5, 10, 0, -1])) * old
                                    if isinstance(old, (int, float)) and not isinstance(old, bool)
                                    else draw(st.sampled_from(WORDS)))
            elif op == "set":
                parent[path[-1]] = draw(trees)
            elif op == "delete" and isinstance(parent, dict):
                parent.pop(path[-1], None)
            elif isinstance(parent, dict):
                parent[draw(keys)] = draw(trees)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation removed or replaced this path
    return data


SHIPPED = [p.read_bytes() for p in sorted(CONFIGS.glob("*.yaml"))]


@st.composite
def damaged_texts(draw):
    raw = bytearray(draw(st.sampled_from(SHIPPED)))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(raw)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "dupline"]))
        if op == "insert":
            raw[i:i] = draw(st.one_of(st.binary(max_size=8), st.sampled_from(
                [b":", b"- ", b"[", b"{", b"&a ", b"*a", b"\t", b"\n  ", b"!!python/object:os.system", b"\xff"])))
        elif op == "delete":
            del raw[i:i + draw(st.integers(1, 40))]
        elif op == "replace" and i < len(raw):
            raw[i] = draw(st.integers(0, 255))
        else:
            lines = bytes(raw).split(b"\n")
            j = draw(st.integers(0, len(lines) - 1))
            lines.insert(j, lines[j])
            raw = bytearray(b"\n".join(lines))
    return bytes(raw)


def _check(path: Path, counter: dict) -> str:
    """load_case must return a Case or raise a CaseError naming the file; returns 'valid' or 'error'."""
    counter["n"] += 1
    try:
        case = load_case(path)
    except CaseError as exc:
        assert str(path) in str(exc), str(exc)
        counter["error"] += 1
        return "error"
    assert isinstance(case, Case)
    assert all(math.isfinite(v) for v in (case.panel.a, case.panel.b, case.aero.lam, case.aero.ca))
    counter["valid"] += 1
    return "valid"


@pytest.fixture
def counter(request, record_property):
    c = {"n": 0, "valid": 0, "error": 0}
    yield c
    record_property("fuzz_inputs", c["n"])
    print(f"\n{request.node.name}: {c['n']} inputs, {c['valid']} valid cases, {c['error']} CaseError, "
          f"0 other exceptions")


FUZZ = settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                         HealthCheck.too_slow])


def test_random_documents(tmp_path, counter):
    @FUZZ
    @given(doc=st.one_of(st.dictionaries(keys, trees, max_size=6), trees))
    def run(doc):
        p = tmp_path / "random.yaml"
        p.write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
        assert _check(p, counter) == "error" or isinstance(doc, dict)

    run()
    assert counter["n"] == 150 and counter["valid"] + counter["error"] == 150


def test_mutated_valid_case(tmp_path, counter):
    p0 = tmp_path / "base.yaml"
    p0.write_text(yaml.safe_dump(BASE))
    assert _check(p0, counter) == "valid"

    @FUZZ
    @given(data=mutated_cases())
    def run(data):
        p = tmp_path / "mutated.yaml"
        p.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
        _check(p, counter)

    run()
    assert counter["n"] == 151
    assert counter["valid"] >= 10 and counter["error"] >= 50  # both outcomes are exercised


def test_damaged_shipped_files(tmp_path, counter):
    @FUZZ
    @given(raw=damaged_texts())
    def run(raw):
        p = tmp_path / "damaged.yaml"
        p.write_bytes(raw)
        _check(p, counter)

    run()
    assert counter["n"] == 150 and counter["error"] >= 30


def _nested(depth: int) -> str:
    return "panel: " + "[" * depth + "]" * depth + "\n"


def _laughs(levels: int, width: int = 9) -> str:
    lines = [f"l0: &l0 [{', '.join(['lol'] * width)}]"]
    for k in range(1, levels + 1):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


VALID_TEXT = yaml.safe_dump(BASE)
HOSTILE = {
    "empty": b"",
    "only_comment": b"# nothing here\n",
    "bom": b"\xef\xbb\xbf" + VALID_TEXT.encode(),
    "binary": bytes(range(256)) * 4,
    "utf16": VALID_TEXT.encode("utf-16"),
    "nul": b"panel: \x00\n",
    "not_a_mapping": b"- 1\n- 2\n",
    "scalar": b"42\n",
    "duplicate_section": (VALID_TEXT + "mesh: {nx: 5, ny: 5}\n").encode(),
    "duplicate_key": b"mesh: {nx: 4, nx: 5}\n",
    "nested_50": _nested(50).encode(),
    "nested_100": _nested(100).encode(),
    "nested_5000": _nested(5000).encode(),
    "mapping_nested_2000": ("a:\n" + "".join(" " * (i + 1) + "a:\n" for i in range(2000))).encode(),
    "laughs_9": _laughs(9).encode(),  # 9**10 ~ 3.5e9 leaves once expanded
    "laughs_5": _laughs(5).encode(),  # 9**6 = 531441 leaves: above MAX_YAML_NODES too
    "recursive_alias": b"panel: &p {a: 1, self: *p}\n",
    "recursive_list": b"x: &x [*x]\n",
    "undefined_alias": b"panel: *nope\n",
    "int_5000_digits": ("mesh: {nx: " + "9" * 5000 + "}\n").encode(),
    "float_overflow": (VALID_TEXT + "damping: {modal_zeta: 1e999}\n").replace("damping:\n  modal_zeta: 0.01\n", "").encode(),
    "mesh_huge": VALID_TEXT.replace("nx: 4", "nx: 1000000000").encode(),
    "mesh_inf": VALID_TEXT.replace("nx: 4", "nx: .inf").encode(),
    "nan_everywhere": VALID_TEXT.replace("0.305", ".nan").encode(),
    "python_tag": b"panel: !!python/object/apply:os.system ['echo pwned']\n",
    "date_key": (VALID_TEXT + "2001-01-01: x\n").encode(),
    "unicode_key": (VALID_TEXT + "\u00e9\u2603\U0001f600: 1\n").encode(),
    "tabs": b"panel:\n\ta: 1\n",
    "ten_megabytes": (VALID_TEXT + "# " + "x" * (10 * 2**20) + "\n").encode(),
    "just_under_cap": (VALID_TEXT + ("# padding\n" * ((MAX_CASE_BYTES - len(VALID_TEXT) - 100) // 10))).encode(),
}
EXPECT_VALID = {"empty": False, "only_comment": False, "bom": True, "just_under_cap": True}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_files(tmp_path, name, counter):
    p = tmp_path / f"{name}.yaml"
    p.write_bytes(HOSTILE[name])
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        outcome = _check(p, counter)
    finally:
        wall = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert outcome == ("valid" if EXPECT_VALID.get(name) else "error")
    assert wall < 10.0 and peak < 200 * 2**20, (wall, peak)  # no hang, no memory blow-up


@pytest.mark.parametrize("name, message", [
    ("ten_megabytes", "case file too large"),
    ("laughs_9", f"more than {MAX_YAML_NODES} nodes"),
    ("laughs_5", f"more than {MAX_YAML_NODES} nodes"),
    ("recursive_alias", "recursive structure"),
    ("nested_5000", "nesting too deep"),
    ("nested_100", "nesting too deep (101 levels; limit 64)"),
    ("duplicate_section", "duplicate key 'mesh'"),
    ("duplicate_key", "duplicate key 'nx'"),
    ("binary", "not a UTF-8 text file"),
    ("int_5000_digits", "Exceeds the limit"),
    ("mesh_huge", "mesh.nx: Input should be less than or equal to 200"),
    ("nan_everywhere", "panel.a: Input should be a finite number"),
    ("python_tag", "could not determine a constructor"),
])
def test_hostile_messages_say_why(tmp_path, name, message):
    p = tmp_path / f"{name}.yaml"
    p.write_bytes(HOSTILE[name])
    with pytest.raises(CaseError) as err:
        load_case(p)
    assert message in str(err.value) and str(p) in str(err.value)


override_items = st.one_of(
    st.text(max_size=30),
    st.builds(lambda k, v: f"{k}={v}",
              st.sampled_from([".".join(map(str, p)) for p in ALL_PATHS] + ["x", "mesh.", ".a", "a..b", "panel.layers.9.a"]),
              st.one_of(st.text(max_size=15), st.sampled_from(["[", "{a: 1", "&a [*a]", "!!binary AAAA", "1e999",
                                                                "9" * 5000, "[[[[[]]]]]", "~", ".nan"]))),
)


def test_cli_exit_0_or_2_never_a_traceback(tmp_path, fake_builder, counter):
    """Mutated files and random --set items through ``flutter build-modal``: exit 0 or 2, one clean message."""
    runner = CliRunner()
    codes = {0: 0, 2: 0}

    @settings(max_examples=120, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(data=mutated_cases(), sets=st.lists(override_items, max_size=2))
    def run(data, sets):
        counter["n"] += 1
        p = tmp_path / "cli.yaml"
        p.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
        args = ["build-modal", str(p), "--no-cache"]
        for s in sets:
            args += ["--set", s]
        r = runner.invoke(cli, args)
        assert r.exit_code in (0, 2), (r.exit_code, r.output)
        assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
        assert "Traceback" not in r.output and "internal error" not in r.output
        if r.exit_code == 2:
            assert r.output.startswith("error: ") and (str(p) in r.output or "--set" in r.output), r.output
        codes[r.exit_code] += 1

    run()
    counter["valid"], counter["error"] = codes[0], codes[2]
    assert counter["n"] == 120 and codes[0] >= 5 and codes[2] >= 30
