"""Every command the docs show (#21): each `bash` block of README.md and doc/*.md, line by line. Each
`adaptive-pendulum` command parses with the CLI's own parser and names scenarios that exist; the offline ones
(simulate, excitation, parameters, and plot or analyze of the bags those wrote) run as written, page by page, in a
scratch directory, and end with exit 0. Each `ros2 run|launch|param|lifecycle` line names an executable, a launch
argument, a node and a parameter the package has. Each of the others (a graph `run`, `paper`, `tune`, `sweep`,
`robustness`, `replay`, the build scripts) names the test that starts it (ELSEWHERE)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from adaptive_pendulum import graph
from adaptive_pendulum.app.cli import build_parser
from adaptive_pendulum.core.params.scenario import resolve
from adaptive_pendulum.core.params.table import SPECS

pytestmark = pytest.mark.unit  # no ROS node: the parser, the package's names and the offline core

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "doc").glob("*.md"))
CLI = re.compile(r"^(?:\$A|(?:\.venv/bin/)?adaptive-pendulum)\s")
#: Offline verbs a page's commands run as written (a few seconds each); the others are parsed here and started by
#: their own tests.
RUN = {"simulate", "excitation", "parameters", "plot", "analyze", "paper --offline"}
LAUNCH_FILE = (ROOT / "launch" / "experiment.launch.py").read_text()


def commands(page: Path) -> list[str]:
    """The page's shell commands: each line of its bash blocks, continuations joined, comments and prompts out."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(), re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                out.append(line)
    return out


def plain(line: str) -> str:
    """The line without the docs' optional parts ([...])."""
    return re.sub(r"\s\[[^\]]*\]", "", line)


def dollar_a(line: str) -> str:
    """The line with the CLI written as the pages' $A."""
    return CLI.sub("$A ", line, count=1)


def words(line: str) -> list[str]:
    """The line as the shell splits it, with its comment and its optional parts out."""
    return shlex.split(plain(line), comments=True)


def cli_lines() -> list[tuple[str, list[str]]]:
    return [(f"{p.relative_to(ROOT)}: {line}", words(line)[1:]) for p in PAGES for line in commands(p)
            if CLI.match(line)]


def test_the_docs_show_commands_of_every_kind():
    every = [line for p in PAGES for line in commands(p)]
    assert len(cli_lines()) >= 40 and sum(line.startswith("ros2 ") for line in every) >= 15, len(every)


@pytest.mark.parametrize("where,argv", cli_lines(), ids=[w.split(":")[0] for w, _ in cli_lines()])
def test_every_cli_command_of_the_docs_parses_and_names_scenarios_that_exist(where, argv):
    try:
        args = build_parser(argv).parse_args(argv)
    except SystemExit:
        pytest.fail(f"{where}: the CLI does not take it")
    scenario = getattr(args, "scenario", None)
    if scenario and not scenario.startswith(("./", "runs/")):
        resolve(scenario)  # a name in config/: BadInput if none


def ros2_lines() -> list[tuple[str, list[str]]]:
    env = {"P": "config/paper_gas_compact.yaml", "HOME": "~"}
    return [(f"{p.relative_to(ROOT)}: {line}", words(re.sub(r"\$(\w+)", lambda m: env.get(m[1], m[0]), line)))
            for p in PAGES for line in commands(p) if line.startswith("ros2 ")]


@pytest.mark.parametrize("where,argv", ros2_lines(), ids=[w.split(":")[0] for w, _ in ros2_lines()])
def test_every_ros2_command_of_the_docs_names_what_the_package_has(where, argv):
    verb = argv[1]
    assert verb in {"run", "launch", "param", "lifecycle", "bag", "pkg", "security"}, where
    if verb in ("run", "launch"):
        assert argv[2] == "adaptive_pendulum", where
    if verb == "run":
        assert argv[3] in graph.NODES, f"{where}: no executable {argv[3]}"
        params = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
        for name in (params[i + 1].split(":=", 1)[0] for i, a in enumerate(params) if a == "-p"):
            assert name == "use_sim_time" or any(s.name == name and argv[3] in s.nodes for s in SPECS), \
                f"{where}: {argv[3]} has no parameter {name}"
    if verb == "launch":
        assert argv[3] == "experiment.launch.py", where
        for arg in (a.split(":=")[0] for a in argv[4:] if ":=" in a):
            assert f'DeclareLaunchArgument("{arg}"' in LAUNCH_FILE, f"{where}: the launch file has no argument {arg}"
    if verb == "param":
        node, name = argv[3].strip("/"), argv[4]
        assert any(s.name == name and node in s.nodes for s in SPECS), f"{where}: {node} has no parameter {name}"
    if verb == "lifecycle":
        assert argv[3].strip("/") in graph.NODES, where
        assert argv[2] == "get" or argv[4] in {"configure", "activate", "deactivate", "cleanup", "shutdown"}, where


def runnable(page: Path) -> list[str]:
    """The page's offline commands as its shell runs them ($A the CLI, optional parts left out); a plot or analyze
    only of a bag one of them wrote (the others read a graph run's bag: ELSEWHERE names the tests that run those)."""
    out, wrote = [], []
    for line in commands(page):
        argv = words(line)
        if not CLI.match(line) or not (argv[1] in RUN or f"{argv[1]} --offline" in RUN and "--offline" in argv):
            continue
        if "--scenario" in argv and argv[argv.index("--scenario") + 1].startswith(("./", "runs/")):
            continue  # a file of the user's, or one `tune` wrote (test_tune_sweep)
        if argv[1] == "simulate":
            scenario = argv[argv.index("--scenario") + 1]
            wrote.append(argv[argv.index("--out") + 1] if "--out" in argv else f"runs/{scenario}-")
        if argv[1] in ("plot", "analyze") and not any(argv[2].startswith(w) for w in wrote):
            continue
        out.append(dollar_a(plain(line)))
    return out


