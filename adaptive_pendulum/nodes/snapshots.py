"""The recorder's parameter snapshots: each graph node's parameters asked for once it is up (ListParameters, then
GetParameters; asked again when a reply does not come within SNAPSHOT_TIMEOUT_S, as across a lossy link), and
stored in the bag as one ParameterEvent per node. A set that lands while a node's snapshot is pending wins over the
reply's value."""

from __future__ import annotations

from rcl_interfaces.srv import GetParameters, ListParameters

from ..bag.params import apply_event, python_value

SNAPSHOT_TIMEOUT_S = 2.0  # a parameter service call not answered within this is asked again


class Snapshots:
    def __init__(self, node, wanted: set[str]):
        self.node = node  # the recorder: store_parameters(fqn, values), writer
        self.wanted = set(wanted)  # node names still to snapshot
        self.state: dict[str, tuple[str, float]] = {}  # node fqn -> (state, since)
        self.seen_while_asking: dict[str, dict] = {}  # node fqn -> parameters set while its snapshot is pending
        # node fqn -> its ListParameters client, kept until answered: one made and destroyed at every poll while the
        # service is not matched yet crashed the secure Fast DDS 2.14.5 (destroyed during the key exchange, #22)
        self.listing: dict[str, object] = {}

    def note(self, event) -> None:
        """A ParameterEvent on /parameter_events."""
        if event.node in self.seen_while_asking:
            apply_event(self.seen_while_asking, event)

    def poll(self, now: float) -> None:
        if not self.wanted:
            return
        node = self.node
        ns = node.get_namespace().rstrip("/")
        up = {f"{n_ns.rstrip('/')}/{n}" for n, n_ns in node.get_node_names_and_namespaces()}
        for name in list(self.wanted):
            fqn = f"{ns}/{name}"
            state = self.state.get(fqn)
            if state is not None and (state[0] == "done" or now - state[1] < SNAPSHOT_TIMEOUT_S):
                continue
            if fqn not in up:
                continue
            cli = self.listing.get(fqn) or node.create_client(ListParameters, f"{fqn}/list_parameters")
            self.listing[fqn] = cli
            if not cli.service_is_ready():
                continue
            self.state[fqn] = ("listing", now)
            self.seen_while_asking.setdefault(fqn, {})
            fut = cli.call_async(ListParameters.Request(depth=0))
            fut.add_done_callback(lambda f, fqn=fqn, cli=cli, at=now: self._on_list(fqn, cli, f, at))

    def _current(self, fqn: str, at: float) -> bool:
        """Whether a reply belongs to the latest request for fqn (a retried one supersedes it)."""
        state = self.state.get(fqn)
        return state is not None and state[0] != "done" and state[1] == at

    def _on_list(self, fqn: str, cli, fut, at: float) -> None:
        if not self._current(fqn, at) or fut.result() is None:
            return  # superseded: the client stays for the latest request
        if self.listing.pop(fqn, None) is cli:
            self.node.destroy_client(cli)
        names = list(fut.result().result.names)
        get = self.node.create_client(GetParameters, f"{fqn}/get_parameters")
        f2 = get.call_async(GetParameters.Request(names=names))
        f2.add_done_callback(lambda f, fqn=fqn, get=get, names=names: self._on_get(fqn, get, names, f, at))

    def _on_get(self, fqn: str, cli, names: list[str], fut, at: float) -> None:
        self.node.destroy_client(cli)
        res = fut.result()
        if not self._current(fqn, at) or res is None or self.node.writer.closed:
            return  # superseded, or asked again at the next round
        values = {n: python_value(v) for n, v in zip(names, res.values)}
        values.update(self.seen_while_asking.pop(fqn, {}))  # sets that crossed the reply (note)
        self.node.store_parameters(fqn, values)
        self.state[fqn] = ("done", at)
        self.wanted.discard(fqn.rsplit("/", 1)[-1])
