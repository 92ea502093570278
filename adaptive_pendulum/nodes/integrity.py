"""Who publishes a torque contribution (#12): each message's publisher GID, checked against the expected nodes.

DDS lets any process of the domain publish on any topic, so the plant accepts a contribution only from the writer
of the expected node it saw at start (`contribution_publishers`). Measured on the Jazzy wheels (rclpy 7.1): a
two-argument subscription callback gets a MessageInfo without `publisher_gid` from the SingleThreadedExecutor,
and the EventsExecutor fails on it (SystemError); so the plant takes each contribution itself, through rcl's
`rcl_take_serialized_message`, whose rmw_message_info_t carries the writer's GID (ctypes, `Taker`). The
subscription it takes from belongs to no executor; a second subscription on the same topic, spun, only rings the
bell (its bytes are dropped). core/sync/gate.py's `Gate` (no ROS) decides per message: a set lookup of the GID; a
GID it does not know is looked up in the graph once (discovery may lag), and named.
"""

from __future__ import annotations

import ctypes
import time

from ..core.sync.gate import full_name

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE on Jazzy (rmw/types.h)
RCL_RET_OK = 0
BELL_WAIT_S = 0.002  # the bell rang: the taken copy may be a few microseconds behind


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _Bytes(ctypes.Structure):  # rcutils_uint8_array_t = rcl_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


_LIBS = None


def _libs():
    """librcl and librcutils as rclpy already loaded them (LD_LIBRARY_PATH of the wheels or of a sourced install)."""
    global _LIBS
    if _LIBS is None:
        rcl, rcutils = ctypes.CDLL("librcl.so"), ctypes.CDLL("librcutils.so")
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Bytes)]
        rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes),
                                                    ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        rcl.rcl_take_serialized_message.restype = ctypes.c_int32
        _LIBS = rcl, rcutils
    return _LIBS


class Taker:
    """Takes the CDR bytes and the publisher GID of every message waiting in an rclpy subscription (which no
    executor may spin: it would take them first)."""

    def __init__(self, subscription):
        self.rcl, self.rcutils = _libs()
        self.subscription = subscription
        self.pointer = subscription.handle.pointer  # rcl_subscription_t *
        self.buffer = _Bytes()
        self.info = _MessageInfo()
        allocator = self.rcutils.rcutils_get_default_allocator()
        if self.rcutils.rcutils_uint8_array_init(ctypes.byref(self.buffer), 1024, ctypes.byref(allocator)):
            raise MemoryError("rcutils_uint8_array_init failed")
        self._buf, self._inf = ctypes.byref(self.buffer), ctypes.byref(self.info)

    def take(self) -> tuple[bytes, bytes] | None:
        """(CDR bytes, publisher GID) of the next message, or None when there is none."""
        if self.rcl.rcl_take_serialized_message(self.pointer, self._buf, self._inf, None) != RCL_RET_OK:
            return None
        return ctypes.string_at(self.buffer.buffer, self.buffer.buffer_length), bytes(self.info.publisher_gid.data)

    def close(self) -> None:
        if self.buffer.buffer:
            self.rcutils.rcutils_uint8_array_fini(ctypes.byref(self.buffer))


def graph_publishers(node, topic: str) -> list[tuple[bytes, str]]:
    """(endpoint GID, fully qualified node name) of every publisher the graph shows on `topic`."""
    return [(bytes(i.endpoint_gid)[:GID_SIZE], full_name(i.node_namespace, i.node_name))
            for i in node.get_publishers_info_by_topic(topic)]


def wait_taken(taker: Taker, timeout: float = BELL_WAIT_S) -> tuple[bytes, bytes] | None:
    """The next message, waiting up to `timeout` for it (the bell's copy came first)."""
    deadline = time.monotonic() + timeout
    while True:
        got = taker.take()
        if got is not None or time.monotonic() > deadline:
            return got


class Bell:
    """The taking side of one contribution topic: what a ring of the spun twin subscription takes.

    `ahead` counts messages taken minus rings heard. A ring whose message an earlier take already got does not wait
    for it: in realtime a burst of late ticks queues several contributions, the first ring takes them all, and a
    2 ms wait per later ring would block the loop (measured: ticks released up to 1.4 s late at 1 kHz)."""

    def __init__(self, take, wait=None):
        self.take = take  # () -> (bytes, gid) | None, without blocking
        self.wait = wait or (lambda: None)  # () -> (bytes, gid) | None, waiting a moment for a copy behind
        self.ahead = 0

    def ring(self):
        """The messages to handle for one ring of the twin subscription."""
        self.ahead -= 1  # this ring's message
        got = self.take()
        if got is None and self.ahead < 0:  # not taken yet: the taking subscription's copy is a moment behind
            got = self.wait()
        if got is not None:
            self.ahead += 1
            yield got
            yield from self.drain()

    def drain(self):
        """What is waiting without a ring (a ring's wait ran out; a writer matched the taking side first)."""
        got = self.take()
        while got is not None:
            self.ahead += 1
            yield got
            got = self.take()
