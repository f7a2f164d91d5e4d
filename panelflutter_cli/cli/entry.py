"""Console entry point of ``flutter``: exit codes and the ``--json`` error object for every way out.

Kept free of heavy imports so that an interrupt during start-up (importing the group and the module
of the subcommand that runs, with numpy, numba, ...) is reported like any other interrupt: one
line, exit 130, never a traceback.
SIGTERM is treated as an interrupt. Click's usage errors exit 2 and, with ``--json``, print
``{"error", "exit_code"}`` on stdout like every other error.
"""
from __future__ import annotations

import gc
import json
import signal
import sys
import threading

from panelflutter_cli.interrupt import handle

EXIT_INTERRUPTED = 130


#: Set by the signal handlers: an interrupt arrived (read while the start-up imports run).
_SIGNALLED = [False]
#: ``(signal number, time.monotonic())`` of the last signal of this run that is not yet acted on
#: (None: none), for :func:`_watch`.
_PENDING: list = [None]
#: Seconds after which a signal that neither ended the run nor is unwinding it is sent again.
REDELIVER_S = 3.0
#: Seconds between two looks of the watchdog thread.
WATCH_S = 0.25
_WATCHDOG: list = [None]


def _on_signal(signum, frame):
    """SIGTERM always, SIGINT unless it was inherited ignored: remembered, then unwound like Ctrl-C
    (finally blocks run, temporary files go); inside a compiled kernel deferred to its end
    (:func:`panelflutter_cli.interrupt.handle`). Lock-free: it only records the signal for
    :func:`_watch`."""
    import time

    _SIGNALLED[0] = True
    _PENDING[0] = (signum, time.monotonic())
    handle(signum, frame)


def _interrupt_in_flight() -> bool:
    """The main thread is handling (unwinding from) an exception that an interrupt caused."""
    from panelflutter_cli.interrupt import caused_by_interrupt

    exc = sys._current_exceptions().get(threading.main_thread().ident)
    exc = exc[1] if isinstance(exc, tuple) else exc        # (type, value, tb) before Python 3.12
    return exc is not None and caused_by_interrupt(exc)


def _watch() -> None:
    """The watchdog thread: a signal that, :data:`REDELIVER_S` later, has neither ended the run nor is
    being unwound (a library swallowed its KeyboardInterrupt, or it landed where Python drops it) is
    sent again, so that every signal ends the run. Seen once in CI: ``sweep-yaw --jobs 1`` went on to
    exit 0 33.9 s after a SIGINT 0.27 s into its first point, no "interrupted" and no traceback; the
    place that swallowed it is not found (not reproduced in 92 runs)."""
    import os
    import time

    from panelflutter_cli.interrupt import interrupted

    while True:
        time.sleep(WATCH_S)
        pending = _PENDING[0]
        if pending is None or interrupted() or time.monotonic() - pending[1] < REDELIVER_S:
            continue
        if _interrupt_in_flight():
            continue                                   # unwinding: the run is ending by it
        _PENDING[0] = (pending[0], time.monotonic())
        os.kill(os.getpid(), pending[0])


def _start_watchdog() -> None:
    if _WATCHDOG[0] is None or not _WATCHDOG[0].is_alive():
        _WATCHDOG[0] = threading.Thread(target=_watch, name="interrupt-watchdog", daemon=True)
        _WATCHDOG[0].start()


def _thread_exception(args) -> None:
    """``threading.excepthook`` of a run: an exception in a helper thread once an interrupt arrived is
    a consequence of it, not news (seen: loky's ExecutorManagerThread, ``KeyError`` on a work item
    that the interrupt's abort removed, 1 in 100 interrupts 25-30 ms into a 2-worker dispatch), and
    is dropped; printed otherwise."""
    from panelflutter_cli.interrupt import interrupted

    if _SIGNALLED[0] or interrupted():
        return
    threading.__excepthook__(args)


def _start_up_excepthook(kind, value, tb) -> None:
    """A C extension whose initialisation is interrupted may print the KeyboardInterrupt itself
    (``PyErr_Print``, which calls this hook) and raise a plain ImportError with no trace of it
    (numba's ``_dispatcher``: "numba._devicearray failed to import"); the interrupt is remembered
    and nothing is printed."""
    if issubclass(kind, KeyboardInterrupt):
        _SIGNALLED[0] = True
        return
    sys.__excepthook__(kind, value, tb)


