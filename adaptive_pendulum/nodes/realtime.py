"""sync realtime (#19): the process's threads at SCHED_FIFO, on chosen CPUs, its memory locked, as ros2_control's
controller manager runs its loop; each refusal of the OS is one warning line."""

from __future__ import annotations

import ctypes
import os

MCL_CURRENT, MCL_FUTURE = 1, 2
_applied: set = set()  # (priority, cpus) this process runs at already


def realtime(nodes: list) -> None:
    """sync realtime (#19): as ros2_control's controller manager runs its loop, every thread of this process at
    SCHED_FIFO `realtime_priority`, on `cpu_affinity`, its memory locked; each refusal of the OS is one warning."""
    wants = [w for w in (n.realtime_request() for n in nodes) if w is not None]
    if not wants:
        return
    prio = max(w[0] for w in wants)
    cpus = sorted({c for w in wants for c in w[1] if c >= 0})
    if (prio, tuple(cpus)) in _applied:
        return
    _applied.add((prio, tuple(cpus)))
    log = nodes[0].get_logger()
    tids = [int(t) for t in os.listdir("/proc/self/task")] if os.path.isdir("/proc/self/task") else [0]
    try:
        if cpus:
            for tid in tids:
                os.sched_setaffinity(tid, cpus)
        if prio > 0:
            for tid in tids:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, AttributeError, ValueError) as exc:
        log.warning(f"realtime_priority {prio}{f', cpu_affinity {cpus}' if cpus else ''}: the OS refused "
                    f"({getattr(exc, 'strerror', None) or exc}): normal scheduling (needs CAP_SYS_NICE or an rtprio "
                    "limit, e.g. in /etc/security/limits.conf)")
        return
    if any(w[2] for w in wants):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            log.warning(f"lock_memory: mlockall refused ({os.strerror(ctypes.get_errno())}): pages may fault")
    log.info(f"realtime: SCHED_FIFO {prio}" + (f" on CPUs {cpus}" if cpus else "") + " for every thread")
