"""Memory a plan needs, checked before anything is allocated: a plan that cannot fit is bad input, named in one
line with its figure, not a MemoryError (`Unable to allocate 7.28 TiB`) halfway through.

The figures per sample are what the arrays take (8-byte doubles), with the measured overheads of bench/memory.py:
the offline loop with its bag (simulate), and a run's analysis (analyze, plot, and run at its end). Memory for an
analysis follows the samples a bag holds, not the planned duration (bag/analysis.py).
"""

from __future__ import annotations

import os
import resource

from .errors import BadInput

#: simulate: the offline loop's logs (Experiment.run_batch: desired 6, state 4, torque 2, u_PD 2, u_FF 2,
#: acceleration 2, estimates up to 8 doubles, the time and the learning mask) and the bag's encoding
#: (bench/memory.py: about 0.75 KiB per sample).
SIMULATE_BYTES_PER_SAMPLE = 1024
#: A run's analysis (bag/analysis.py load and core/analysis/metrics.py) per sample, once the bag is read: the
#: arrays (time 1, desired 6, state 4, estimates up to 8, accelerations 2 doubles) and the metrics' temporaries
#: (bench/memory.py: about 340 bytes per sample).
ANALYSIS_BYTES_PER_SAMPLE = 512
#: Reading a bag holds the file and the messages of the topics kept (bag/mcap_io.py scan): this many times the
#: file's size (bench/memory.py: about 4.4).
READ_FACTOR = 5


def available() -> int:
    """Bytes this process may still allocate: the kernel's MemAvailable, within an address-space limit (ulimit -v)."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            avail = 1 << 62
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            with open("/proc/self/statm") as f:
                used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError):
            used = 0
        avail = min(avail, max(0, soft - used))
    return avail


def human(n: float) -> str:
    """Bytes as people read them: 512 B, 3.3 MiB, 7.3 TiB."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"


def check(needed: float, what: str, advice: str = "", avail: int | None = None, error: type = BadInput,
          purpose: str = "") -> None:
    """Refuse (`error`, a BadInput) when `needed` bytes do not fit in what this machine has available now."""
    avail = available() if avail is None else avail
    if needed > avail:
        raise error(f"{what}: needs about {human(needed)} of memory{purpose}, {human(avail)} available here"
                    + (f": {advice}" if advice else ""))


def check_plan(samples: int, dt: float, duration: float, per_sample: float, what: str,
               error: type = BadInput) -> None:
    """A plan of `samples` samples (duration at dt) at `per_sample` bytes each, refused naming what would fit."""
    avail = available()
    fits = int(max(1, avail // per_sample))
    check(float(samples) * per_sample, f"{what} of {samples} samples ({duration:g} s at dt {dt:g} s)",
          f"at most about {fits} samples fit (duration {fits * dt:.6g} s at this dt, or a longer dt)", avail, error,
          " for its arrays")