def plan() -> dict[Path, list[str]]:
    """What each page runs: its offline commands, less those an earlier page ran already (a simulate stays: a plot
    after it on the page reads its bag)."""
    seen, out = set(), {}
    for page in PAGES:
        lines = [line for line in runnable(page) if words(line)[1] == "simulate" or tuple(words(line)) not in seen]
        seen |= {tuple(words(line)) for line in lines}
        if lines:
            out[page] = lines
    return out


@pytest.mark.slow
@pytest.mark.parametrize("page", list(plan()), ids=lambda p: p.name)
def test_the_offline_commands_of_each_page_run_as_written(page, ros_env, tmp_path):
    script = "set -e\n" + "\n".join(plan()[page]) + "\n"
    env = {**ros_env, "A": f"{sys.executable} -m adaptive_pendulum", "MPLBACKEND": "Agg"}
    r = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, f"{page.name}: exit {r.returncode}\n{script}\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    for out in re.findall(r"--out (\S+)", script):  # each command wrote what it was asked to
        assert (tmp_path / out).is_dir() and any((tmp_path / out).iterdir()), f"{page.name}: nothing in {out}"


#: Where the docs' other commands are run: (the line, as a pattern; the test (under test/) that starts it; a word of
#: that test's that says so). A command the docs gain that matches none fails here until a test runs it.
ELSEWHERE = [
    (r"^\$A run .*--live|^\S*adaptive-pendulum (run|replay) .*--live", "test_live_view.py", '"--live"'),
    (r"adaptive-pendulum run .*--secure", "test_secure.py", '"--secure"'),
    (r"^\$A run --sync realtime", "test_realtime.py", '"realtime"'),
    (r"run .*--nodes", "test_across_hosts.py", '"--nodes"'),
    (r"^\$A run .*--composed", "test_bringup.py", '"--composed"'),
    (r"^\$A run ", "test_bringup.py", '"run"'),
    (r"^\$A paper --out", "test_bringup.py", '"paper"'),
    (r"^\$A (analyze|plot|compare) runs/(craig|paper)", "test_bag_offline.py", '"compare"'),
    (r"^\$A replay ", "test_bag_graph.py", '"replay"'),
    (r"^\$A (tune|simulate --scenario runs/tune)", "test_tune_sweep.py", '"tune"'),
    (r"sweep ", "test_tune_sweep.py", '"sweep"'),
    (r"^dask (scheduler|worker)", "test_tune_sweep.py", "_dask("),
    (r"robustness ", "test_robustness.py", '"robustness"'),
    (r"^\$A excitation --scenario \./", "test_scenarios_doc.py", "excitation("),
    (r"^\$A policy", "test_secure.py", 'cli(["policy"'),
    (r"^ros2 (run|param|pkg)", "test_by_hand.py", "ros2 run adaptive_pendulum"),
    (r"^ros2 launch", "test_launch.py", '"ros2", "launch"'),
    (r"^ros2 lifecycle", "test_lifecycle.py", "lifecycle"),
    (r"^ros2 bag|build_rosbag2|rosbag2/env.sh", "test_rosbag2.py", "build_rosbag2"),
    (r"^ros2 security|sros2|build_secure|^export (LD_LIBRARY_PATH|_ROS_WHEELS)|^W=", "test_secure.py", "build_secure"),
    (r"build_lichtblick|setup_viewer_browser|test_lichtblick", "test_lichtblick.py", "build_lichtblick"),
    (r"^bash scripts/test\.sh", "../.ci/run", "scripts/test.sh"),  # CI runs the README's test command
    (r"^bash scripts/setup\.sh", "../scripts/test.sh", "scripts/setup.sh"),  # and so its set-up
    (r"python -m sphinx", "test_docs.py", '"sphinx"'),
    (r"^colcon build|^source install/setup", "test_packaging.py", "colcon"),
    (r"^export (ROS_DOMAIN_ID|FASTRTPS_DEFAULT_PROFILES_FILE|ROS_AUTOMATIC)", "test_across_hosts.py", "PROFILE"),
]
#: A real ROS machine's set-up (doc/install.md) and rosdoc2: not run here, where ROS comes from PyPI (test_packaging
#: checks the package.xml keys rosdep installs; rosdoc2 reads the doc/conf.py test_docs builds); and the shell
#: variables the pages define for the lines after them.
NOT_HERE = r"^(sudo apt |mkdir -p ~/ws|source /opt/ros|rosdep install|pip install foxglove-sdk|rosdoc2 build|A=|P=)"


def test_every_command_of_the_docs_is_run_here_or_by_a_named_test():
    untested = []
    for page in PAGES:
        here = runnable(page)
        for line in commands(page):
            line = dollar_a(line)
            if re.match(NOT_HERE, line) or plain(line) in here:
                continue
            where = next(((t, w) for pat, t, w in ELSEWHERE if re.search(pat, line)), None)
            if where is None:
                untested.append(f"{page.name}: {line}")
                continue
            text = (ROOT / "test" / where[0]).read_text() if (ROOT / "test" / where[0]).is_file() else ""
            assert where[1] in text, f"{page.name}: {line} -- {where[0]} does not run it ({where[1]!r})"
    assert not untested, "commands of the docs no test runs:\n" + "\n".join(untested)