def _unraisable(info) -> None:
    """An interrupt that lands in a finaliser or weakref callback is "ignored" by Python (a
    traceback on stderr, and the run would go on): re-deliver it to the main flow instead (a new
    SIGINT 10 ms later, from a helper thread), or drop it silently when the run is already ending
    because of an interrupt."""
    from panelflutter_cli.interrupt import interrupted

    from panelflutter_cli.interrupt import caused_by_interrupt

    by_interrupt = caused_by_interrupt(info.exc_value)  # a KeyboardInterrupt, or an error raised because of one
    if not by_interrupt and (interrupted() or _SIGNALLED[0]):
        # a finaliser of an object the interrupt left half-built (seen: llvmlite's ObjectRef.__del__,
        # AttributeError, after a Ctrl-C inside numba's compiler): a consequence of the interrupt, not news
        return
    if by_interrupt:
        if not interrupted():  # re-send it from another thread, to land outside the finaliser
            import os

            signum = _PENDING[0][0] if _PENDING[0] is not None else signal.SIGINT
            threading.Timer(0.01, os.kill, (os.getpid(), signum)).start()
        return
    sys.__unraisablehook__(info)


def _json_error(message: str, code: int) -> None:
    sys.stdout.write(json.dumps({"error": message, "exit_code": code}) + "\n")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    """Run the ``flutter`` command line; returns (and with ``sys.exit``, exits with) its status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    json_out = "--json" in argv
    _SIGNALLED[0] = False
    _PENDING[0] = None
    own_sigint = False
    try:
        signal.signal(signal.SIGTERM, _on_signal)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # an inherited SIG_IGN is kept
            signal.signal(signal.SIGINT, _on_signal)
            own_sigint = True
    except ValueError:  # not the main thread (embedded use): keep the defaults
        pass
    sys.unraisablehook = _unraisable
    _start_watchdog()
    old_thread_hook, threading.excepthook = threading.excepthook, _thread_exception
    old_excepthook, sys.excepthook = sys.excepthook, _start_up_excepthook
    collecting = gc.isenabled()
    gc.disable()  # the start-up imports create objects that all live on: collecting costs ~10 % of a cached run
    try:
        try:
            import click

            from panelflutter_cli.cli.main import cli, load_subcommand, subcommand_of

            load_subcommand(subcommand_of(argv))  # its imports (numpy, numba, ...) run under these handlers too
        except Exception as exc:  # an interrupt during start-up can surface as an ImportError
            from panelflutter_cli.interrupt import caused_by_interrupt

            if caused_by_interrupt(exc) or _SIGNALLED[0]:
                raise KeyboardInterrupt from None
            raise
        finally:
            if collecting:
                gc.enable()
            sys.excepthook = old_excepthook
        if _SIGNALLED[0]:  # an interrupt that a library swallowed during the imports (the run would go on)
            raise KeyboardInterrupt

        try:
            rv = cli.main(args=argv, prog_name="flutter", standalone_mode=False)
        except click.exceptions.Abort:
            raise KeyboardInterrupt from None
        except click.ClickException as exc:
            exc.show()
            if json_out:
                _json_error(exc.format_message(), exc.exit_code)
            return exc.exit_code
        code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
        if code == EXIT_INTERRUPTED:
            from panelflutter_cli.interrupt import mark_interrupted

            mark_interrupted(ignore_signals=True)
        return code
    except KeyboardInterrupt:
        from panelflutter_cli.interrupt import mark_interrupted

        mark_interrupted(ignore_signals=True)  # a second signal must not interrupt the clean-up
        try:
            sys.stderr.write("interrupted\n")
            if json_out:
                _json_error("interrupted", EXIT_INTERRUPTED)
        except (OSError, ValueError):  # closed pipe: the exit status still says it
            pass
        return EXIT_INTERRUPTED
    finally:
        _PENDING[0] = None                            # acted on, or the run is over: nothing to re-send
        if not _SIGNALLED[0]:  # after an interrupt kept: the pools' threads may still fail as the process ends
            threading.excepthook = old_thread_hook
        if own_sigint and signal.getsignal(signal.SIGINT) is _on_signal:  # not after mark_interrupted's SIG_IGN
            signal.signal(signal.SIGINT, signal.default_int_handler)


def run() -> None:
    """``sys.exit(main())``: the console-script target."""
    sys.exit(main())


if __name__ == "__main__":
    run()
