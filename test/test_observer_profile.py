"""config/fastdds_observer.xml (#19): a reader outside the graph on UDP alone. The live view takes it where every
peer is on this host and no profile is set; Fast DDS reads it without a complaint; a frozen live view with it is
test_live_view's SIGSTOP test."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from adaptive_pendulum import SOURCE_CONFIG
from adaptive_pendulum.deploy.middleware import OBSERVER_PROFILE, check_profiles, observe_over_udp

LOCAL = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.mark.unit
@pytest.mark.parametrize("env,applies", [
    (LOCAL, True),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, False),  # peers on other hosts: 127.0.0.1 would not hear them
    ({**LOCAL, "ROS_STATIC_PEERS": "192.168.1.7"}, False),
    ({**LOCAL, "FASTRTPS_DEFAULT_PROFILES_FILE": "/x/lossy.xml"}, False),  # the user's profile wins
    ({**LOCAL, "FASTDDS_DEFAULT_PROFILES_FILE": "/x/lossy.xml"}, False),
])
def test_the_observer_profile_applies_only_where_every_peer_is_local_and_no_profile_is_set(env, applies):
    env = dict(env)
    before = dict(env)
    path = observe_over_udp(env)
    if applies:
        assert path and path.endswith(OBSERVER_PROFILE) and env["FASTRTPS_DEFAULT_PROFILES_FILE"] == path
        check_profiles(env)
    else:
        assert path is None and env == before


@pytest.mark.graph  # one rclpy node
def test_the_observer_profile_puts_data_readers_on_udp_loopback_and_fast_dds_takes_it_silently(tmp_path):
    root = ET.parse(SOURCE_CONFIG / OBSERVER_PROFILE).getroot()
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    default = [r for r in root.iterfind(".//d:data_reader", ns) if r.get("is_default_profile") == "true"]
    assert len(default) == 1 and default[0].find(".//d:udpv4/d:address", ns).text == "127.0.0.1"
    # rmw's own graph reader asks for a unique port, which Fast DDS refuses beside specific locators (an 'Error'
    # line at every start) unless its topic's profile keeps the defaults
    script = "import rclpy, time; rclpy.init(); n = rclpy.create_node('p'); time.sleep(0.5); print('ok')"
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",  # and the suite's own ROS_DOMAIN_ID (conftest)
           "FASTRTPS_DEFAULT_PROFILES_FILE": str(SOURCE_CONFIG / OBSERVER_PROFILE)}
    p = subprocess.run([sys.executable, "-c", script], env={**os.environ, **env}, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr
    assert "Error" not in p.stdout + p.stderr, p.stdout + p.stderr
