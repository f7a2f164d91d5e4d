"""The one atomic file replacement: write a temporary file beside the target, make it durable, rename.

A reader sees the target absent (or its old self) or complete, never half written; a failed or
interrupted write leaves no temporary file behind (a hard kill may: artifacts remove such leftovers,
:func:`panelflutter_cli.store.artifacts.write_h5_atomic`). HDF5 artifacts and exported files use it.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

__all__ = ["replace_atomically"]


@contextmanager
def replace_atomically(path: Path, error: Callable[[OSError], Exception]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on a clean exit fsync it and rename it onto ``path``.

    Parameters
    ----------
    path : Path
        The target.
    error : callable(OSError) -> Exception
        The exception raised instead of an ``OSError`` of the file system (creating, writing or
        renaming); exceptions that are already of that kind pass through.

    Notes
    -----
    The temporary file gets the permissions of an ordinary new file (``0666 & ~umask``; ``mkstemp``
    makes it 0600), so a shared cache or an export is readable like any file the user writes.
    """
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise error(exc) from None
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        yield Path(tmp)
        with open(tmp, "rb") as fh:  # durable before it becomes visible under its final name
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            mapped = error(exc)
            if not isinstance(exc, type(mapped)):
                raise mapped from None
        raise
