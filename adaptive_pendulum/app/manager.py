"""The bring-up as the graph's lifecycle manager (#25), as Nav2's lifecycle manager does for its servers: every
node started with autostart false is configured and activated in order (the plant last, so that sample 0 goes out
only when everyone takes part), given the next experiment's parameters between two experiments (deactivate,
cleanup, set, configure, activate), and ended by its shutdown transition before any signal. Through the nodes' own
services (lifecycle_msgs ChangeState, rcl_interfaces SetParameters), from the bring-up's node."""

from __future__ import annotations

import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from ..core.errors import BadInput

CALL_TIMEOUT_S = 60.0  # a transition (configure loads kernels) or a set may take this long on a busy machine


class Manager:
    def __init__(self, node, namespace: str | None):
        self.node = node  # a node spun by another thread (app/watcher.py): the futures complete there
        self.ns = (namespace or "").rstrip("/")
        self.clients: dict[tuple[str, str], object] = {}

    def _client(self, node: str, srv_type, service: str):
        key = (node, service)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, f"{self.ns}/{node}/{service}")
        return self.clients[key]

    def _call(self, node: str, srv_type, service: str, request, timeout: float):
        cli = self._client(node, srv_type, service)
        if not cli.wait_for_service(timeout_sec=timeout):
            raise BadInput(f"{node} offers no {service} service within {timeout:g} s (is it running?)")
        fut = cli.call_async(request)
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if not fut.done():
            raise BadInput(f"{node}/{service} did not answer within {timeout:g} s")
        return fut.result()

    def wait(self, nodes: list[str], timeout: float, alive=lambda: True) -> None:
        """Until every node offers its lifecycle services (its process has started)."""
        deadline = time.monotonic() + timeout
        for n in nodes:
            cli = self._client(n, ChangeState, "change_state")
            while not cli.wait_for_service(timeout_sec=0.2):
                if time.monotonic() > deadline or not alive():
                    raise BadInput(f"{n} did not come up within {timeout:g} s")

    def state(self, node: str) -> str:
        return self._call(node, GetState, "get_state", GetState.Request(), CALL_TIMEOUT_S).current_state.label

    def transition(self, node: str, label: str, timeout: float = CALL_TIMEOUT_S) -> bool:
        req = ChangeState.Request(transition=Transition(label=label))
        return self._call(node, ChangeState, "change_state", req, timeout).success

    def set_parameters(self, node: str, values: dict) -> list[str]:
        """The refusals (one line each) of setting `values` on node; trajectory.types first (it declares its
        segments' parameters)."""
        refused = []
        first = {k: v for k, v in values.items() if k == "trajectory.types"}
        for batch in (first, {k: v for k, v in values.items() if k not in first}):
            if not batch:
                continue
            req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in batch.items() if v is not None])
            for p, res in zip(req.parameters, self._call(node, SetParameters, "set_parameters", req,
                                                         CALL_TIMEOUT_S).results):
                if not res.successful:
                    refused.append(f"{node}: {p.name}: {res.reason}")
        return refused
