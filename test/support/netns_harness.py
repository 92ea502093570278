"""Two hosts on one machine: network namespaces joined by a veth pair, made and removed by the test (root needed).

Host A is 10.231.N.1, host B 10.231.N.2. Packet loss is nftables' `numgen random` drop on each veth end's egress
(both directions); a link cut is `ip link set ... down` for a while. Nothing is routed outside the pair.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time


def _run(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def unavailable() -> str | None:
    """Why namespaces cannot be made here (None when they can). Installs nftables from Debian if it is missing."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "no `ip` (iproute2)"
    if shutil.which("nft") is None and shutil.which("apt-get"):
        subprocess.run(["apt-get", "install", "-y", "-q", "nftables"], capture_output=True, timeout=300)
    if shutil.which("nft") is None:
        return "no `nft` (nftables) and it could not be installed"
    probe = f"approbe{os.getpid() % 10000}"
    try:
        _run("ip", "netns", "add", probe)
        _run("ip", "netns", "del", probe)
    except (subprocess.CalledProcessError, OSError) as exc:
        return f"cannot make a network namespace: {getattr(exc, 'stderr', exc)}".strip()
    return None


class Hosts:
    def __init__(self, tag: int):
        self.tag = tag % 200
        self.ns = {"A": f"ap{self.tag}a", "B": f"ap{self.tag}b"}
        self.dev = {"A": f"ap{self.tag}va", "B": f"ap{self.tag}vb"}
        self.addr = {"A": f"10.231.{self.tag}.1", "B": f"10.231.{self.tag}.2"}

    def __enter__(self) -> "Hosts":
        for ns in self.ns.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)  # a leftover of a killed test
            _run("ip", "netns", "add", ns)
        _run("ip", "link", "add", self.dev["A"], "netns", self.ns["A"], "type", "veth", "peer", "name", self.dev["B"],
             "netns", self.ns["B"])
        for h in "AB":
            _run("ip", "-n", self.ns[h], "addr", "add", f"{self.addr[h]}/24", "dev", self.dev[h])
            _run("ip", "-n", self.ns[h], "link", "set", "lo", "up")
            _run("ip", "-n", self.ns[h], "link", "set", self.dev[h], "up")
            # DDS discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET) multicasts: a host on a LAN has a default route
            # for it; these namespaces have none, so the multicast range goes to the link
            _run("ip", "-n", self.ns[h], "route", "add", "224.0.0.0/4", "dev", self.dev[h])
        return self

    def __exit__(self, *exc) -> None:
        for ns in self.ns.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def loss(self, percent: float) -> None:
        """Drop `percent` % of the packets leaving each end (nftables, netdev egress)."""
        for h in "AB":
            rules = (f"table netdev aploss {{\n  chain egress {{\n    type filter hook egress device {self.dev[h]} "
                     f"priority 0;\n    numgen random mod 1000 < {int(round(percent * 10))} drop\n  }}\n}}\n")
            subprocess.run(["ip", "netns", "exec", self.ns[h], "nft", "-f", "-"], input=rules, check=True,
                           capture_output=True, text=True)

    def cut(self, at_s: float, seconds: float) -> threading.Thread:
        """Take the link down at `at_s` s from now for `seconds` s (in a thread)."""
        def go():
            time.sleep(at_s)
            _run("ip", "-n", self.ns["A"], "link", "set", self.dev["A"], "down")
            time.sleep(seconds)
            _run("ip", "-n", self.ns["A"], "link", "set", self.dev["A"], "up")
        t = threading.Thread(target=go, daemon=True)
        t.start()
        return t

    def command(self, host: str, cmd: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host], *cmd]
