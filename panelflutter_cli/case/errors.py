"""Messages of case validation errors: pydantic errors as ``dotted.key: what is allowed [line N]``."""
from __future__ import annotations

from typing import Annotated, Any, Sequence, Union, get_args, get_origin

from pydantic import BaseModel, Tag, ValidationError

from panelflutter_cli.case.fields import TAG_PREFIX
from panelflutter_cli.case.schema import Case


def _line_of(loc: list, lines: dict[tuple, int]) -> str:
    for k in range(len(loc), 0, -1):
        n = lines.get(tuple(loc[:k]))
        if n is not None:
            return f" [line {n}]"
    return ""


def _format_errors(source: str, exc: ValidationError, lines: dict[tuple, int]) -> str:
    out = []
    errors = exc.errors(include_url=False)
    # A list whose items all failed also reports "too short": keep only the item errors.
    item_locs = [e["loc"] for e in errors]
    errors = [e for e in errors if not (e["type"] == "too_short" and any(
        len(l) > len(e["loc"]) and l[: len(e["loc"])] == e["loc"] for l in item_locs))]
    for err in errors:
        loc = [p for p in err["loc"] if not (isinstance(p, str) and p.startswith(TAG_PREFIX))]
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(err["loc"][:-1])
            msg = "unknown key" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
        elif err["type"] == "missing":
            msg = "required key is missing"
        err_input = err.get("input")
        if (err["type"] not in ("missing", "extra_forbidden") and _is_scalar(err_input)
                and "got " not in msg):
            got = repr(err_input)
            msg += f" (got {got if len(got) <= 80 else got[:77] + '...'})"
        out.append(f"  {'.'.join(map(str, loc)) or '<top level>'}: {msg}{_line_of(loc, lines)}")
    return f"{source}: invalid case ({len(out)} error{'s' * (len(out) != 1)}):\n" + "\n".join(out)


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool)) or v is None


def _unwrap(tp: Any, tag: str | None = None) -> list[tuple[Any, str | None]]:
    """Candidate (type, union tag) pairs behind Annotated/Optional/Union."""
    origin = get_origin(tp)
    if origin is Annotated:
        base, *meta = get_args(tp)
        tags = [m.tag for m in meta if isinstance(m, Tag)]
        return _unwrap(base, tags[0] if tags else tag)
    if origin is Union or type(tp).__name__ == "UnionType":
        return [c for a in get_args(tp) for c in _unwrap(a, tag)]
    return [(tp, tag)]


def _allowed_keys(loc: Sequence[Any]) -> list[str]:
    """Allowed keys of the mapping at pydantic location ``loc`` (best effort)."""
    current: list[Any] = [Case]
    for part in loc:
        nxt: list[Any] = []
        for tp in current:
            for t, tag in _unwrap(tp):
                origin = get_origin(t)
                if isinstance(part, str) and part.startswith(TAG_PREFIX):
                    if tag == part:
                        nxt.append(t)
                elif isinstance(t, type) and issubclass(t, BaseModel) and isinstance(part, str):
                    nxt.extend(f.annotation for n, f in t.model_fields.items() if part in (n, f.alias))
                elif origin in (tuple, list) and isinstance(part, int):
                    nxt.extend(a for a in get_args(t) if a is not Ellipsis)
                elif origin is dict:
                    nxt.append(get_args(t)[1])
        current = nxt
    keys: list[str] = []
    for tp in current:
        for t, _ in _unwrap(tp):
            if isinstance(t, type) and issubclass(t, BaseModel):
                keys.extend(f.alias or n for n, f in t.model_fields.items())
    return sorted(set(keys))
