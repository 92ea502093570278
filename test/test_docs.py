"""The README's reference tables are the ones the code generates (parameters.py, topics.py)."""

from pathlib import Path

from adaptive_pendulum.app.reference import parameter_table, topic_table

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_parameter_table_is_current():
    assert parameter_table() in README, "README parameter table is stale: paste `adaptive-pendulum parameters`"


def test_readme_topic_table_is_current():
    assert topic_table().split("\n", 2)[2] in README
