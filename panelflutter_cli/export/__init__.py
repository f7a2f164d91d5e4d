"""Exports of a case for other tools: the linear state-space models (:mod:`.linear`, python-control,
MATLAB, ``.npz``) and a Nastran SOL 145 bulk-data deck of the panel (:mod:`.nastran`)."""
from __future__ import annotations

from pathlib import Path

from panelflutter_cli.errors import CaseError
from panelflutter_cli.store.atomic import replace_atomically


def write_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`panelflutter_cli.store.atomic.replace_atomically`):
    ``path`` is either absent (or its old self) or complete; CaseError (exit 2) when the directory does
    not exist or cannot be written."""
    path = Path(path)
    if not path.parent.is_dir():
        raise CaseError(f"-o/--output: directory {str(path.parent)!r} does not exist")
    with replace_atomically(path, lambda exc: CaseError(f"-o/--output: cannot write in {str(path.parent)!r}: "
                                                        f"{exc.strerror or exc}")) as tmp:
        tmp.write_bytes(data)
    return path
