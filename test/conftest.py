"""Shared fixtures: every test keeps DDS on loopback, in a ROS domain of its own."""
from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('MPLBACKEND', 'Agg')

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'

# Domain ids 1..100 are safe for Fast DDS' default port mapping. Each test that asks gets one of
# its own, held by a lock file for the test's duration, so suites that run at the same time on
# one machine (in several worktrees, say) never share a domain; the start is spread by pid.
_DOMAINS = [1 + (i + os.getpid()) % 100 for i in range(100)]
_DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'crane_sim_ros_domains'
_RESERVED = {'61'}   # crane-sim run's default domain (scripts/env.sh)


def _claim_domain() -> tuple[int, Any]:
    """A free domain id and its held lock (released when the handle is closed)."""
    _DOMAIN_LOCKS.mkdir(exist_ok=True)
    while True:
        for domain in _DOMAINS:
            if str(domain) in _RESERVED:
                continue
            handle = (_DOMAIN_LOCKS / f'{domain}.lock').open('w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            _DOMAINS.append(_DOMAINS.pop(_DOMAINS.index(domain)))   # next test: the next id
            return domain, handle
        time.sleep(0.5)   # all 99 taken: wait for one


@pytest.fixture
def ros_env() -> Iterator[dict[str, str]]:
    """Environment for a child process: loopback DDS and a ROS_DOMAIN_ID of this test's own."""
    domain, lock = _claim_domain()
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain)
    env['PYTHONUNBUFFERED'] = '1'
    try:
        yield env
    finally:
        lock.close()


@pytest.fixture
def in_domain(ros_env: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """This process in the test's own domain: for run_graph, which takes ROS_DOMAIN_ID from the
    environment."""
    monkeypatch.setenv('ROS_DOMAIN_ID', ros_env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return ros_env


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


@contextmanager
def small_tmpfs(parent: Path, size_kib: int) -> Iterator[Path]:
    """A tmpfs of size_kib mounted under parent; skips the test if mounting is not allowed."""
    mount = parent / f'tmpfs_{uuid.uuid4().hex[:8]}'
    mount.mkdir()
    result = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size_kib}k', 'tmpfs',
                             str(mount)], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        mount.rmdir()
        pytest.skip(f'cannot mount a tmpfs here: {result.stderr.strip() or result.returncode}')
    try:
        yield mount
    finally:
        subprocess.run(['umount', '-l', str(mount)], check=False)
        mount.rmdir()
