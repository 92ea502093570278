"""What secure mode costs (#22): the lockstep graph, separate processes with the recorder, with and without DDS
Security, side by side in one invocation.

Three configurations, interleaved inside each repetition (medians of --reps):
  wheels    `adaptive-pendulum run` on the PyPI wheels' Fast DDS and rmw_fastrtps (no security)
  build     the same run on the security-enabled build of scripts/build_secure.sh, security off
  secure    `run --secure KEYSTORE` on that build: every node in its enclave, Enforce, a keystore made by sros2 from
            config/security/policy.xml (RTPS signed, data and discovery encrypted: sros2's default governance)
Ratios: secure / build (the cost of security itself) and secure / wheels (what a user of the wheels pays).

    python bench/secure.py                              # paper_gas_compact, 4 s at 0.1 ms, 3 reps (about 10 min)
    python bench/secure.py --duration 2 --reps 1

Writes bench/secure_results.json and prints a table; needs the build (exits 2 with one line without it).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "test" / "support"))

import secure_env  # noqa: E402
from floor import ros_env  # noqa: E402
from graph import run_graph  # noqa: E402
from run import machine  # noqa: E402

CONFIGS = ("wheels", "build", "secure")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper_gas_compact")
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run (default 4)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--domains", default="160-169", help="ROS_DOMAIN_ID range, one id per run")
    ap.add_argument("--out", default=str(HERE / "secure_results.json"))
    a = ap.parse_args(argv)
    build = secure_env.build_dir()
    if not (build / "BUILD").is_file():
        print(f"bench/secure.py: no security-enabled build at {build} (bash scripts/build_secure.sh)", file=sys.stderr)
        return 2
    lo, hi = (int(v) for v in a.domains.split("-"))
    domains = itertools.cycle(range(lo, hi + 1))
    tmp = Path(tempfile.mkdtemp(prefix="secure_bench_"))
    keystores: dict[int, Path] = {}  # permissions name their domain: one keystore per domain

    def keystore(domain: int) -> Path:
        if domain not in keystores:
            keystores[domain] = secure_env.make_keystore(tmp / f"ks{domain}", ros_env(domain), build)
        return keystores[domain]

    runs: dict[str, list[dict]] = {c: [] for c in CONFIGS}
    for rep in range(a.reps):
        for config in CONFIGS:  # interleaved: a slow phase of the shared machine hits every configuration
            domain = next(domains)
            env = {} if config == "wheels" else secure_env.environment(ros_env(domain), build)
            extra = ["--secure", str(keystore(domain))] if config == "secure" else []
            s = run_graph(a.scenario, a.duration, record=True, composed=False, domain=domain, env=env, extra=extra)
            runs[config].append(s)
            print(f"[secure {time.strftime('%H:%M:%S')}] {config} run {rep + 1}: {s['samples_per_s']:.0f} samples/s, "
                  f"{s['cpu_s_per_sim_s']:.1f} CPU s per sim s", file=sys.stderr, flush=True)
    res = {"machine": machine(), "options": vars(a), "build": (build / "BUILD").read_text(), "configs": {}}
    for config, rs in runs.items():
        res["configs"][config] = {
            "samples_per_s": statistics.median(r["samples_per_s"] for r in rs),
            "runs": [r["samples_per_s"] for r in rs],
            "cpu_s_per_sim_s": statistics.median(r["cpu_s_per_sim_s"] for r in rs),
            "peak_rss_mb": {n: max(r["processes"][n]["peak_rss_mb"] for r in rs) for n in rs[0]["processes"]},
            "final_estimates": rs[-1].get("final_estimates")}
    c = res["configs"]
    res["ratios"] = {"secure/build": c["secure"]["samples_per_s"] / c["build"]["samples_per_s"],
                     "secure/wheels": c["secure"]["samples_per_s"] / c["wheels"]["samples_per_s"],
                     "build/wheels": c["build"]["samples_per_s"] / c["wheels"]["samples_per_s"]}
    Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"{a.scenario}, {a.duration:g} s at the scenario's dt, separate processes + recorder, lockstep; medians of "
          f"{a.reps}\n")
    print("| configuration | samples/s (runs) | CPU s per sim s | peak RSS plant / recorder (MB) |")
    print("|---|---|---|---|")
    for config in CONFIGS:
        x = c[config]
        runs_txt = ", ".join(f"{v:.0f}" for v in x["runs"])
        print(f"| {config} | {x['samples_per_s']:.0f} ({runs_txt}) | {x['cpu_s_per_sim_s']:.1f} | "
              f"{x['peak_rss_mb'].get('pendulum_plant', 0):.0f} / {x['peak_rss_mb'].get('mcap_recorder', 0):.0f} |")
    print("\n" + ", ".join(f"{k} {v:.2f}x" for k, v in res["ratios"].items()))
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
