"""studies/common.memo: a study result no stage keeps is computed once per input and read back."""
from __future__ import annotations

import numpy as np

from studies import common


def test_memo_computes_once_per_input_and_reads_back_exactly(tmp_path, monkeypatch):
    monkeypatch.setenv("FLUTTER_CACHE_DIR", str(tmp_path))
    calls = []

    def compute(x):
        calls.append(x)
        return {"x": x, "a": np.arange(3.0) * x, "nan": float("nan"), "t": (1, 2)}

    first = common.memo("t.point", {"x": 2.0}, lambda: compute(2.0))
    again = common.memo("t.point", {"x": 2.0}, lambda: compute(2.0))
    assert calls == [2.0]
    np.testing.assert_array_equal(again["a"], first["a"])
    assert np.isnan(again["nan"]) and again["t"] == (1, 2)        # NaN and tuples survive
    common.memo("t.point", {"x": 3.0}, lambda: compute(3.0))       # another input: computed
    assert calls == [2.0, 3.0]
    monkeypatch.setenv("FLUTTER_NO_MEMO", "1")                     # forced: computed, not read
    common.memo("t.point", {"x": 2.0}, lambda: compute(2.0))
    assert calls == [2.0, 3.0, 2.0]
    assert len(list((tmp_path / "studies").glob("t.point-*.pkl"))) == 2
    assert not list((tmp_path / "studies").glob(".*.tmp"))        # written atomically


def test_memo_key_follows_the_code(monkeypatch):
    """The key changes with the package's source fingerprint (a code change computes afresh)."""
    from panelflutter_cli.store import cache

    fn = lambda: 1  # noqa: E731
    k1 = common._memo_key("t", {"x": 1}, fn)
    monkeypatch.setattr(cache, "source_fingerprint", lambda: "another")
    assert common._memo_key("t", {"x": 1}, fn) != k1
