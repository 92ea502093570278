"""One process lifecycle for every node executable, the recorder, the player and the composed graph.

run_node(factory): rclpy up (without rclpy's own signal handlers), the nodes built, spun until one is done or a
signal (SIGINT, SIGTERM, SIGHUP) arrives, then each asked to stop and spun while any is still finishing (the
plant delivers its final report, the recorder drains and closes its bag), then destroyed. The death of the parent
process (a `ros2 launch` ended by SIGTERM) counts as a SIGTERM.
Exit codes: 0 done, or stopped by a signal; the node's own code when it failed (1); 2 bad input (one line on
stderr, no traceback); 1 and the traceback for anything else, which is a bug. A second signal ends at once.
"""

from __future__ import annotations

import inspect
import os
import signal
import sys
import threading
import time
import traceback
from typing import Callable, Iterable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..core.errors import BadInput
from ..deploy.middleware import check_profiles
from ..graph import GRAPH
from .managed import ACTIVE
from .params import ParametrizedNode

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PR_SET_PDEATHSIG = 1
STOP_BUDGET_S = 4.0  # after a stop request, the longest the nodes may keep finishing
WAIT_S = 0.05  # the longest one spin waits for an event
POLL_EVERY_S = 0.005  # the nodes' poll() at least this often while events flow
SERVICE_EVERY_S = 0.02  # the nodes' services (parameters, lifecycle) are answered at least this often
#: what the service thread answers at any time (reads; a set or a lifecycle transition waits for the spin)
READ_SERVICES = ("get_parameters", "list_parameters", "describe_parameters", "get_parameter_types")
READ_EVERY_S = 0.1  # how often that thread looks (it takes the GIL each time: the spin pays for every look)


class Stopped(BaseException):
    """A signal while the nodes are being made and configured (a bag of a million messages is indexed then): the
    process ends at once instead of after its start-up (not an Exception: no transition turns it into a failure)."""


class StopRequest:
    """Signals turned into a request the spin loop acts on (never an exception inside a callback); before the spin
    (`starting`), a signal raises Stopped instead."""

    def __init__(self):
        self.signum: int | None = None
        self.count = 0
        self.starting = False

    def __call__(self, signum, _frame) -> None:
        self.signum = signum
        self.count += 1
        if self.starting:
            self.starting = False
            raise Stopped()

    @property
    def reason(self) -> str:
        return f"{signal.Signals(self.signum).name} received" if self.signum else ""

    def install(self) -> None:
        for s in SIGNALS:
            signal.signal(s, self)


