"""An interrupt inside a compiled kernel ends the kernel through its poll and is raised in Python after
it has returned (:mod:`panelflutter_cli.interrupt`), never inside the kernel's ``objmode`` poll: a
KeyboardInterrupt that unwound the nopython frames crashed the process now and then (SIGSEGV)."""
import os
import signal
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from panelflutter_cli import interrupt
from panelflutter_cli.dynamics.integrate import (IntegrationStatus, ModalODE, _dopri5_loop, _rk4_loop, _AT, _E,
                                                 integrate_adaptive, integrate_fixed)
from panelflutter_cli.dynamics.variational import _variational_loop, integrate_variational
from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.control.config import ClosedLoopConfig, Controller, Flight
from panelflutter_cli.rom.forces import CubicForce
from tests.test_closedloop import hopf_model

pytestmark = pytest.mark.skipif(threading.current_thread() is not threading.main_thread(),
                                reason="signals are handled in the main thread")


def _ode():
    """A hardening Duffing oscillator (q-only cubic force, as the variational kernel requires)."""
    kqq = np.zeros((1, 1, 1, 1))
    kqq[0, 0, 0, 0] = 1e6
    return ModalODE.from_matrices([[1.0]], [[0.0]], [[300.0 ** 2]], CubicForce.from_tensors(np.zeros((1, 1, 1)), kqq))


def _long_runs():
    """name -> (a short run that compiles the kernel, a run of about 40 s on idle cores, 1e-5 s steps)."""
    ode = _ode()
    x0 = [1e-3, 0.0]
    m, fl = hopf_model(), Flight(95.0, 0.0, 0.01)
    cfg = ClosedLoopConfig(Controller.LQR_EKF, r=1e-6, re_scale=1e-6, control_on=0.05, early_exit=False, record_every=1000)
    return {
        "rk4": (lambda: integrate_fixed(ode, x0, 1e-3, dt=1e-5), lambda: integrate_fixed(ode, x0, 200.0, dt=1e-5, record_every=1000)),
        "dopri5": (lambda: integrate_adaptive(ode, x0, 1e-3), lambda: integrate_adaptive(ode, x0, 3e3, max_steps=2 * 10**7,
                                                                                  record_every=1000)),
        "variational": (lambda: integrate_variational(ode, x0, 1e-3, 4), lambda: integrate_variational(ode, x0, 4.0, 4 * 10**6)),
        "closed-loop": (lambda: simulate(m, fl, replace(cfg, duration=0.01), x0=[1e-4, 0, 0, 0]),
                        lambda: simulate(m, fl, replace(cfg, duration=300.0), x0=[1e-4, 0, 0, 0])),
    }


RUNS = _long_runs()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("name", list(RUNS))
def test_interrupt_in_a_kernel_is_raised_after_it_returns(name, sig):
    """SIGINT (Python's own handler) and SIGTERM (the console script's :func:`interrupt.handle`) 0.3 s
    into a kernel that would run for a minute: a KeyboardInterrupt whose innermost frame is
    :func:`interrupt.kernel_call`, i.e. the kernel returned through its poll. A signal that lands in the
    Python code around the kernel (a loaded machine) raises there, as it should: tried again, up to 3 times."""
    short, long = RUNS[name]
    short()  # compiled (or loaded from the cache) before the signal
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    old_term = signal.signal(signal.SIGTERM, interrupt.handle)
    where = []
    try:
        for _ in range(3):
            timer = threading.Timer(0.3, os.kill, (os.getpid(), sig))
            t0 = time.monotonic()
            timer.start()
            with pytest.raises(KeyboardInterrupt) as info:
                long()
                pytest.fail(f"{name}: the run finished ({time.monotonic() - t0:.1f} s) without the interrupt")
            timer.join()
            tb = info.tb
            while tb.tb_next is not None:
                tb = tb.tb_next
            where.append(tb.tb_frame.f_code.co_name)
            assert where[-1] != "poll", "raised inside the compiled kernel's poll"
            if where[-1] == "kernel_call":
                break
        assert where[-1] == "kernel_call", where
        assert interrupt.poll() == 0                                  # nothing left deferred
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored after the kernel
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


def test_kernels_end_at_their_first_poll_when_an_interrupt_is_deferred():
    """With a deferred signal on record, each raw kernel (no :func:`interrupt.kernel_call`) returns at its
    first poll with the interrupted status (RK4, the variational loop and the closed loop poll before their
    first step, Dormand-Prince after :data:`interrupt.POLL_STEPS` step attempts)."""
    ode = _ode()
    x0 = np.array([1e-3, 0.0])
    interrupt._DEFERRED[0] = int(signal.SIGINT)
    try:
        T, X, xf, tf, done, status = _rk4_loop(x0, 0.0, 1e-5, 10**6, 1, 1e9, ode.plant, ode.b)
        assert (done, status, tf) == (0, IntegrationStatus.INTERRUPTED, 0.0)
        out = _dopri5_loop(x0, 0.0, 10.0, 1e-5, 1e-8, np.full(2, 1e-12), np.inf, 10**6, 1, 1e9, _AT, _E,
                           ode.plant, ode.b)
        assert out[6] == IntegrationStatus.INTERRUPTED and out[3] < 10.0 and out[4] < interrupt.POLL_STEPS  # accepted steps
        x, P = _variational_loop(x0, np.eye(2), 1e-5, 10**6, ode.plant, ode.b)
        assert np.array_equal(x, x0) and np.array_equal(P, np.eye(2))     # the loop ended before its first step
    finally:
        interrupt._DEFERRED[0] = 0


def test_kernel_call_raises_a_deferred_interrupt_and_restores_sigint():
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupt.kernel_call():
                assert signal.getsignal(signal.SIGINT) is interrupt.handle
                interrupt._DEFERRED[0] = int(signal.SIGINT)   # what handle() does in poll's frame
        assert interrupt.poll() == 0 and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)          # an inherited SIG_IGN is kept
        with interrupt.kernel_call():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
