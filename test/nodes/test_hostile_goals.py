"""Generated goal streams against the trajectory controller in its own process beside a real
lockstep crane_dynamics (hostile_goals.py has the harness and what it checks): goals at up to
100 a second, preemption, cancels at random moments, client processes killed mid-goal, forward
commands interleaved, the crane paused and reset meanwhile. The seeds are drawn by hypothesis
(derandomized: the same seeds every run; few examples, each a long stream, since a stream takes
tens of seconds); a failure names its seed, which benchmarks/fuzz_goals.py --seed replays."""
from __future__ import annotations

from hostile_goals import Graph, check_joint_states, run_stream
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

GOALS = 120
"""Goals a stream sends (two streams: a few hundred goals and about a minute on a loaded
machine; benchmarks/fuzz_goals.py sends 10,000)."""
RSS_GROWTH_KIB = 4096
"""The controller's resident memory may grow this much over a stream: allocator arenas and
rclpy's caches settle in the first goals; what would leak, a goal's handle, plan and result
kept for good, is a few KiB a goal (benchmarks/fuzz_goals.py measures the slope over 10,000)."""


@settings(max_examples=2, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
@given(seed=st.integers(min_value=0, max_value=2**32 - 1))
def test_generated_goal_streams(ros_env, tmp_path, seed):
    # A crane and controller of the example's own (the fixtures are the test's: hypothesis's
    # function-scoped fixture check is suppressed, every example starts its own processes).
    with Graph(ros_env, tmp_path / f'seed{seed}') as graph:
        report = run_stream(graph, seed, GOALS)
        check_joint_states(graph, report)
        print(report.summary())
        assert not report.problems, f'seed {seed}: ' + '; '.join(report.problems)
        assert graph.ctl.alive() and graph.dyn.alive()
    # The stream did what it says: goals accepted and ended every way, clients killed.
    assert report.accepted >= GOALS // 5, report.summary()
    assert report.killed_clients == 2
    assert sum(report.codes.values()) == report.accepted, report.summary()
    assert report.states > 100, report.summary()
    first, last = report.rss_kib[0][1], report.rss_kib[-1][1]
    assert last - first < RSS_GROWTH_KIB, report.summary()
