"""Interrupts inside compiled loops.

numba's nopython code never returns to the interpreter, so a Ctrl-C (or SIGTERM, which the CLI
turns into one) would wait until the loop ends. Each long compiled loop therefore calls
:func:`poll` through ``numba.objmode`` every few thousand steps (about 1 us a call): entering the
interpreter runs the pending signal handler, in :func:`poll`'s frame.

The handler must not raise there. A KeyboardInterrupt raised inside ``objmode`` unwinds the
nopython frames of the kernel, and that crashed the process now and then (SIGSEGV; measured: 1 of
40 SIGINT/SIGTERM sent 0.25-0.45 s into ``flutter simulate --find-lambda-max``, 3 of 58 more in
session 10, every crash inside the closed-loop kernel). So the kernels run inside
:func:`kernel_call`: a signal whose handler runs in :func:`poll` is *deferred* (:func:`handle`
records it and returns), :func:`poll` returns its number, the kernel ends its loop and returns
normally, and :func:`kernel_call` raises the KeyboardInterrupt in Python once the kernel is out.
Anywhere else the handler raises at once, as Python's own does.
"""
from __future__ import annotations

import threading
from contextlib import contextmanager

#: Steps of a compiled integration loop between two polls (a few ms of work).
POLL_STEPS = 4096
#: Controller samples of the closed-loop kernel between two polls (each sample runs an estimator).
POLL_SAMPLES = 256


#: The number of a signal deferred by :func:`handle` while compiled code polled (0: none).
_DEFERRED = [0]


def poll() -> int:
    """The number of a signal deferred while compiled code polled, else 0 (a compiled loop ends on
    nonzero). Keep the body free of calls and loops: the only point where a signal handler runs in
    this function must be its entry, so that :func:`handle` sees this frame."""
    return _DEFERRED[0]


_POLL_CODE = poll.__code__


def handle(signum, frame) -> None:
    """Signal handler of an interrupt (SIGINT, and the console script's SIGTERM): KeyboardInterrupt,
    except when it runs in :func:`poll` (called from a compiled loop), where the signal is recorded
    for :func:`poll` to return and :func:`kernel_call` to raise (module docstring)."""
    if frame is not None and frame.f_code is _POLL_CODE:
        _DEFERRED[0] = signum
        return
    raise KeyboardInterrupt


@contextmanager
def kernel_call():
    """Run a compiled kernel that calls :func:`poll`: a signal arriving inside it ends it through
    :func:`poll`, and a KeyboardInterrupt is raised here once it has returned.

    In the main thread Python's own SIGINT handler (``signal.default_int_handler``, which would raise
    inside the kernel) is replaced by :func:`handle` for the call; another handler (the console
    script's, which defers too, or an inherited SIG_IGN) is left alone.
    """
    import signal

    swapped = False
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, handle)
        swapped = True
    try:
        yield
    finally:
        if swapped:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        pending, _DEFERRED[0] = _DEFERRED[0], 0
    if pending:
        raise KeyboardInterrupt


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


def caused_by_interrupt(exc: BaseException | None) -> bool:
    """True when ``exc`` was raised because of an interrupt (follows ``__cause__`` and ``__context__``).

    A KeyboardInterrupt raised while numba-compiled code runs surfaces as a ``SystemError``
    ("returned a result with an exception set"), one landing in a C extension's module initialisation
    as ``ImportError: initialization failed``; a parallel backend may wrap it likewise.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def interrupted() -> bool:
    """True once :func:`mark_interrupted` was called in this process."""
    return _INTERRUPTED[0]


#: Seconds between two checks of the Ctrl-C watcher thread of :func:`ctrl_c_to_this_process_only`.
WATCH_S = 0.05


@contextmanager
def ctrl_c_to_this_process_only():
    """Worker processes started inside the block never receive Ctrl-C; this process still does.

    A terminal's Ctrl-C (and ``kill -INT -PGID``) reaches every process of the foreground group,
    worker processes too, and a worker still importing (or idle) prints a KeyboardInterrupt
    traceback. Inside the block SIGINT is blocked in this (the main) thread: processes started from
    it inherit the blocked mask through fork and exec and never see SIGINT (this process stops them
    on its way out). The signal still reaches this process: the kernel hands it to a thread that
    does not block it (a helper thread kept for that), whose C-level handler marks it, and the main
    thread raises KeyboardInterrupt at its next bytecode as for any SIGINT. SIGTERM is untouched: it
    ends a worker silently. Outside the main thread, or without ``pthread_sigmask``, a no-op.
    """
    import signal

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    from multiprocessing import resource_tracker

    # The standard library's resource tracker, started by the first pool, UNBLOCKs SIGINT in the
    # thread that starts it (Python 3.11); started before the block, it leaves the block alone.
    resource_tracker.ensure_running()
    stop = threading.Event()

    def receive() -> None:  # the thread the kernel can deliver SIGINT to while the main thread blocks it
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        stop.wait()

    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    receiver = threading.Thread(target=receive, name="sigint-receiver", daemon=True)
    receiver.start()
    try:
        yield
    finally:
        stop.set()
        receiver.join()
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)  # a SIGINT still pending is delivered now
