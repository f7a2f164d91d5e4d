"""Safe YAML parsing of case text: duplicate keys refused, alias expansion and nesting bounded, line maps."""
from __future__ import annotations

import json
from typing import Any

import yaml

from panelflutter_cli.errors import CaseError


def yaml_line_map(text: str) -> dict[tuple, int]:
    """1-based line of every mapping key / list item of a YAML document, keyed by its path tuple."""
    try:
        _, root = parse_yaml(text, "<yaml>")
    except CaseError:
        return {}
    return _line_map_of(root)


def _line_map_of(root) -> dict[tuple, int]:
    out: dict[tuple, int] = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                sub = path + (str(k.value),)
                out[sub] = k.start_mark.line + 1
                walk(v, sub)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out[path + (i,)] = v.start_mark.line + 1
                walk(v, path + (i,))

    if root is not None:
        try:
            walk(root, ())
        except RecursionError:  # line numbers are a courtesy; never fail for them
            return {}
    return out


#: Case files are small; anything larger is refused before it is parsed.
MAX_CASE_BYTES = 1_000_000
#: Bound on the YAML tree after alias expansion (a "billion laughs" file composes to a tiny graph
#: whose expansion would exhaust memory in every later walk of the data).
MAX_YAML_NODES = 100_000
#: Bound on the nesting depth of a case file (real ones need fewer than 10 levels).
MAX_YAML_DEPTH = 64
# libyaml's parser is ~100x faster and caps nesting itself; the pure-Python one is the fallback.
_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _CaseLoader(_BaseLoader):
    """Safe loader that rejects duplicate mapping keys (PyYAML silently keeps the last one)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first at line {seen[key]})", key_node.start_mark)
                seen[key] = key_node.start_mark.line + 1
            except TypeError:  # unhashable key: let PyYAML report it
                pass
        return super().construct_mapping(node, deep=deep)


def _expanded_size(root) -> tuple[int, int]:
    """Node count (capped at MAX_YAML_NODES + 1) and depth of the tree with every alias expanded.

    Raises ValueError on a cycle (an alias inside the node it refers to).
    """
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    active: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        if done:
            active.discard(nid)
            kids = _children(node)
            size[nid] = min(1 + sum(size[id(k)] for k in kids), MAX_YAML_NODES + 1)
            depth[nid] = 1 + max((depth[id(k)] for k in kids), default=0)
            continue
        if nid in size:
            continue
        if nid in active:
            raise ValueError("an alias refers to a node that contains it (recursive structure)")
        active.add(nid)
        stack.append((node, True))
        stack.extend((k, False) for k in _children(node) if id(k) not in size)
    return size[id(root)], depth[id(root)]


def _children(node) -> list:
    if isinstance(node, yaml.MappingNode):
        return [x for kv in node.value for x in kv]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _plain_data(obj: Any) -> Any:
    """JSON-able copy of constructed YAML: string keys (dates, numbers as text), lists, scalars."""
    if isinstance(obj, dict):
        return {k if isinstance(k, str) else (json.dumps(k) if isinstance(k, (int, float, bool)) or k is None
                                              else str(k)): _plain_data(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain_data(v) for v in obj]
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)  # dates, timestamps, !!binary bytes, !!set


def parse_yaml(text: str, source: str):
    """Parse one YAML document safely: ``(data, root_node)``.

    Raises
    ------
    CaseError
        On a syntax error, a duplicate key, an alias expansion beyond ``MAX_YAML_NODES`` nodes,
        a recursive alias, nesting too deep for the parser, or an unconstructible value.
    """
    loader = None
    try:
        loader = _CaseLoader(text)
        node = loader.get_single_node()
        if node is None:
            return None, None
        n, levels = _expanded_size(node)
        if n > MAX_YAML_NODES:
            raise CaseError(f"{source}: YAML expands to more than {MAX_YAML_NODES} nodes "
                            f"(aliases/anchors); refusing to load it")
        if levels > MAX_YAML_DEPTH:
            raise CaseError(f"{source}: YAML nesting too deep ({levels} levels; limit {MAX_YAML_DEPTH})")
        return _plain_data(loader.construct_document(node)), node
    except CaseError:
        raise
    except yaml.YAMLError as exc:
        if "exceeded maximum nesting depth" in str(exc):  # libyaml's own limit
            raise CaseError(f"{source}: YAML nesting too deep: {exc}") from None
        raise CaseError(f"{source}: YAML syntax error: {exc}") from None
    except RecursionError:
        raise CaseError(f"{source}: YAML nesting too deep") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise CaseError(f"{source}: YAML value cannot be read: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()