def stop_with_parent(stop: StopRequest) -> None:
    """A SIGTERM from the kernel when the parent process dies: `ros2 launch` exits on SIGTERM without stopping its
    processes, and `ros2 run` leaves its node behind; with this the node stops cleanly instead of being orphaned."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the parent died before the request took hold
        stop(signal.SIGTERM, None)


def make_executor():
    """EventsExecutor (about 2x faster here) unless AP_EXECUTOR=single; always spun with a finite timeout."""
    if os.environ.get("AP_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def answer_services(nodes: list) -> None:
    """Take and answer every pending service request of these nodes now (#19: services never wait on data).

    rclpy's EventsExecutor runs its events first in, first out: a request that arrives behind a backlog of samples
    waits for all of them (measured: a subscription slower than its input delayed get_parameters 14.6 s, then left
    it unanswered). Taken here, between two spins, a request waits SERVICE_EVERY_S at most; the executor's own
    event for it then finds nothing to take."""
    answer([(node, srv) for node in nodes for srv in list(node.services)
            if not inspect.iscoroutinefunction(srv.callback)])  # a coroutine is the executor's


def answer(services: list) -> None:
    """Take and answer the pending requests of these (node, service) pairs."""
    for node, srv in services:
        try:
            with srv.handle:
                got = srv.handle.service_take_request(srv.srv_type.Request)
            if got is None or got[0] is None:
                continue
            request, header = got
            srv.send_response(srv.callback(request, srv.srv_type.Response()), header)
        except Exception as exc:  # noqa: BLE001 - one line; the node goes on
            node.get_logger().warning(f"{srv.srv_name}: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)


class ServiceThread(threading.Thread):
    """The parameter reads (READ_SERVICES) answered from a thread of their own, every READ_EVERY_S (#19): a spin
    held by a publish that waits in the middleware (rclpy releases the GIL there: measured with a KEEP_ALL writer
    waiting 100 ms per try) or by a long callback never holds `ros2 param get`. Reads only: a set and a
    lifecycle transition change what the spin uses, so they are taken between two spins (answer_services).
    AP_READ_THREAD=0 leaves it out (side-by-side benchmarks: no measurable cost, composed 1907 vs 1852 samples/s)."""

    def __init__(self, nodes: list):
        super().__init__(name="services", daemon=True)
        self.services = [(n, s) for n in nodes for s in n.services if s.srv_name.rsplit("/", 1)[-1] in READ_SERVICES]
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(READ_EVERY_S):
            answer(self.services)

    def stop(self) -> None:
        self.stopped.set()
        self.join(timeout=2.0)


def spin(nodes: list, stop: StopRequest) -> None:
    """Spin until a node is done or a stop is requested; then stop every node and spin while any finishes.

    One event at a time (spin_once): under a continuous stream of events, as in the composed graph, the executor's
    own loop (spin_until_future_complete) never returns, and no signal, progress report or timeout would be seen.
    The nodes' poll() runs every POLL_EVERY_S and at the nearest deadline a node asks for (the realtime plant's
    next tick)."""
    executor = make_executor()
    for n in nodes:
        executor.add_node(n)
    timed = [n for n in nodes if type(n).next_deadline is not ParametrizedNode.next_deadline]
    last_poll = [0.0, 0.0]
    # the critical path's nodes (the live view, the recorder and the player are off it: their executor serves them;
    # answered here the live view stopped serving a new viewer, measured, cause not found)
    pumped = [n for n in nodes if getattr(n, "node_key", None) in GRAPH]
    pump = bool(pumped) and not isinstance(executor, SingleThreadedExecutor)  # the wait-set executor takes turns

    reads = ServiceThread(pumped) if pump and os.environ.get("AP_READ_THREAD", "1") == "1" else None
    if reads is not None:
        reads.start()

    def once():
        deadlines = [d for d in (n.next_deadline() for n in timed if n.lc == ACTIVE) if d is not None]
        now = time.monotonic()
        due = min(deadlines) if deadlines else now + WAIT_S
        executor.spin_once(timeout_sec=min(WAIT_S, max(0.0, due - now)))
        now = time.monotonic()
        if now >= due or now - last_poll[0] >= POLL_EVERY_S:
            last_poll[0] = now
            for n in nodes:
                if n.lc == ACTIVE:  # a managed node takes part only while active
                    n.poll()
        if pump and now - last_poll[1] >= SERVICE_EVERY_S:
            last_poll[1] = now
            answer_services(pumped)

    try:
        while rclpy.ok() and stop.count == 0 and not any(n.done() for n in nodes):
            once()
        signalled = stop.count
        reason = stop.reason or next((f"{n.get_name()} ended" for n in nodes if n.done()), "")
        for n in nodes:
            n.request_stop(reason)
        deadline = time.monotonic() + STOP_BUDGET_S
        while rclpy.ok() and any(n.finishing() for n in nodes) and time.monotonic() < deadline \
                and stop.count <= signalled:
            once()
    finally:
        if reads is not None:
            reads.stop()
        for n in nodes:
            executor.remove_node(n)
        executor.shutdown(timeout_sec=0.1)


def shutdown(nodes: Iterable) -> None:
    """Destroy the nodes (last first; the recorder closes its bag here) and shut rclpy down."""
    for n in reversed(list(nodes)):
        try:
            n.destroy_node()
        except Exception as exc:  # noqa: BLE001 - one line, and the other nodes still stop
            print(f"error while stopping {n.get_name()}: {exc}", file=sys.stderr)
    rclpy.try_shutdown()


def namespace_clock(argv: list[str]) -> list[str]:
    """In a namespace (`-r __ns:=/exp3`) the plant's clock is /exp3/clock: unless the command line remaps /clock
    itself, read it there (`-r /clock:=clock`), so that a node started by hand in a namespace keeps its ROS time
    (#20); the bring-up and the launch file pass the same remap."""
    if "--ros-args" not in argv:
        return argv
    start = argv.index("--ros-args") + 1
    end = argv.index("--", start) if "--" in argv[start:] else len(argv)
    ros = argv[start:end]
    remaps = [ros[i + 1] for i, a in enumerate(ros[:-1]) if a in ("-r", "--remap")]
    ns = next((r.split(":=", 1)[1] for r in remaps if r.startswith("__ns:=")), "/")
    if ns.strip("/") and not any(r.startswith(("/clock:=", "clock:=")) for r in remaps):
        return argv[:end] + ["-r", "/clock:=clock"] + argv[end:]
    return argv


def run_node(factory: Callable[[], object], args=None, *, prog: str, exit_process: bool = True) -> int:
    """The main() of a node process: see the module docstring. `factory` returns a node or a list of nodes.

    With exit_process (a node's own process), the process ends right after its nodes are gone: the interpreter's
    own teardown (numba, the middleware's libraries) takes seconds here (measured 2-5 s), long enough for
    `ros2 launch` to escalate a normal end to SIGTERM (#20). Off for the nodes a command runs in its own process
    (`adaptive-pendulum replay`), which goes on afterwards."""
    code = _run_node(factory, args, prog)
    if exit_process:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _run_node(factory: Callable[[], object], args, prog: str) -> int:
    stop = StopRequest()
    stop.install()
    stop_with_parent(stop)
    try:
        check_profiles()  # Fast DDS would fall back to its defaults with only a log line
    except BadInput as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=namespace_clock(sys.argv if args is None else list(args)),
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - RCLError and friends: a malformed params file or bad --ros-args
        print(f"{prog}: error: {str(exc).split(', at /')[0]}", file=sys.stderr)
        return 2
    nodes: list = []
    try:
        stop.starting = stop.count == 0
        made = factory()
        nodes = list(made) if isinstance(made, (list, tuple)) else [made]
        for n in nodes:  # a managed node that starts itself (autostart): configure, activate, in this order
            why = n.autostart() if n.param("autostart") else None
            if why:
                print(f"{prog}: error: {why}", file=sys.stderr)
                return 2
        stop.starting = False
        spin(nodes, stop)
    except Stopped:
        print(f"{prog}: {stop.reason} while starting: stopped", file=sys.stderr)
        return 0
    except (BadInput, ParameterException) as exc:  # bad parameters and overrides, unusable outputs
        print(f"{prog}: error: {'' if isinstance(exc, BadInput) else 'bad parameter: '}{exc}", file=sys.stderr)
        return 2
    except Exception:  # noqa: BLE001 - a bug: say where
        traceback.print_exc()
        return 1
    finally:
        stop.starting = False
        shutdown(nodes)
        for s in SIGNALS:  # the process is ending anyway: a late stop request must not turn into a kill
            signal.signal(s, signal.SIG_IGN)
    return max([n.exit_code for n in nodes] + [0])  # after shutdown: the recorder closes its bag there
