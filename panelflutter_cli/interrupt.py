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
