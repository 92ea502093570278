"""A Foxglove WebSocket client, as the Foxglove app and Lichtblick speak the protocol (subprotocol foxglove.sdk.v1):
JSON control messages, binary data (opcode 1: subscription id u32, log time u64, payload) and time (opcode 2)."""

from __future__ import annotations

import collections
import json
import re
import struct
import threading
import time

import websocket

SUBPROTOCOL = "foxglove.sdk.v1"


def port_of(text: str) -> int | None:
    """The port the live view printed ("live_view: serving ws://ADDRESS:PORT ...")."""
    m = re.search(r"live_view: serving ws://[^:]+:(\d+)", text)
    return int(m.group(1)) if m else None


class FoxgloveClient:
    """Connects (retrying until the server is up) and, unless `read` is False, reads everything in a thread."""

    def __init__(self, port: int, timeout: float = 30.0, read: bool = True, subprotocols=(SUBPROTOCOL,)):
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.ws = websocket.create_connection(f"ws://127.0.0.1:{port}", subprotocols=list(subprotocols),
                                                      timeout=5)
                break
            except (ConnectionError, OSError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.lock = threading.Lock()
        self.info: dict | None = None
        self.channels: dict[int, dict] = {}  # channel id -> advertisement
        self.subscriptions: dict[int, str] = {}  # subscription id -> topic
        self.messages: dict[str, list[tuple[float, int, bytes]]] = collections.defaultdict(list)  # (wall, log, data)
        self.times: list[int] = []
        self.statuses: list[dict] = []
        self.replies: dict[str, dict] = {}  # parameterValues by request id
        self.updates: list[dict] = []  # parameterValues without an id (subscribed parameter changes)
        self.closed = False
        if read:
            self.thread = threading.Thread(target=self._read, daemon=True)
            self.thread.start()
        else:  # a client that stalls: only the first control messages (serverInfo, advertise) are read
            self._read_control(2)

    # --- reading -------------------------------------------------------------------------------------------------
    def _handle(self, m) -> None:
        now = time.monotonic()
        if isinstance(m, str):
            d = json.loads(m)
            with self.lock:
                op = d.get("op")
                if op == "serverInfo":
                    self.info = d
                elif op == "advertise":
                    self.channels.update({c["id"]: c for c in d["channels"]})
                elif op == "unadvertise":
                    for i in d["channelIds"]:
                        self.channels.pop(i, None)
                elif op == "status":
                    self.statuses.append(d)
                elif op == "parameterValues":
                    (self.replies.__setitem__(d["id"], d) if d.get("id") else self.updates.append(d))
            return
        if m[0] == 1:
            sub, log = struct.unpack_from("<IQ", m, 1)
            with self.lock:
                self.messages[self.subscriptions.get(sub, "?")].append((now, log, bytes(m[13:])))
        elif m[0] == 2:
            with self.lock:
                self.times.append(struct.unpack_from("<Q", m, 1)[0])

    def _read(self) -> None:
        while not self.closed:
            try:
                m = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            except (websocket.WebSocketException, OSError):
                return
            if m == "" or m == b"":  # the connection closed
                return
            self._handle(m)

    def _read_control(self, n: int) -> None:
        for _ in range(n):
            self._handle(self.ws.recv())

    # --- requests ------------------------------------------------------------------------------------------------
    def send(self, doc: dict) -> None:
        self.ws.send(json.dumps(doc))

    def wait_for(self, pred, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if pred():
                    return True
            time.sleep(0.02)
        with self.lock:
            return pred()

    def channel(self, topic: str) -> dict | None:
        return next((c for c in self.channels.values() if c["topic"] == topic), None)

    def subscribe(self, topics, timeout: float = 20.0) -> None:
        """Subscribe to these topics' channels once they are advertised (all advertised ones for topics=None)."""
        if topics is not None:
            assert self.wait_for(lambda: all(self.channel(t) for t in topics), timeout), \
                f"not advertised: {[t for t in topics if not self.channel(t)]}"
        with self.lock:
            chans = [c for c in self.channels.values() if topics is None or c["topic"] in topics]
            subs = []
            for c in chans:
                sid = len(self.subscriptions) + 1
                self.subscriptions[sid] = c["topic"]
                subs.append({"id": sid, "channelId": c["id"]})
        self.send({"op": "subscribe", "subscriptions": subs})

    def subscribe_new(self) -> int:
        """Subscribe to every advertised channel not subscribed yet; how many that was."""
        with self.lock:
            topics = set(self.subscriptions.values())
            new = [c["topic"] for c in self.channels.values() if c["topic"] not in topics]
        if new:
            self.subscribe(new)
        return len(new)

    def stall(self) -> None:
        """Stop reading (the connection stays open): the server's queue for this client fills up."""
        self.closed = True

    def set_parameters(self, values: dict, request_id: str, timeout: float = 10.0) -> dict:
        self.send({"op": "setParameters", "id": request_id,
                   "parameters": [{"name": k, "value": v} for k, v in values.items()]})
        assert self.wait_for(lambda: request_id in self.replies, timeout), f"no reply to {request_id}"
        return {p["name"]: p.get("value") for p in self.replies[request_id]["parameters"]}

    def get_parameters(self, names: list[str], request_id: str, timeout: float = 10.0) -> dict:
        self.send({"op": "getParameters", "id": request_id, "parameterNames": names})
        assert self.wait_for(lambda: request_id in self.replies, timeout), f"no reply to {request_id}"
        return {p["name"]: p.get("value") for p in self.replies[request_id]["parameters"]}

    def close(self, abruptly: bool = False) -> None:
        self.closed = True
        try:
            if abruptly:
                self.ws.sock.shutdown(2)  # no closing handshake: as a client that crashes or loses the network
            self.ws.close()
        except (OSError, websocket.WebSocketException, AttributeError):
            pass
