"""Memory per sample of `simulate` and `analyze` (the figures core/memory.py checks plans against).

Peak RSS (wait4) of `simulate --duration D` for two durations and of `analyze` of the two bags, in one run; the
slopes are bytes per sample, and analyze's slope over its bag's bytes per sample is the reading factor. The arrays
of an analysis alone (once the bag is read) come from tracemalloc in a child process.

    .venv/bin/python bench/memory.py [--durations 2,12] [--dt 0.0001]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
ARRAYS = """
import sys, tracemalloc
from adaptive_pendulum.bag import analysis
from adaptive_pendulum.bag.reader import Bag
bag = Bag(sys.argv[1], list(analysis.READ))
analysis.Bag = lambda *a, **k: bag
tracemalloc.start()
r = analysis.load(sys.argv[1])
analysis.metrics_of(r)
print(tracemalloc.get_traced_memory()[1] / r.t.size)
"""


def peak(args: list[str]) -> tuple[float, str]:
    """(peak RSS in bytes, stdout) of `python ARGS`."""
    p = subprocess.Popen([sys.executable, *args], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out = p.stdout.read()
    _, status, usage = os.wait4(p.pid, 0)
    if os.waitstatus_to_exitcode(status) not in (0, 1):
        raise SystemExit(f"{' '.join(args)} failed")
    return usage.ru_maxrss * 1024.0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--durations", default="2,12")
    ap.add_argument("--dt", type=float, default=1e-4)
    a = ap.parse_args()
    durations = [float(x) for x in a.durations.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for d in durations:
            out = Path(tmp) / f"d{d:g}"
            sim, _ = peak(["-m", "adaptive_pendulum", "simulate", "--duration", str(d), "-p", f"dt:={a.dt}",
                           "--out", str(out)])
            ana, _ = peak(["-m", "adaptive_pendulum", "analyze", str(out / "bag")])
            size = sum(f.stat().st_size for f in (out / "bag").glob("*.mcap"))
            _, arrays = peak(["-c", ARRAYS, str(out / "bag")])
            rows.append((d, int(round(d / a.dt)) + 1, sim, ana, size, float(arrays.strip().splitlines()[-1])))
    print(f"{'duration s':>10} {'samples':>9} {'simulate MB':>12} {'analyze MB':>11} {'bag MB':>8} "
          f"{'arrays B/sample':>16}")
    for d, n, sim, ana, size, arrays in rows:
        print(f"{d:10g} {n:9d} {sim / 2**20:12.0f} {ana / 2**20:11.0f} {size / 2**20:8.1f} {arrays:16.0f}")
    (_, n0, s0, a0, b0, _), (_, n1, s1, a1, b1, _) = rows[0], rows[-1]
    print(f"simulate: {(s1 - s0) / (n1 - n0):.0f} B/sample; analyze: {(a1 - a0) / (n1 - n0):.0f} B/sample, "
          f"{(a1 - a0) / (b1 - b0):.1f} x the bag's bytes (reading factor)")


if __name__ == "__main__":
    main()
