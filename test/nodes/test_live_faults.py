"""Live faults of a recorded lockstep run (the cheap ones; benchmarks/live_faults.py runs them
all on the paper's cycle and reports): SIGKILL of the crane or of its controller stops the run
with one line naming it, and the recorder, stopped in turn, leaves a complete bag that mcap's
own reader reads to the moment of the fault; a commander stopped by SIGSTOP and continued
holds the lockstep crane, and the run ends with every step recorded."""
from __future__ import annotations

import os
import signal
import struct
import threading
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from ros_helpers import Observer, short_cycle
from test_launcher import _crane_at, _pids_with

from crane_sim.launcher import LaunchError, run_graph

NS = 1_000_000_000


def joint_stamps(bag: Path) -> list[int]:
    """header.stamp (ns) of every joint_states message, read by mcap's reader from the CDR."""
    stamps = []
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            messages = make_reader(stream).iter_messages(topics=['/joint_states'])
            for _, _channel, message in messages:
                sec, nanosec = struct.unpack_from('<iI', message.data, 4)
                stamps.append(sec * NS + nanosec)
    return sorted(stamps)


def during_run(in_domain: dict[str, str], at_s: float, act) -> threading.Thread:  # type: ignore[no-untyped-def]  # noqa: E501
    """Once the crane has simulated at_s seconds, call act() (in a thread of its own)."""
    def watch() -> None:
        observer = Observer(in_domain, 'fault')
        observer.subscribe('diagnostics', DiagnosticArray)
        try:
            observer.spin_until(lambda: _crane_at(observer, at_s), 120.0, f'the crane at {at_s}')
            act()
        finally:
            observer.close()
    thread = threading.Thread(target=watch)
    thread.start()
    return thread


@pytest.mark.parametrize('victim, module', [('crane_dynamics', 'crane_sim.nodes.dynamics'),
                                            ('control_profiles',
                                             'crane_sim.nodes.control_profiles')])
def test_a_node_killed_mid_run_stops_it_and_the_bag_keeps_what_came_before(  # type: ignore[no-untyped-def]  # noqa: E501
        in_domain, tmp_path, victim, module):
    out = tmp_path / 'run'
    killed: list[int] = []

    def kill() -> None:
        for pid in _pids_with(module):
            if str(tmp_path / 'short.yaml') in Path(f'/proc/{pid}/cmdline').read_text(
                    errors='replace'):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
    thread = during_run(in_domain, 1.0, kill)
    try:
        with pytest.raises(LaunchError) as failed:
            run_graph(short_cycle(tmp_path), out, real_time_factor=1.0, log=print)
    finally:
        thread.join(130.0)
    assert len(killed) == 1
    message = str(failed.value)
    assert message.startswith(f'{victim} exited with -9 while waiting for the end of the cycle')
    assert '\n' not in message
    assert not _pids_with(str(tmp_path / 'short.yaml'))   # the others were stopped
    # The recorder was stopped cleanly: a complete bag, up to the kill, one step every 20 ms.
    assert (out / 'bag' / 'metadata.yaml').exists()
    stamps = joint_stamps(out / 'bag')
    assert stamps[-1] >= 1 * NS and stamps[-1] < 4 * NS, stamps[-1]
    assert all(b - a == 20_000_000 for a, b in zip(stamps, stamps[1:]))


def test_a_commander_stopped_and_continued_holds_the_crane_and_the_run_completes(  # type: ignore[no-untyped-def]  # noqa: E501
        in_domain, tmp_path):
    out = tmp_path / 'run'
    held: list[float] = []

    def stop_and_continue() -> None:
        pids = [pid for pid in _pids_with('crane_sim.nodes.control_profiles')
                if str(tmp_path / 'short.yaml') in Path(f'/proc/{pid}/cmdline').read_text(
                    errors='replace')]
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        start = time.monotonic()
        time.sleep(2.0)   # the fault itself: the commander stopped for 2 s of wall time
        held.append(time.monotonic() - start)
        for pid in pids:
            os.kill(pid, signal.SIGCONT)
    thread = during_run(in_domain, 1.0, stop_and_continue)
    try:
        result = run_graph(short_cycle(tmp_path), out, real_time_factor=1.0, log=print)
    finally:
        thread.join(130.0)
    assert held and result.steps == 200
    assert result.wall_s > 4.0 + 1.5   # the cycle's 4 s at real time, and the hold
    stamps = joint_stamps(out / 'bag')
    assert stamps == [k * 20_000_000 for k in range(201)]
