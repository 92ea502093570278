"""Who may publish a graph input (#12, #19): the accepted writers of each topic, the others named and counted.

Plain data and decisions (no ROS): the node layer (nodes/integrity.py) takes each message with its publisher GID
and asks the gate; names are fully qualified node names ("/pd_controller").
"""

from __future__ import annotations

from dataclasses import dataclass, field


def full_name(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def expected_name(spec: str, namespace: str) -> str:
    """A contribution_publishers entry as a fully qualified node name (relative: in the plant's namespace)."""
    return spec if spec.startswith("/") else full_name(namespace, spec)


@dataclass
class Gate:
    """Per contribution topic: the accepted writers' GIDs, the other writers seen (by name) and their message counts.

    Plain data and decisions (no ROS): `start` classifies the graph's publishers at sample 0, `check` a message's GID,
    `learn` a GID the graph showed later. Names are fully qualified node names; a second instance of the expected
    node is named `<node> (second instance)`."""

    topics: tuple[str, ...]
    expected: tuple[str, ...]  # the fully qualified expected node of each topic
    allowed: list[set] = field(default_factory=list)
    names: list[dict] = field(default_factory=list)  # per topic: gid -> name of an unexpected writer
    counts: list[dict] = field(default_factory=list)  # per topic: name -> messages ignored
    first_s: list[dict] = field(default_factory=list)  # per topic: name -> sample time first seen

    def __post_init__(self):
        n = len(self.topics)
        self.allowed = [set() for _ in range(n)]
        self.names = [{} for _ in range(n)]
        self.counts = [{} for _ in range(n)]
        self.first_s = [{} for _ in range(n)]

    def start(self, i: int, publishers: list[tuple[bytes, str]]) -> list[str]:
        """The graph's publishers (gid, full node name) on topic i before sample 0: the first of the expected node is
        accepted; returns the names of the others (also recorded), in graph order."""
        found = []
        for gid, name in publishers:
            if name == self.expected[i] and not self.allowed[i]:
                self.allowed[i].add(gid)
            else:
                found.append(self.learn(i, gid, name))
        return found

    def learn(self, i: int, gid: bytes, name: str | None) -> str:
        """Record an unexpected writer of topic i (name None: not in the graph); returns how it is named."""
        if name is None:
            name = f"unknown publisher {gid.hex('.')}"
        elif name == self.expected[i]:
            name = f"{name} (second instance)"
        self.names[i][gid] = name
        return name

    def known(self, i: int, gid: bytes) -> str | None:
        """None for an accepted writer's GID; the name of a writer already seen; '' for a GID never seen."""
        if gid in self.allowed[i]:
            return None
        return self.names[i].get(gid, "")

    def count(self, i: int, name: str, t: float, add: bool = True) -> bool:
        """Count one ignored message (add False: a writer seen in the graph, no message yet); True when the writer is
        new."""
        first = name not in self.counts[i]
        self.counts[i][name] = self.counts[i].get(name, 0) + int(add)
        if first:
            self.first_s[i][name] = t
        return first

    def rename(self, i: int, gid: bytes, name: str) -> None:
        """A writer counted under its GID has been named by the graph."""
        old = self.names[i].get(gid)
        new = self.learn(i, gid, name)
        if old is not None and old != new and old in self.counts[i]:
            self.counts[i][new] = self.counts[i].get(new, 0) + self.counts[i].pop(old)
            self.first_s[i][new] = min(self.first_s[i].get(new, float("inf")), self.first_s[i].pop(old))

    def line(self, i: int, name: str) -> str:
        """The one line a stop says (#12)."""
        node = self.expected[i].rsplit("/", 1)[-1]
        if name.endswith(" (second instance)"):
            return f"a second {node} publishes on {self.topics[i]}"
        return f"unexpected publisher {name} on {self.topics[i]}"

    def summary(self) -> dict:
        """The counts as the end-of-run report carries them: {"pd/effort": {"/intruder": 37}}."""
        return {t: dict(c) for t, c in zip(self.topics, self.counts) if c}

    def first_summary(self) -> dict:
        return {t: dict(f) for t, f in zip(self.topics, self.first_s) if f}
