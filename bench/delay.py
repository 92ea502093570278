"""Delay compensation (issue 11.4): every law at dt = 1 ms, lockstep and realtime, ff_lead 0 and 0.5, against
the 0.1 ms run.

Lockstep rows come from the offline core (`simulate`), which the lockstep graph equals bit for bit
(test/test_graph.py); realtime rows from `run --sync realtime` (separate processes, recorder on), 12 s of wall
time each. Per row: whether the run converged (no divergence, every physical parameter within 2 % at 12 s), I1's
2 % settling time, the final errors of I1, I2, b, k, and for realtime the late fraction.

    python bench/delay.py                       # about 5 minutes; prints a markdown table
    python bench/delay.py --laws craig --no-realtime
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAWS = {"craig": "paper_craig", "gas_compact": "paper_gas_compact", "gas_neural": "paper_gas_neural",
        "delta": "paper_delta"}
PARAMS = ("I1", "I2", "b", "k")


def one(scenario: str, dt: float, lead: float, mode: str, domain: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r"
        over = ["-p", f"dt:={dt!r}", "-p", f"ff_lead:={lead!r}"]
        if mode == "offline":
            cmd = ["simulate", "--scenario", scenario, *over, "--out", str(out), "--no-bag"]
        else:
            cmd = ["run", "--scenario", scenario, *over, "--sync", "realtime", "--out", str(out), "--quiet"]
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "PYTHONPATH": str(ROOT)}
        p = subprocess.run([sys.executable, "-m", "adaptive_pendulum", *cmd], env=env, cwd=ROOT,
                           capture_output=True, text=True, timeout=600)
        if not (out / "metrics.json").is_file():
            return {"error": (p.stderr or p.stdout).strip().splitlines()[-1:]}
        m = json.loads((out / "metrics.json").read_text())
    par = m["parameters"]
    final = {n: par[n]["rel_error"].get("12.0") for n in PARAMS}
    row = {"diverged_at_s": m["diverged_at_s"], "I1_settle_2pct_s": par["I1"]["settle_2pct_s"], "final": final,
           "converged": m["diverged_at_s"] is None and all(v is not None and abs(v) < 0.02 for v in final.values())}
    t = m.get("timing")
    if t and t.get("sync") == "realtime":
        row["late_fraction"] = sum(t["late"].values()) / (len(t["late"]) * max(t["ticks"], 1))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--no-realtime", action="store_true")
    ap.add_argument("--domain", type=int, default=150)
    a = ap.parse_args()
    rows = []
    for law in a.laws.split(","):
        sc = LAWS[law]
        cases = [("0.1 ms", 1e-4, 0.0, "offline"), ("1 ms lockstep", 1e-3, 0.0, "offline"),
                 ("1 ms lockstep", 1e-3, 0.5, "offline")]
        if not a.no_realtime:
            cases += [("1 ms realtime", 1e-3, 0.0, "run"), ("1 ms realtime", 1e-3, 0.5, "run")]
        for label, dt, lead, mode in cases:
            r = one(sc, dt, lead, mode, a.domain)
            rows.append({"law": law, "case": label, "ff_lead": lead, **r})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    (Path(__file__).parent / "delay_results.json").write_text(json.dumps(rows, indent=1))
    print("| law | dt, sync | ff_lead | converges | I1 2 % settle (s) | final error I1 / I2 / b / k (%) | late % |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['law']} | {r['case']} | {r['ff_lead']:g} | failed: {r['error']} | | | |")
            continue
        div = r["diverged_at_s"]
        conv = f"diverges at {div:.2f} s" if div is not None else ("yes" if r["converged"] else "no (biased)")
        settle = "never" if r["I1_settle_2pct_s"] is None else f"{r['I1_settle_2pct_s']:.2f}"
        fin = " / ".join("-" if v is None else f"{100 * v:+.3f}" for v in r["final"].values())
        late = f"{100 * r['late_fraction']:.2f}" if "late_fraction" in r else ""
        print(f"| {r['law']} | {r['case']} | {r['ff_lead']:g} | {conv} | {settle} | {fin} | {late} |")


if __name__ == "__main__":
    main()
