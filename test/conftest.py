"""Shared fixtures: every test keeps DDS on loopback, in a ROS domain of its own."""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('MPLBACKEND', 'Agg')

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'

# Domain ids 1..100 are safe for Fast DDS' default port mapping. Each test that asks gets one of
# its own; the start is spread by pid so two suites on one machine rarely meet.
_DOMAINS = itertools.cycle(
    [1 + (i + os.getpid()) % 100 for i in range(100)])


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for a child process: loopback DDS and a ROS_DOMAIN_ID of this test's own."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(next(_DOMAINS))
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def python() -> str:
    """The interpreter the tests run under, for child processes."""
    return sys.executable


@pytest.fixture
def processes() -> Iterator[list[subprocess.Popen[str]]]:
    """Children of a test; every one still running at the end is killed."""
    children: list[subprocess.Popen[str]] = []
    yield children
    for child in children:
        if child.poll() is None:
            child.kill()
            child.wait()
