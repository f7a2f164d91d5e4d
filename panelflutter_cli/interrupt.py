"""Interrupts inside compiled loops.

numba's nopython code never returns to the interpreter, so a Ctrl-C (or SIGTERM, which the CLI
turns into one) would wait until the loop ends. Each long compiled loop therefore calls
:func:`poll` through ``numba.objmode`` every few thousand steps (about 1 us a call); entering the
interpreter runs the pending signal handler, whose KeyboardInterrupt propagates out of the loop.
"""
from __future__ import annotations

#: Steps of a compiled integration loop between two polls (a few ms of work).
POLL_STEPS = 4096
#: Controller samples of the closed-loop kernel between two polls (each sample runs an estimator).
POLL_SAMPLES = 256


def poll() -> None:
    """Nothing: being called from compiled code is what lets a pending signal handler run."""
    return None


_INTERRUPTED = [False]


def mark_interrupted(ignore_signals: bool = False) -> None:
    """The run is ending because of an interrupt: :func:`interrupted` says so to the unraisable
    hook; with ``ignore_signals`` (the console script only) further SIGINT/SIGTERM are ignored
    during the clean-up (main thread only)."""
    import signal

    _INTERRUPTED[0] = True
    if not ignore_signals:
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, signal.SIG_IGN)
        except ValueError:  # not the main thread
            pass


def interrupted() -> bool:
    """True once :func:`mark_interrupted` was called in this process."""
    return _INTERRUPTED[0]
