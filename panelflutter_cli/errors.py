"""Exception hierarchy of panelflutter, each error carrying the CLI exit code it maps to."""
from __future__ import annotations


class FlutterError(Exception):
    """Base class of the errors the CLI reports without a traceback.

    Attributes
    ----------
    exit_code : int
        Process exit status the CLI uses for this error.
    """

    exit_code: int = 1


class CaseError(FlutterError, ValueError):
    """Bad input: an unreadable or invalid case file, a malformed ``--set`` override."""

    exit_code = 2


class CacheDirError(FlutterError, OSError):
    """The artifact cache directory cannot be created or written."""

    exit_code = 2


class NumericalError(FlutterError, RuntimeError):
    """A numerical procedure failed (no convergence, singular system, non-finite result)."""

    exit_code = 1
