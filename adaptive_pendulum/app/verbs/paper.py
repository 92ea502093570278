"""`paper`: Figs. 5-8 end to end: every paper scenario, then the claims table, metrics, bags and figures."""

from __future__ import annotations

import argparse
import json
import sys

from ...bag.analysis import load
from ...bag.plots import plot_compare, plot_run
from ...paper import claims
from ..options import output_options
from ..output import output_dir, write_json
from ...core.params.scenario import Scenario
from ..bringup import Bringup
from ..options import overrides
from . import simulate


def add_arguments(p) -> None:
    output_options(p)
    p.add_argument("--offline", action="store_true",
                   help="the offline core instead of the node graph (seconds, not minutes)")
    p.add_argument("--composed", action="store_true", help="the node graph in one process (faster)")
    p.add_argument("--duration", type=float, help="simulated seconds per scenario (default: 12)")
    p.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE", help="a parameter for every scenario")
    p.add_argument("--scenarios", nargs="+", help="a subset of the paper scenarios")


def main(args) -> int:
    root = output_dir(args.out, "paper", args.overwrite)
    names = args.scenarios or claims.PAPER_SCENARIOS
    outs = {name: output_dir(str(root / name), name, overwrite=True) for name in names}
    if args.offline:
        for i, name in enumerate(names):
            print(f"== [{i + 1}/{len(names)}] {name}", file=sys.stderr, flush=True)
            sub = argparse.Namespace(scenario=name, duration=args.duration, param=args.param, no_bag=False)
            code = simulate.main(sub, outs[name])
            if code != 0:
                print(f"adaptive-pendulum paper: {name} failed (exit code {code})", file=sys.stderr)
                return code
    else:  # one graph for every experiment (#25): the processes start once
        over = overrides(args)
        plan = [(Scenario.load(name, over), outs[name]) for name in names]
        print(f"== {len(plan)} experiments on one graph: {', '.join(names)}", file=sys.stderr, flush=True)
        codes = Bringup(plan[0][0], plan[0][1], composed=args.composed).run_many(plan)
        failed = next(((n, c) for n, c in zip(names, codes) if c != 0), None)
        if failed or len(codes) < len(plan):
            name, code = failed or (names[len(codes)], 1)
            print(f"adaptive-pendulum paper: {name} failed (exit code {code})", file=sys.stderr)
            return code
    results = {name: json.loads((outs[name] / "metrics.json").read_text()) for name in names}
    needs = float(claims.LAST.split("-")[1])  # the claims read the errors in the 10-12 s window of each run
    if args.duration is not None and args.duration < needs:
        print(f"== the claims are not checked: they need {needs:g} s per scenario (--duration {args.duration:g})",
              file=sys.stderr, flush=True)
        found = []
    else:
        found = claims.check(results)
    if set(results) == set(claims.PAPER_SCENARIOS) and not args.duration and not args.param:
        print("== the claims that need further runs (offline core)", file=sys.stderr, flush=True)
        found += claims.check_more()
    text = claims.table(found)
    (root / "claims.md").write_text(text + "\n")
    write_json(root / "claims.json", [c.as_dict() for c in found])
    runs = {n: load(root / n / "bag") for n in results}
    figures = [f for n, r in runs.items() for f in plot_run(r, root / n / "figures")]
    laws = [runs[n] for n in claims.PAPER_SCENARIOS[:4] if n in runs]
    if len(laws) > 1:
        figures += plot_compare(laws, root / "figures")
    print(text)
    changed = [c.id for c in found if c.holds is not None and c.documented is not None and c.holds != c.documented]
    held = sum(c.holds is True for c in found)
    print(f"{held} of {len(found)} claims hold, {sum(c.holds is False for c in found)} do not (findings: doc/claims.md)"
          + (f"; DIFFERENT FROM THE DOCUMENTED RESULT: {', '.join(changed)}" if changed else ""))
    print(f"wrote {root}/claims.md, metrics, bags and {len(figures)} figures under {root}")
    return 1 if changed else 0
