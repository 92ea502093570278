"""Sphinx configuration of the adaptive_pendulum site (Sphinx + myst-parser, the stack rosdoc2 uses).

Build it with `python -m sphinx -W doc/ OUT` (the suite does, test/test_docs.py), or on a ROS machine with
`rosdoc2 build --package-path .`: rosdoc2 copies doc/ into its build directory and execs this file from its own
conf.py (so `__file__` is rosdoc2's file, not this one: the package is found from rosdoc2's exec line). Everything
this site adds to Sphinx is registered by `setup()` below, not as an extension module, so that rosdoc2, which keeps
only the extensions it knows, keeps it too.

Generated at build time, never committed: the parameter and topic tables of reference.md (the `{parameter-table}`
and `{topic-table}` directives, from adaptive_pendulum/app/reference.py, what `adaptive-pendulum parameters` prints)
and the command line's verbs (`{cli-reference}`: each verb's `--help`).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

# This checkout's package first (an older copy may be installed in the venv), when this file sits in its doc/, or
# when rosdoc2's own conf.py execs it (`exec(open("<package>/doc/conf.py").read())`: __file__ is rosdoc2's file).
_here = Path(globals().get("__file__", "conf.py")).resolve().parent
_roots = [_here.parent]
try:
    _execd = re.search(r'exec\(open\("([^"]+)"\)', Path(globals()["__file__"]).read_text())
    _roots += [Path(_execd.group(1)).resolve().parent.parent] if _execd else []
except (KeyError, OSError):
    pass
for _root in _roots:
    if (_root / "adaptive_pendulum" / "graph.py").is_file():
        sys.path.insert(0, str(_root))
        break

project = "adaptive_pendulum"
author = "adaptive_pendulum developers"
copyright = "adaptive_pendulum developers, Apache-2.0"  # noqa: A001 - Sphinx's name
release = version = "0.1.0"

extensions = ["myst_parser", "sphinx.ext.autodoc"]
source_suffix = {".md": "markdown"}
root_doc = master_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
# The docs' code spans in docstrings are `code`, as in the Markdown pages.
default_role = "code"
# Quotes stay as typed: the pages quote error messages and code ('bogus', "it's"), which must read verbatim.
smartquotes = False

myst_enable_extensions = ["dollarmath"]
# `page.md#some-heading` links resolve to headings three levels deep (GitHub's anchors).
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options: dict[str, object] = {}  # each directive of api.md names its members

html_theme = "alabaster"
html_title = "adaptive_pendulum"
html_static_path: list[str] = []


def _table_directive(make):
    """A directive whose content is the Markdown `make(options)` returns, parsed where the directive stands."""
    from docutils import nodes
    from docutils.parsers.rst import directives
    from docutils.statemachine import StringList
    from sphinx.util.docutils import SphinxDirective

    class Table(SphinxDirective):
        has_content = False
        option_spec = {"node": directives.unchanged}

        def run(self):
            box = nodes.container()
            text = make(self.options.get("node"))
            self.state.nested_parse(StringList(text.splitlines(), source="adaptive_pendulum.app.reference"),
                                    self.content_offset, box)
            return box.children

    return Table


#: An HTML anchor alone on its line, `<a id="17"></a>`: GitHub's anchor of doc/paper-notes.md#17 (the code cites the
#: notes so), which Sphinx does not see; the page keeps it and gets a MyST target of the same name beside it.
_ANCHOR = re.compile(r'^<a id="([^"]+)"></a>[ \t]*$', re.M)


def _anchors_as_targets(_app, _docname, source):
    source[0] = _ANCHOR.sub(lambda m: f"({m.group(1)})=\n{m.group(0)}", source[0])


def setup(app):
    from adaptive_pendulum.app import reference

    app.connect("source-read", _anchors_as_targets)
    app.add_directive("parameter-table", _table_directive(lambda node: reference.parameter_table(node)))
    app.add_directive("topic-table", _table_directive(lambda _node: reference.topic_table()))
    app.add_directive("cli-reference", _table_directive(lambda _node: reference.cli_reference()))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
