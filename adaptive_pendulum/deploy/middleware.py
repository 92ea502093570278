"""What the middleware reads besides the parameters: the Fast DDS XML profile file (doc/across-machines.md), and
the observer profile of a process that reads the graph from outside it (config/fastdds_observer.xml, #19).

Fast DDS reports a profile file it cannot open or parse on stderr and then carries on with its defaults, so a
typo in the lossy-link profile would silently bring back the multi-second heartbeat stalls. Every node process
and the bring-up check the file first and refuse it in one line (exit 2).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Mapping

from ..core.errors import BadInput
from ..core.params.scenario import config_dirs

# Fast DDS 2.x (ROS 2 Jazzy) reads the first; 3.x the second. Either may be set.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
ROOTS = ("dds", "profiles")  # the root elements Fast DDS accepts
OBSERVER_PROFILE = "fastdds_observer.xml"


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


def observe_over_udp(env: dict | None = None) -> str | None:
    """An observer's readers on UDP alone (config/fastdds_observer.xml): a frozen observer cannot hold the graph's
    writers on Fast DDS's shared memory. Only where every peer is on this host (LOCALHOST discovery, no static
    peers: a reader on 127.0.0.1 hears no other host). Sets the profile variable when none is set, before the
    process's first participant; returns the file, or None where it does not apply, a profile is set already (the
    user's wins) or none is installed."""
    env = os.environ if env is None else env
    local = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST" and not env.get("ROS_STATIC_PEERS")
    if not local or any(env.get(var) for var in PROFILE_VARIABLES):
        return None
    path = next((str(d / OBSERVER_PROFILE) for d in config_dirs() if (d / OBSERVER_PROFILE).is_file()), None)
    if path is not None:
        env[PROFILE_VARIABLES[0]] = path
    return path
