"""What the middleware reads besides the parameters: the Fast DDS XML profile file (doc/across-machines.md).

Fast DDS reports a profile file it cannot open or parse on stderr and then carries on with its defaults, so a
typo in the lossy-link profile would silently bring back the multi-second heartbeat stalls. Every node process
and the bring-up check the file first and refuse it in one line (exit 2).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Mapping

from ..core.errors import BadInput

# Fast DDS 2.x (ROS 2 Jazzy) reads the first; 3.x the second. Either may be set.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
ROOTS = ("dds", "profiles")  # the root elements Fast DDS accepts


def check_profiles(env: Mapping[str, str] | None = None) -> None:
    """Raise BadInput naming the variable, the file and the problem when a profile file is unusable."""
    env = os.environ if env is None else env
    for var in PROFILE_VARIABLES:
        path = env.get(var)
        if not path:
            continue
        try:
            root = ET.parse(path).getroot()
        except FileNotFoundError:
            raise BadInput(f"{var}={path}: no such file") from None
        except OSError as exc:
            raise BadInput(f"{var}={path}: {exc.strerror or exc}") from None
        except ET.ParseError as exc:
            raise BadInput(f"{var}={path}: not well-formed XML ({exc})") from None
        tag = root.tag.rsplit("}", 1)[-1]
        if tag not in ROOTS:
            raise BadInput(f"{var}={path}: root element <{tag}>, expected <dds> or <profiles> (a Fast DDS profile)")
