"""The graph as a distributed control system (issue 11.6), measured side by side in one run.

  realtime  `run --sync realtime` (separate processes, recorder on, paper_gas_compact) at each --rates rate for
            --seconds, interleaved with the bare rclpy floor at the same rate (bench/rt_floor.py): late and
            missed contributions, loop latency p50/p99/max, release jitter p99/max, CPU per process, and the
            same graph composed (`run --composed`: every node in one process, recorder on); then the
            --search rates (shorter runs) for the highest rate with fewer than 0.1 % late, run for --seconds.
  across    lockstep (dt 1 ms) on two hosts (network namespaces, veth, nftables loss; test/support/netns_harness.py)
            with the project's Fast DDS profile at each --losses % against the same run on loopback: samples/s
            and their ratio, and whether the estimates equal the offline run's.

    python bench/distributed.py --parts realtime,across --seconds 60          # about 15 minutes
    python bench/distributed.py --parts across --duration 4 --reps 3

Writes bench/distributed_results.json (gitignored) and prints markdown tables. The box has 2 shared cores:
compare figures of one invocation, not across invocations.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test" / "support"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rt_floor  # noqa: E402

SCENARIO = ["--scenario", "paper_gas_compact"]
PROFILE = ROOT / "config" / "fastdds_lossy.xml"
A_NODES = "trajectory_generator,pendulum_plant,mcap_recorder"
B_NODES = "pd_controller,feedforward_controller"


def _env(domain: int, **extra) -> dict:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "PYTHONPATH": str(ROOT), **extra}


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "adaptive_pendulum", *args]


def graph_realtime(rate: float, seconds: float, domain: int, composed: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        p = subprocess.run(_cli("run", *SCENARIO, "-p", f"dt:={1.0 / rate!r}", "--sync", "realtime", "--duration",
                                str(seconds), "--out", str(out), "--quiet", *(["--composed"] if composed else [])),
                           env=_env(domain), cwd=ROOT,
                           capture_output=True, text=True, timeout=seconds * 3 + 180)
        if not (out / "run_stats.json").is_file():
            return {"rate_hz": rate, "error": (p.stderr or p.stdout).strip().splitlines()[-1:]}
        stats = json.loads((out / "run_stats.json").read_text())
    t = stats["timing"]
    late = sum(t["late"].values())
    return {"rate_hz": rate, "ticks": t["ticks"], "late": t["late"], "missed": t["missed"],
            "late_fraction": late / (len(t["late"]) * max(t["ticks"], 1)), "latency_s": t["latency_s"],
            "jitter_s": t["jitter_s"], "age_max": t.get("age_max"), "wall_s": stats["wall_s"],
            "exit_code": p.returncode, "state": stats.get("state"), "diverged_at_s": stats.get("diverged_at_s"),
            "cpu_s_per_process": {k: v["cpu_s"] for k, v in stats["processes"].items()}}


def part_realtime(a, domains) -> dict:
    res = {"pairs": [], "search": [], "best": None}
    for rate in a.rates:
        g = graph_realtime(rate, a.seconds, next(domains))
        f = rt_floor.run(rate, a.seconds, _env(next(domains)))
        c = graph_realtime(rate, a.seconds, next(domains), composed=True)
        res["pairs"].append({"graph": g, "floor": f, "composed": c})
        print(f"realtime {rate:g} Hz: graph late {g.get('late_fraction', float('nan')):.4%}, "
              f"floor {f['late_fraction']:.4%}", file=sys.stderr, flush=True)
    best = None
    for rate in sorted(a.search, reverse=True):
        g = graph_realtime(rate, a.search_seconds, next(domains))
        res["search"].append(g)
        print(f"search {rate:g} Hz ({a.search_seconds:g} s): late {g.get('late_fraction', float('nan')):.4%}",
              file=sys.stderr, flush=True)
        if g.get("late_fraction", 1.0) < 1e-3:
            best = rate
            break
    if best is not None:
        g = graph_realtime(best, a.seconds, next(domains))
        f = rt_floor.run(best, a.seconds, _env(next(domains)))
        res["best"] = {"graph": g, "floor": f}
    return res


def lockstep(duration: float, domain: int, hosts=None, loss: float = 0.0) -> dict:
    """One lockstep run at dt 1 ms: on loopback (hosts None) or across the two namespaces."""
    args = ["run", *SCENARIO, "-p", "dt:=0.001", "--duration", str(duration), "--quiet"]
    with tempfile.TemporaryDirectory() as tmp:
        if hosts is None:
            p = subprocess.run(_cli(*args, "--out", f"{tmp}/A"), env=_env(domain), cwd=ROOT, capture_output=True,
                               text=True, timeout=duration * 400 + 120)
            codes = [p.returncode]
        else:
            if loss:
                hosts.loss(loss)
            env = _env(domain, FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE))
            procs = [subprocess.Popen(hosts.command(h, _cli(*args, "--nodes", nodes, "--out", f"{tmp}/{h}")),
                                      env={**env, "ROS_STATIC_PEERS": hosts.addr[peer]}, cwd=ROOT,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                     for h, nodes, peer in (("B", B_NODES, "A"), ("A", A_NODES, "B"))]
            codes = [p.wait(timeout=duration * 400 + 120) for p in procs]
            if loss:
                subprocess.run(hosts.command("A", ["nft", "delete", "table", "netdev", "aploss"]), capture_output=True)
                subprocess.run(hosts.command("B", ["nft", "delete", "table", "netdev", "aploss"]), capture_output=True)
        if any(codes):
            return {"loss": loss, "error": f"exit codes {codes}"}
        stats = json.loads(Path(f"{tmp}/A/run_stats.json").read_text())
        metrics = json.loads(Path(f"{tmp}/A/metrics.json").read_text())
    return {"loss": loss, "samples_per_s": stats["samples_per_s"], "wall_s": stats["wall_s"],
            "final": {k: v["final"] for k, v in metrics["parameters"].items()}}


def part_across(a, domains) -> dict:
    from netns_harness import Hosts, unavailable

    why = unavailable()
    if why:
        return {"skipped": why}
    sim_dir = Path(tempfile.mkdtemp()) / "sim"
    subprocess.run(_cli("simulate", *SCENARIO, "-p", "dt:=0.001", "--duration", str(a.duration), "--out",
                        str(sim_dir), "--no-bag"), cwd=ROOT, capture_output=True, text=True, check=True)
    metrics = json.loads((sim_dir / "metrics.json").read_text())
    runs = {"offline": {k: v["final"] for k, v in metrics["parameters"].items()},
            "loopback": [], **{f"{x:g}%": [] for x in a.losses}}
    for rep in range(a.reps):
        runs["loopback"].append(lockstep(a.duration, next(domains)))
        for i, x in enumerate(a.losses):
            with Hosts(100 + rep * 10 + i) as h:
                runs[f"{x:g}%"].append(lockstep(a.duration, next(domains), h, x))
        print(f"across rep {rep + 1}: " + ", ".join(f"{k} {v[-1].get('samples_per_s', v[-1].get('error'))}"
                                                     for k, v in runs.items() if k != "offline"),
              file=sys.stderr, flush=True)
    return runs


def _med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def report(res: dict) -> str:
    lines = []
    rt = res.get("realtime")
    if rt:
        lines += ["| rate | side | late % (pd / ff) | missed (pd / ff) | latency p50 / p99 / max (ms) "
                  "| jitter p99 / max (ms) | CPU s per s (per process) |", "|---|---|---|---|---|---|---|"]
        pairs = rt["pairs"] + ([rt["best"]] if rt.get("best") else [])
        for pair in pairs:
            for side in ("graph", "floor", "composed"):
                r = pair.get(side)
                if r is None:
                    continue
                if "error" in r:
                    lines.append(f"| {r['rate_hz']:g} Hz | {side} | failed: {r['error']} |||||")
                    continue
                n = r["ticks"]
                late = " / ".join(f"{100 * v / n:.3f}" for v in r["late"].values())
                missed = " / ".join(str(v) for v in r.get("missed", {}).values()) or "-"
                lat = " / ".join(f"{1e3 * r['latency_s'][q]:.2f}" for q in ("p50", "p99", "max"))
                jit = " / ".join(f"{1e3 * r['jitter_s'][q]:.2f}" for q in ("p99", "max"))
                wall = n / r["rate_hz"]  # realtime: simulated = wall seconds (graph CPU includes its start-up)
                cpu = ", ".join(f"{k.split('/')[0]} {v / wall:.2f}" for k, v in r["cpu_s_per_process"].items())
                how = "" if r.get("state") in (None, "complete") else f" ({r['state']}, exit {r.get('exit_code')})"
                lines.append(f"| {r['rate_hz']:g} Hz | {side}{how} | {late} ({100 * r['late_fraction']:.3f} all) | "
                             f"{missed} | {lat} | {jit} | {cpu} |")
            f = pair["floor"]
            for side in ("graph", "composed"):
                g = pair.get(side)
                if g is not None and "error" not in g:
                    ratio = (f"{g['late_fraction'] / f['late_fraction']:.2f}x" if f["late_fraction"] else
                             f"{g['late_fraction']:.2%} vs 0")
                    lines.append(f"| | {side} / floor | {ratio}"
                                 f" | | p99 {g['latency_s']['p99'] / f['latency_s']['p99']:.2f}x | | |")
        for s in rt["search"]:
            lines.append(f"search {s['rate_hz']:g} Hz: " + (f"late {100 * s['late_fraction']:.3f} %" if "error" not in s
                                                           else f"failed {s['error']}"))
    ac = res.get("across")
    if ac and "skipped" not in ac:
        base = _med([r.get("samples_per_s") for r in ac["loopback"]])
        lines += ["", "| link | samples/s (median) | runs | vs loopback | final estimates equal the offline run's |",
                  "|---|---|---|---|---|"]
        ref = ac["offline"]
        for k, rs in ((k, v) for k, v in ac.items() if k != "offline"):
            sps = _med([r.get("samples_per_s") for r in rs])
            same = all(r.get("final") == ref for r in rs)
            lines.append(f"| {k} | {sps} | {', '.join(str(r.get('samples_per_s', r.get('error'))) for r in rs)} | "
                         f"{(sps / base) if sps and base else float('nan'):.2f}x | {same} |")
    elif ac:
        lines.append(f"across: skipped ({ac['skipped']})")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parts", default="realtime,across")
    ap.add_argument("--rates", type=lambda s: [float(x) for x in s.split(",")], default=[1000.0, 2000.0])
    ap.add_argument("--seconds", type=float, default=60.0, help="each realtime run (simulated = wall seconds)")
    ap.add_argument("--search", type=lambda s: [float(x) for x in s.split(",")], default=[800.0, 500.0, 250.0, 100.0])
    ap.add_argument("--search-seconds", type=float, default=20.0)
    ap.add_argument("--losses", type=lambda s: [float(x) for x in s.split(",")], default=[0.0, 1.0, 5.0])
    ap.add_argument("--duration", type=float, default=4.0, help="each lockstep run, simulated s at 1 ms")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--domains", default="140-149")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.domains.split("-"))

    def cycle():
        while True:
            yield from range(lo, hi + 1)
    domains = cycle()
    res = {"started": time.strftime("%Y-%m-%d %H:%M:%S"), "load_before": os.getloadavg()}
    parts = a.parts.split(",")
    if "realtime" in parts:
        res["realtime"] = part_realtime(a, domains)
    if "across" in parts:
        res["across"] = part_across(a, domains)
    res["load_after"] = os.getloadavg()
    (Path(__file__).parent / "distributed_results.json").write_text(json.dumps(res, indent=1))
    print(report(res))
    print(f"load average before {res['load_before'][0]:.2f}, after {res['load_after'][0]:.2f}")


if __name__ == "__main__":
    main()
