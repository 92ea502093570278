"""`parameters`: the nodes' parameters (or the topics) as a markdown table, generated from the table."""

from __future__ import annotations

from ..reference import parameter_table, topic_table


def add_arguments(p) -> None:
    p.add_argument("--node", help="only this node's parameters")
    p.add_argument("--topics", action="store_true", help="the topic table instead")


def main(args) -> int:
    print(topic_table() if args.topics else parameter_table(args.node))
    return 0
