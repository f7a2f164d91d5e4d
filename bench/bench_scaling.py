"""Cost of build-modal, lco and simulate against the number of modes and the mesh, with peak memory.

Each measurement runs the real ``flutter`` command in a fresh process with ``--no-cache`` and reads
its peak resident memory (``getrusage(RUSAGE_CHILDREN)``). Run: ``python bench/bench_scaling.py [--quick]``.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from common import CONFIGS, ROOT

FLUTTER = str(Path(sys.executable).with_name("flutter"))


#: runs one command and prints its own children's peak RSS (a fresh parent per measurement)
_PEAK = ("import resource, subprocess, sys; p = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
         "sys.stderr.write(p.stderr); print(p.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def run(args) -> tuple[float, float]:
    """Wall time [s] and peak RSS [MB] of one ``flutter`` invocation in a fresh child process."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _PEAK, FLUTTER, *args, "--no-cache", "--json"],
                       capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    code, peak_kb = (int(x) for x in p.stdout.split()[-2:])
    if code != 0:
        raise RuntimeError(f"{args}: exit {code}: {p.stderr[-400:]}")
    return wall, peak_kb / 1024.0


def main(quick: bool = False) -> list[dict]:
    rows = []
    modes = [("6", "[6,1]"), ("16", "[4,4]"), ("25", "[5,5]"), ("36", "[6,6]")]
    meshes = [10, 12] if quick else [10, 12, 16, 20, 24]
    if quick:
        modes = modes[:2]
    iso = str(CONFIGS / "isotropic_square.yaml")
    for nm, mn in modes:
        for nx in meshes:
            if nx < 2 * max(int(v) for v in mn.strip("[]").split(",")):
                continue  # the mesh does not resolve these modes (>= 2 cells per half-wave): refused, exit 2
            s = [f"--set=mesh.nx={nx}", f"--set=mesh.ny={nx}", f"--set=modes.mn_max={mn}", f"--set=modes.count={nm}"]
            w, m = run(["build-modal", iso, *s])
            rows.append({"command": "build-modal", "modes": int(nm), "mesh": nx, "wall_s": w, "peak_mb": m})
            print(json.dumps(rows[-1]), flush=True)
        s = [f"--set=modes.mn_max={mn}", f"--set=modes.count={nm}", "--set=lco.amplitudes=[0.2,0.6,1.0]"]
        w, m = run(["lco", iso, *s])
        rows.append({"command": "lco (HB, 3 points, incl. build)", "modes": int(nm), "mesh": 12, "wall_s": w, "peak_mb": m})
        print(json.dumps(rows[-1]), flush=True)
    le = str(CONFIGS / "isotropic_piezo_le_te.yaml")
    for ctl in ("none", "lqg", "lqr-ekf"):
        w, m = run(["simulate", le, "--set=aero.lambda=900", f"--set=control.controller={ctl}"])
        rows.append({"command": f"simulate {ctl} (0.3 s, incl. build + LCO)", "modes": 16, "mesh": 10, "wall_s": w,
                     "peak_mb": m})
        print(json.dumps(rows[-1]), flush=True)
    print(f"\n{'command':<44} {'modes':>5} {'mesh':>5} {'wall [s]':>9} {'peak MB':>8}")
    for r in rows:
        print(f"{r['command']:<44} {r['modes']:5d} {r['mesh']:5d} {r['wall_s']:9.2f} {r['peak_mb']:8.0f}")
    return rows


if __name__ == "__main__":
    main("--quick" in sys.argv)
