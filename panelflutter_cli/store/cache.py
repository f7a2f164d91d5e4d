"""Artifact cache: cache directory, content keys and artifact paths (no file I/O of artifacts)."""
from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path

from panelflutter_cli.errors import CacheDirError

#: Bump when the layout of an artifact changes incompatibly.
#: 2: the checksum covers the attributes too (JSON summaries), not only the datasets.
SCHEMA_VERSION = 2
DEFAULT_CACHE_DIR = ".flutter-cache"
ENV_VAR = "FLUTTER_CACHE_DIR"


def cache_dir(option: str | os.PathLike | None = None) -> Path:
    """Resolve and create the cache directory.

    ``option`` if given, else ``$FLUTTER_CACHE_DIR``, else ``./.flutter-cache``.

    Raises
    ------
    CacheDirError
        If the directory cannot be created or written.
    """
    raw = option if option is not None else os.environ.get(ENV_VAR) or DEFAULT_CACHE_DIR
    path = Path(raw).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CacheDirError(
            f"cache directory {str(path)!r} cannot be created or written: {exc.strerror or exc}"
        ) from None
    return path


@functools.lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """sha256 over the relative paths and bytes of every .py file of the package (once per process)."""
    root = Path(__file__).resolve().parent.parent  # the package (this file is store/cache.py)
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


def canonical_json(obj) -> str:
    """Deterministic JSON (sorted keys, no whitespace); tuples become lists."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def artifact_key(kind: str, payload: dict) -> str:
    """Content key: sha256 of canonical JSON of {kind, payload, schema_version, source_fingerprint}."""
    blob = canonical_json({
        "kind": kind, "payload": payload,
        "schema_version": SCHEMA_VERSION, "source_fingerprint": source_fingerprint(),
    })
    return hashlib.sha256(blob.encode()).hexdigest()


def artifact_path(directory: str | os.PathLike, kind: str, key: str) -> Path:
    """``directory/<kind>-<key[:16]>.h5``."""
    return Path(directory) / f"{kind}-{key[:16]}.h5"
