"""The documentation (#21): the README is a front door into the Sphinx site under doc/, the site builds with
warnings as errors (broken links between its pages included), its reference page holds what the code generates,
the architecture page's table of layers is the package's imports, and the API page's example runs as written."""

from __future__ import annotations

import ast
import html
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from adaptive_pendulum.app.verbs import VERBS
from adaptive_pendulum.core.params.table import SPECS
from adaptive_pendulum.wire.topics import NODE_TOPICS, TYPES

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "doc"
README = (ROOT / "README.md").read_text()
SETUP_COMMANDS = ["bash scripts/setup.sh && .venv/bin/adaptive-pendulum run --scenario paper_gas_compact",
                  "bash scripts/test.sh"]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def github_anchor(heading: str) -> str:
    """GitHub's (and myst_heading_anchors') slug of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def headings(md: str) -> set[str]:
    md = re.sub(r"```.*?```", "", md, flags=re.S)
    return {github_anchor(h) for h in re.findall(r"^#{1,6} (.+)$", md, re.M)}


def test_readme_is_a_front_door_with_the_two_set_up_commands():
    lines = README.splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines; the rest belongs in doc/"
    section = README.split("## Set-up: two commands", 1)[1].split("\n## ", 1)[0]
    blocks = [b.strip() for b in re.findall(r"```bash\n(.*?)```", section, re.S)]
    assert blocks == SETUP_COMMANDS


def test_readme_links_resolve():
    for target in LINK.findall(README):
        if target.startswith(("http://", "https://")):
            continue
        path, _, anchor = target.partition("#")
        page = ROOT / path if path else ROOT / "README.md"
        assert page.exists(), f"README links to {target}: no such file"
        if anchor and page.suffix == ".md":
            assert anchor in headings(page.read_text()), f"README links to {target}: no such heading"


def test_every_page_of_doc_is_in_the_site():
    """Each page is reachable from the index (a page outside every toctree is a Sphinx warning too)."""
    index = (DOC / "index.md").read_text()
    listed = {line.strip() for block in re.findall(r"```\{toctree\}\n(.*?)```", index, re.S)
              for line in block.splitlines() if line.strip() and not line.startswith(":")}
    pages = {p.stem for p in DOC.glob("*.md")} - {"index"}
    assert listed == pages


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built as CI would: `python -m sphinx -W doc/ OUT` (every warning an error)."""
    for module in ("sphinx", "myst_parser"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed (pip install .[test])")
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(out / ".doctrees"), str(DOC), str(out / "html")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, f"sphinx-build -W failed:\n{proc.stderr[-4000:]}"
    assert "WARNING" not in proc.stderr, proc.stderr
    return out / "html"


def test_the_site_builds_with_warnings_as_errors(site):
    for page in ["index"] + [p.stem for p in DOC.glob("*.md")]:
        assert (site / f"{page}.html").is_file(), f"{page}.md was not built"


def _literals(page: str) -> str:
    """A built page's text with its markup gone (code spans become their text)."""
    return html.unescape(re.sub(r"<[^>]+>", "", page))


def test_the_reference_page_has_every_parameter_topic_and_verb(site):
    """What the README's tables were: the reference page, generated from the code at build time."""
    source = (DOC / "reference.md").read_text()
    for directive in ("{topic-table}", "{parameter-table}", "{cli-reference}"):
        assert f"```{directive}" in source
    page = (site / "reference.html").read_text()
    text = _literals(page)
    rows = re.findall(r"<tr[ >]", page)
    assert len(rows) >= len(SPECS) + 1 + len(NODE_TOPICS) + 1
    for s in SPECS:
        assert f"{s.name}" in text, f"parameter {s.name} is not on the reference page"
        meaning = s.description.replace("`", "").split(" (")[0][:40]
        assert meaning in text, f"{s.name}'s meaning is not on the reference page"
    for node, (pubs, subs) in NODE_TOPICS.items():
        for t in pubs + subs:
            assert f"{t} ({TYPES[t].replace('/msg/', '/')})" in text, f"{node}'s topic {t} is not on the page"
    for name in VERBS:
        assert f"usage: adaptive-pendulum {name}" in text, f"verb {name} is not on the reference page"


def test_the_api_page_documents_the_core(site):
    page = (site / "api.html").read_text()
    for name in ("adaptive_pendulum.core.params.scenario.Scenario.load",
                 "adaptive_pendulum.core.sim.experiment.Experiment.from_scenario",
                 "adaptive_pendulum.core.sim.experiment.Experiment.run",
                 "adaptive_pendulum.bag.reader.Bag", "adaptive_pendulum.bag.analysis.load"):
        assert f'id="{name}"' in page, f"{name} is not documented on the API page"


# --- the architecture page's table of layers is the package's imports -----------------------------------------

PKG = ROOT / "adaptive_pendulum"
STDLIB = set(sys.stdlib_module_names) | {"__future__"}


def layer_of(module: str) -> str:
    parts = module.split(".")
    return "top" if len(parts) == 1 or parts[1] in ("graph", "__init__") else parts[1]


class _Imports(ast.NodeVisitor):
    """(module imported, lazily: inside a function or a try block) for every import of one file."""

    def __init__(self):
        self.depth, self.found = 0, []

    def _nested(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Try = _nested

    def visit_If(self, node):
        if "TYPE_CHECKING" not in ast.unparse(node.test):
            self.generic_visit(node)

    def visit_Import(self, node):
        self.found += [(a.name, self.depth > 0) for a in node.names]

    def visit_ImportFrom(self, node):
        self.found.append(("adaptive_pendulum" if node.level else node.module or "", self.depth > 0))


def code_layers() -> dict[str, tuple[set[str], set[str]]]:
    """layer -> (package layers it imports, outside modules it imports; `*` when only lazily)."""
    package: dict[str, set[str]] = {}
    outside: dict[str, dict[str, bool]] = {}
    sys.path.insert(0, str(ROOT / "test"))
    try:
        from test_layout import imports  # the package's own imports, resolved (inside functions too)
    finally:
        sys.path.pop(0)
    for mod, found in imports().items():
        package.setdefault(layer_of(mod), set()).update(layer_of(t) for t, _ in found if layer_of(t) != layer_of(mod))
    for path in PKG.rglob("*.py"):
        mod = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        v = _Imports()
        v.visit(ast.parse(path.read_text()))
        lazy = outside.setdefault(layer_of(mod), {})
        for name, is_lazy in v.found:
            top = name.split(".")[0]
            if top and top not in STDLIB and top != "adaptive_pendulum":
                lazy[top] = lazy.get(top, True) and is_lazy
    return {layer: (package.get(layer, set()), {n + ("*" if lz else "") for n, lz in outside.get(layer, {}).items()})
            for layer in set(package) | set(outside)}


def page_layers() -> dict[str, tuple[set[str], set[str]]]:
    text = (DOC / "architecture.md").read_text()
    table = text.split("<!-- layers: checked by test/test_docs.py", 1)[1].split("\n\n", 1)[0]
    out = {}
    for row in table.splitlines()[3:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        layer = re.match(r"`([^`]+)`", cells[0]).group(1)
        as_set = lambda cell: set() if cell == "nothing" else {c.strip() for c in cell.split(",")}  # noqa: E731
        out[layer] = (as_set(cells[1]), as_set(cells[2]))
    return out


def test_the_architecture_pages_layers_are_the_packages_imports():
    code, page = code_layers(), page_layers()
    code.setdefault("top", (set(), set()))
    assert set(page) == set(code), f"layers on the page {sorted(page)}, in the code {sorted(code)}"
    for layer, (pkg, outside) in code.items():
        assert page[layer][0] == pkg, (f"{layer} imports the layers {sorted(pkg)}; the page says "
                                       f"{sorted(page[layer][0])}")
        assert page[layer][1] == outside, (f"{layer} imports {sorted(outside)} from outside; the page says "
                                           f"{sorted(page[layer][1])}")


#: Folders the page describes by a template (`verbs/<verb>.py`): their modules are the verbs and the laws.
TEMPLATED = {"app/verbs": "`verbs/<verb>.py`", "core/laws": "`<law>.py`", "core/laws/kernels": "`kernels/<law>.py`"}


def test_the_architecture_page_names_every_module():
    text = (DOC / "architecture.md").read_text()
    missing = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        folder = rel.parent.as_posix()
        if path.name == "__init__.py" or rel.parts[0] == "__main__.py":
            continue
        if folder in TEMPLATED and TEMPLATED[folder] in text and (
                path.stem in VERBS or path.stem in {"craig", "gas_compact", "gas_neural", "delta"}):
            continue
        names = (f"`{path.name}`", f"`{path.stem}`", f"{rel.parent.name}/{path.name}")
        if not any(n in text for n in names):
            missing.append(rel.as_posix())
    assert not missing, f"modules the architecture page does not name: {missing}"


def test_the_architecture_pages_equations_are_where_it_says():
    """Each module the equation table names cites one of its row's equations, and each equation is cited by one of
    the row's modules."""
    text = (DOC / "architecture.md").read_text()
    table = text.split("<!-- equations: checked by test/test_docs.py -->", 1)[1].split("\n\n", 1)[0]
    rows = table.strip().splitlines()[2:]
    assert len(rows) >= 10
    for row in rows:
        eq_cell, _, modules_cell = (c.strip() for c in row.strip("|").split("|"))
        equations = re.findall(r"\(\d+\)", eq_cell)
        sources = {m: (PKG / m).read_text() for m in re.findall(r"`([^`]+\.py)`", modules_cell)}
        assert equations and sources, row
        for m, src in sources.items():
            assert any(e in src for e in equations), f"{m} cites none of {equations}"
        for e in equations:
            assert any(e in src for src in sources.values()), f"none of {sorted(sources)} cites {e}"


# --- the API page's example runs as written -----------------------------------------------------------------

@pytest.mark.slow
def test_the_api_pages_example_runs(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", (DOC / "api.md").read_text(), re.S)
    assert blocks, "doc/api.md has no worked example"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=900,
                          cwd=tmp_path, env=env)  # this checkout's package, not a copy installed in the venv
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout.splitlines()
    assert out[0] == "20001 (20001, 4) ('I1', 'I2', 'b', 'k')"
    assert abs(float(out[1]) - 0.5387) < 1e-3
    assert "'/joint_states'" in out[2] and "'/feedforward/estimates'" in out[2]
