"""`excitation`: (50) of a scenario's trajectory for its law, before running it."""

from __future__ import annotations

import json

from ...core.analysis.excitation import excitation
from ...core.errors import BadInput
from ...core.params.scenario import Scenario
from ...core.sim.experiment import Experiment
from ..options import overrides, scenario_options


def add_arguments(p) -> None:
    scenario_options(p, outputs=False)
    p.add_argument("--from", dest="start", type=float, default=0.0, help="window start t0 in s (default 0)")
    p.add_argument("--to", dest="end", type=float, help="window end t0 + rho in s (default: the duration)")
    p.add_argument("--json", action="store_true", help="print the eigenvalues as JSON")


def main(args) -> int:
    sc = Scenario.load(args.scenario, overrides(args))
    ex = Experiment.from_scenario(sc)
    t0, t1 = args.start, ex.duration if args.end is None else args.end
    if not 0.0 <= t0 < t1 <= ex.duration:
        raise BadInput(f"--from {t0:g} --to {t1:g}: need 0 <= from < to <= the duration {ex.duration:g} s")
    found = excitation(ex, t0, t1)
    if args.json:
        print(json.dumps({"scenario": sc.name, "law": ex.law.name, "window": [t0, t1], "groups": found}, indent=2))
        return 0
    print(f"(50) int W_d^T W_d dt over {t0:g} .. {t1:g} s: {sc.name}, law {ex.law.name}")
    for g in found:
        eig = ", ".join(f"{v:.3g}" for v in g["eigenvalues"])
        missing = g["of"] - g["rank"]
        print(f"  {g['parameters']} [{', '.join(g['labels'])}]: rank {g['rank']} of {g['of']}, eigenvalues [{eig}]: "
              + ("persistently exciting" if not missing else
                 f"not persistently exciting ({missing} direction{'s' if missing > 1 else ''} never excited)"))
    return 0
