"""Signals into the compiled closed loop, many times: how often a run does not end with exit 130.

Each run is ``flutter simulate CASE --find-lambda-max --set simulation.duration=100`` on the small case of
tests/test_hostile.py in a fresh cache, with SIGINT and SIGTERM at their defaults, ``PYTHONFAULTHANDLER=1``;
SIGINT (even runs) or SIGTERM (odd runs) goes to its process group a seeded random 0.25-0.45 s after its first
"open-loop LCO lambda=" line, which lands in the closed-loop runs of a lambda. Prints one line per run and, for
a run that did not exit 130, the end of its stderr (with faulthandler's trace of a crash).

Measured (docs/interrupts.md): before the signal was deferred to the kernel's end, 1 crash (SIGSEGV, exit -11)
in 40 runs; after, 0 in 100.

    python bench/interrupt_loop.py 100
"""
from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.test_hostile import BASE, FLUTTER  # noqa: E402

PHASE = "open-loop LCO lambda="


def _defaults() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def one(case: Path, sig: int, delay: float) -> tuple[int, str]:
    """Exit status of one signalled run and its stderr."""
    cache = tempfile.mkdtemp(prefix="flutter-int-")
    try:
        p = subprocess.Popen([str(FLUTTER), "simulate", str(case), "--json", "--cache-dir", cache, "--find-lambda-max",
                              "--set", "simulation.duration=100"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, env=dict(os.environ, PYTHONFAULTHANDLER="1"), start_new_session=True,
                             preexec_fn=_defaults)
        lines, seen = [], threading.Event()

        def read() -> None:
            for line in p.stderr:
                lines.append(line)
                if PHASE in line:
                    seen.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        seen.wait(180)
        threading.Event().wait(delay)
        if p.poll() is None:
            os.killpg(p.pid, sig)
        try:
            p.wait(120)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        reader.join(5)
        return p.returncode, "".join(lines)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=int, nargs="?", default=40)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    d = Path(tempfile.mkdtemp(prefix="flutter-int-case-"))
    case = d / "case.yaml"
    case.write_text(yaml.safe_dump(BASE))
    bad = 0
    for i in range(a.runs):
        sig, delay = (signal.SIGTERM if i % 2 else signal.SIGINT), rng.uniform(0.25, 0.45)
        rc, err = one(case, sig, delay)
        print(f"{i:4d} {signal.Signals(sig).name:7s} {delay:.3f} s  exit {rc}", flush=True)
        if rc != 130:
            bad += 1
            print(err[-4000:], flush=True)
    print(f"{bad} of {a.runs} runs did not exit 130")
    shutil.rmtree(d, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
