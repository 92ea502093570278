"""The live view's cost on the critical path: `adaptive-pendulum run` (separate processes, recorder on) without and
with `--live`, side by side (interleaved, medians), with no client, with a client subscribed to every channel, and
with a client that subscribes to every channel and then stalls; the live view's CPU per forwarded message.

    .venv/bin/python bench/live.py [--reps 3] [--duration 4] [--scenario paper_gas_compact] [--domains 145-148]

Writes bench/live_results.json (gitignored with results.json) and prints a table. The box is shared: compare ratios.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from floor import ros_env

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test" / "support"))
CLI = [sys.executable, "-m", "adaptive_pendulum"]
CONFIGS = ("off", "live, no client", "live, client", "live, stalled client")


def median(xs):
    xs = sorted(x for x in xs if x is not None)
    return xs[len(xs) // 2] if len(xs) % 2 else (xs[len(xs) // 2 - 1] + xs[len(xs) // 2]) / 2 if xs else None


def one_run(config: str, scenario: str, duration: float, domain: int, max_hz: float = 50.0) -> dict:
    from foxglove_client import FoxgloveClient, port_of

    tmp = Path(tempfile.mkdtemp(prefix="live_"))
    cmd = CLI + ["run", "--scenario", scenario, "--duration", str(duration), "--out", str(tmp / "out")]
    if config != "off":
        cmd += ["--live", "--live-port", "0", "--live-max-hz", str(max_hz)]
    proc = subprocess.Popen(cmd, env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    client = None
    try:
        if config in ("live, client", "live, stalled client"):
            deadline = time.monotonic() + 60
            while port_of("".join(lines)) is None and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            client = FoxgloveClient(port_of("".join(lines)))
            stalled = False
            while proc.poll() is None:  # every channel as it is advertised
                client.subscribe_new()
                if config == "live, stalled client" and not stalled and len(client.subscriptions) >= 10:
                    time.sleep(1.0)
                    client.subscribe_new()
                    client.stall()
                    stalled = True
                time.sleep(0.2)
        proc.wait(timeout=1800)
        reader.join(timeout=5)
        stats = json.loads((tmp / "out" / "run_stats.json").read_text())
    finally:
        if client is not None:
            client.close()
        if proc.poll() is None:
            proc.kill()
        shutil.rmtree(tmp, ignore_errors=True)
    text = "".join(lines)
    m = re.search(r"live_view: forwarded (\d+) messages .*?, (\d+) derived; (\d+) ticks in ([\d.]+) s; CPU ([\d.]+) s",
                  text)
    view = stats["processes"].get("live_view", {})
    graph_cpu = sum(v["cpu_s"] for name, v in stats["processes"].items() if name != "live_view")
    return {"graph_cpu_us_per_sample": graph_cpu / stats["samples"] * 1e6, "samples": stats["samples"],
            "samples_per_s": stats["samples_per_s"], "completed": stats["completed"], "wall_s": stats["wall_s"],
            "cpu_s_per_sim_s": stats["cpu_s_per_sim_s"], "live_view_cpu_s": view.get("cpu_s"),
            "forwarded": int(m.group(1)) if m else None, "derived": int(m.group(2)) if m else None,
            "received": sum(len(v) for v in client.messages.values()) if client else None,
            "exit_code": proc.returncode}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--scenario", default="paper_gas_compact")
    p.add_argument("--domains", default="145-148")
    a = p.parse_args(argv)
    lo, hi = (int(x) for x in a.domains.split("-"))
    domains = itertools.cycle(range(lo, hi + 1))
    runs = {c: [] for c in CONFIGS}
    for rep in range(a.reps):
        for config in CONFIGS:
            r = one_run(config, a.scenario, a.duration, next(domains))
            runs[config].append(r)
            print(f"rep {rep + 1} {config}: {r['samples_per_s']:.0f} samples/s, live_view CPU {r['live_view_cpu_s']}, "
                  f"forwarded {r['forwarded']}", file=sys.stderr, flush=True)
    off = median([r["samples_per_s"] for r in runs["off"]])
    idle_cpu = median([r["live_view_cpu_s"] for r in runs["live, no client"]])
    out = {"scenario": a.scenario, "duration_s": a.duration, "reps": a.reps, "configs": {}}
    for config, rs in runs.items():
        rate = median([r["samples_per_s"] for r in rs])
        c = {"samples_per_s": rate, "runs": [round(r["samples_per_s"]) for r in rs], "ratio_to_off": rate / off,
             "graph_cpu_us_per_sample": median([r["graph_cpu_us_per_sample"] for r in rs]),
             "live_view_cpu_s": median([r["live_view_cpu_s"] for r in rs]),
             "forwarded": median([r["forwarded"] for r in rs]), "derived": median([r["derived"] for r in rs])}
        if c["forwarded"]:
            n = c["forwarded"] + (c["derived"] or 0)
            c["cpu_us_per_forwarded"] = c["live_view_cpu_s"] / n * 1e6
            c["extra_cpu_us_per_forwarded"] = (c["live_view_cpu_s"] - idle_cpu) / n * 1e6
            # what the taps receive: every sample of the 5 per-sample topics and /clock every 10th
            received = rs[0]["samples"] * 5.1
            c["extra_cpu_us_per_received"] = (c["live_view_cpu_s"] - idle_cpu) / received * 1e6
        out["configs"][config] = c
    (ROOT / "bench" / "live_results.json").write_text(json.dumps(out, indent=2))
    print("| configuration | samples/s (median; runs) | vs off | graph CPU per sample | live_view CPU s | "
          "forwarded + derived | live_view CPU per forwarded message (total / above idle) | per sample received |")
    print("|---|---|---|---|---|---|---|---|")
    for config, c in out["configs"].items():
        per = (f"{c['cpu_us_per_forwarded']:.0f} / {c['extra_cpu_us_per_forwarded']:.0f} us"
               if c.get("cpu_us_per_forwarded") else "")
        fwd = f"{c['forwarded']:.0f} + {c['derived']:.0f}" if c["forwarded"] is not None else ""
        cpu = f"{c['live_view_cpu_s']:.2f}" if c["live_view_cpu_s"] is not None else ""
        rx = f"{c['extra_cpu_us_per_received']:.1f} us" if c.get("extra_cpu_us_per_received") else ""
        print(f"| {config} | {c['samples_per_s']:.0f} ({', '.join(map(str, c['runs']))}) | "
              f"{c['ratio_to_off']:.3f} | {c['graph_cpu_us_per_sample']:.0f} us | {cpu} | {fwd} | {per} | {rx} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
