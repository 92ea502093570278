"""`policy`: the SROS2 policy of the graph in a namespace (#22), for `ros2 security generate_artifacts -p`
(config/security/policy.xml is the one for /)."""

from __future__ import annotations

import sys
from pathlib import Path

from ...deploy.security import check_namespace, policy_xml


def add_arguments(p) -> None:
    p.add_argument("--namespace", help="the namespace of the runs (default /)")
    p.add_argument("-o", "--out", help="write it to this file (default: stdout)")


def main(args) -> int:
    text = policy_xml(check_namespace(args.namespace))
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0
