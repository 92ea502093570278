"""One module per `adaptive-pendulum` verb, as ros2cli has one per verb: `HELP`, `add_arguments(parser)`,
`main(args) -> exit code`. cli.py imports only the verb asked for (start-up time)."""

#: The verbs in the order `--help` lists them, with their one-line help.
VERBS = {
    "simulate": "run a scenario offline (no ROS) and write DIR/metrics.json and DIR/bag",
    "excitation": "persistent excitation (50) of a scenario's trajectory for its law",
    "run": "run a scenario through the distributed ROS 2 nodes and write DIR/metrics.json",
    "paper": "the paper's experiments (Figs. 5-8) end to end: runs, the claims of Sections IV-VI, figures (exit 1 "
             "if a claim's result differs from the documented one)",
    "robustness": "the laws under real conditions (noise, saturation, friction, gravity, disturbance) and with the "
                  "robust modifications: findings, tables and figures (doc/robustness.md; exit 1 if a finding differs "
                  "from the documented one)",
    "tune": "per-parameter gains so that every parameter converges at one fast rate: DIR/tuned.yaml (a scenario "
            "file), DIR/tuning.md (before/after)",
    "sweep": "the cartesian product of --grid axes: DIR/results.csv (every metric of every point), DIR/sweep.png; "
             "in-process, on a local Dask cluster or on a running one",
    "analyze": "convergence table (metrics.json) of a bag's run",
    "plot": "the paper's figures (PNG) of a bag's run",
    "compare": "overlay several runs (e.g. the four laws) on one figure",
    "replay": "republish a bag's topics with their recorded timing (publishes /clock)",
    "parameters": "print the nodes' parameters (or topics) as a markdown table",
    "policy": "the SROS2 policy of the graph (config/security/policy.xml for /) in a namespace, to make a keystore "
              "for `run --secure` (doc/secure.md)",
}
