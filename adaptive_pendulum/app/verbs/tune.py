"""`tune`: per-parameter gains for one fast rate (core/sim/tuner.py): DIR/tuned.yaml, DIR/tuning.md, .json."""

from __future__ import annotations

from ...core.errors import BadInput
from ...core.params.scenario import Scenario
from ...core.sim.experiment import Experiment
from ...core.sim.tuner import tune
from ..options import overrides, scenario_options
from ..output import output_dir, write_json
from ..progress import bar


def add_arguments(p) -> None:
    scenario_options(p)
    p.add_argument("--generations", type=int, default=40, help="refinement generations at most (default 40)")
    p.add_argument("--population", type=int, default=16, help="gain sets simulated per generation (default 16)")
    p.add_argument("--seed", type=int, default=0, help="the refinement's random seed (default 0)")


def main(args) -> int:
    sc = Scenario.load(args.scenario, overrides(args))
    ex = Experiment.from_scenario(sc)
    if args.generations < 0 or args.population < 2:
        raise BadInput("--generations must not be negative and --population at least 2")
    out = output_dir(args.out, f"tune-{sc.name}", args.overwrite)
    progress = bar("tune", "generations", lambda best: f"slowest {best.slowest:.3f} s, spread {best.spread:.2f}")
    result = tune(ex, generations=args.generations, population=args.population, seed=args.seed, progress=progress)
    table = result.table()
    how = " ".join(["--scenario", args.scenario] + [f"-p {p}" for p in args.param or []]
                   + [f"--generations {args.generations} --population {args.population} --seed {args.seed}"])
    header = f"tuned by `adaptive-pendulum tune {how}` ({result.law}, {result.gain_parameter}); before/after:"
    (out / "tuned.yaml").write_text(sc.to_yaml({result.gain_parameter: result.after_gains},
                                               header + "\n" + table.split("\n\n")[1]))
    (out / "tuning.md").write_text(f"# {sc.name}: {header}\n\n{table}\n")
    write_json(out / "tuning.json", result.as_dict())
    print(table)
    print(f"wrote {out / 'tuned.yaml'} (run it: adaptive-pendulum simulate --scenario {out / 'tuned.yaml'}), "
          f"{out / 'tuning.md'}, {out / 'tuning.json'}")
    return 0
