"""Peak resident memory of a modal build against the estimate made before allocating.

Run: ``python bench/bench_memory_estimate.py [NX ...]`` (default 4 12 24 36 48). Each build runs in
its own process (isotropic square, 16 modes); prints nx, wall time, measured peak RSS and
:func:`panelflutter_cli.budget.estimate_build_bytes`. The estimate must lie above the measurement.
"""
from __future__ import annotations

import subprocess
import sys

from panelflutter_cli.budget import estimate_build_bytes

CHILD = """
import resource, sys, time
from panelflutter_cli.case import load_case
from panelflutter_cli.stages.modal import build_modal
n = int(sys.argv[1])
m = min(4, n // 2)  # the modes an n x n mesh resolves (>= 2 cells per half-wave), at most the case's 16
case = load_case('configs/isotropic_square.yaml', [f'mesh.nx={n}', f'mesh.ny={n}', f'modes.mn_max=[{m},{m}]',
                                                   f'modes.count={m * m}'])
t = time.perf_counter(); build_modal(case); print(time.perf_counter() - t)
try:  # VmHWM is this process's own peak; ru_maxrss keeps the forking parent's across exec
    print(int(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')).split()[1]))
except OSError:
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def main(argv=None) -> int:
    sizes = [int(a) for a in (sys.argv[1:] if argv is None else argv)] or [4, 12, 24, 36, 48]
    print(f"{'mesh':>8} {'wall [s]':>9} {'peak [MB]':>10} {'estimate [MB]':>14}")
    for n in sizes:
        r = subprocess.run([sys.executable, "-c", CHILD, str(n)], capture_output=True, text=True, check=True)
        wall, kb = r.stdout.split()
        print(f"{n:>3} x {n:<3} {float(wall):9.2f} {int(kb) / 1024:10.0f} {estimate_build_bytes(n, n, min(4, n // 2) ** 2) / 1e6:14.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
