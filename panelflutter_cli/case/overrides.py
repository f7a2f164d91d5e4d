"""``--set dotted.key=value`` overrides applied to a case mapping before validation."""
from __future__ import annotations

import json
from typing import Any, Sequence

from panelflutter_cli.case.yaml_safe import parse_yaml
from panelflutter_cli.errors import CaseError


def apply_overrides(data: dict, overrides: Sequence[str], source: str = "--set") -> dict:
    """Apply ``dotted.key=value`` overrides (value parsed by ``yaml.safe_load``) to a copy of data.

    Integer path segments index into lists (``panel.layers.0.thickness=1e-3``); missing
    intermediate mappings are created.
    """
    data = json.loads(json.dumps(data, default=str)) if data else {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        parts = key.strip().split(".")
        if not sep or not key.strip() or any(not p for p in parts):
            raise CaseError(f"{source}: malformed override {item!r}; expected dotted.key=value")
        value = parse_yaml(raw, f"{source}: value of override {item!r}")[0] if raw.strip() else None
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            node = _descend(node, part, parts[i + 1], item, source)
        _assign(node, parts[-1], value, item, source)
    return data


def _descend(node: Any, part: str, nxt: str, item: str, source: str) -> Any:
    if isinstance(node, list):
        idx = _index(node, part, item, source)
        return node[idx]
    if not isinstance(node, dict):
        raise CaseError(f"{source}: override {item!r}: {part!r} is below a scalar value")
    if node.get(part) is None:
        node[part] = {}
    return node[part]


def _assign(node: Any, part: str, value: Any, item: str, source: str) -> None:
    if isinstance(node, list):
        node[_index(node, part, item, source)] = value
    elif isinstance(node, dict):
        node[part] = value
    else:
        raise CaseError(f"{source}: override {item!r}: {part!r} is below a scalar value")


def _index(node: list, part: str, item: str, source: str) -> int:
    try:
        idx = int(part)
        node[idx]
    except (ValueError, IndexError):
        raise CaseError(
            f"{source}: override {item!r}: {part!r} is not an index of a list of length {len(node)}"
        ) from None
    return idx
