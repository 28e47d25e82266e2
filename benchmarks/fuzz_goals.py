"""Generated goal streams against the trajectory controller (issue 29, item 2): prints a table,
asserts nothing.

    python benchmarks/fuzz_goals.py [--goals 10000] [--per-sequence 250] [--seed 0]
        [--rtf 2.0] [-p NAME:=VALUE ...]

One crane_dynamics (lockstep, paced at --rtf) and one trajectory controller, each in its own
process, take --goals goals in sequences of --per-sequence, each sequence a stream of
test/nodes/hostile_goals.py seeded --seed, --seed + 1, ...: goals at up to 100 a second (some
that fail their checks), preemption, cancels at random moments, two client processes killed
mid-goal, forward commands (some beyond max_rate or too short), the crane paused and reset.
After each sequence: the controller alive, every accepted goal ended exactly once, the joints
within their limits, max_rate and max_accel (from joint_states). -p passes a parameter to the
controller (-p result_timeout:=900.0 to see rclpy's default). The table: sequences tried, goals
sent, accepted, terminal results per status, outcomes (clear error: rejected with a reason;
documented result: accepted and ended with its status and error_string; crash; hang: a result
that never came; silent: an invalid goal accepted, or a broken check), and the controller's
resident memory at the start, after the first 1,000 goals, and at the end.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))
sys.path.insert(0, str(REPO / 'test' / 'nodes'))

from conftest import _claim_domain  # noqa: E402
from hostile_goals import Graph, Report, check_joint_states, rss_kib, run_stream  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--goals', type=int, default=10_000)
    parser.add_argument('--per-sequence', type=int, default=250)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rtf', type=float, default=2.0)
    parser.add_argument('-p', dest='params', action='append', default=[],
                        help='a controller parameter, NAME:=VALUE')
    args = parser.parse_args(argv)
    domain, lock = _claim_domain()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    extra = tuple(x for p in args.params for x in ('-p', p))
    total = Report(args.seed)
    outcomes: Counter = Counter()
    sequences, rss, started = 0, [], time.monotonic()
    try:
        with tempfile.TemporaryDirectory() as folder, Graph(
                env, Path(folder), rtf=args.rtf, controller_args=extra) as graph:
            rss.append((0, rss_kib(graph.ctl.proc.pid)))
            while total.sent < args.goals:
                seed = args.seed + sequences
                graph.clear_states()
                report = Report(seed)
                try:
                    run_stream(graph, seed, min(args.per_sequence, args.goals - total.sent),
                               report)
                except AssertionError as err:   # a result or response that never came
                    outcomes['hang' if graph.ctl.alive() else 'crash'] += 1
                    print(f'seed {seed}: {str(err)[:400]}', flush=True)
                    break
                check_joint_states(graph, report)
                sequences += 1
                for key in ('sent', 'accepted', 'rejected', 'killed_clients', 'forward',
                            'pauses', 'resets', 'cancels', 'silent', 'states'):
                    setattr(total, key, getattr(total, key) + getattr(report, key))
                total.codes.update(report.codes)
                total.error_codes.update(report.error_codes)
                rss.append((total.sent, report.rss_kib[-1][1]))
                outcomes['clear error'] += report.rejected
                outcomes['documented result'] += sum(report.codes.values())
                outcomes['silent'] += report.silent
                if report.problems:
                    outcomes['silent'] += len(report.problems) - report.silent
                    print(f'seed {seed}: ' + '; '.join(report.problems[:5]), flush=True)
                if not graph.ctl.alive():
                    outcomes['crash'] += 1
                    break
                print(f'{time.monotonic() - started:7.0f} s  {report.summary()}', flush=True)
    finally:
        lock.close()
    first_k = next((kib for sent, kib in rss if sent >= 1000), rss[-1][1])
    print()
    print('| sequences | goals sent | accepted | rejected | SUCCEEDED | ABORTED | CANCELED '
          '| clients killed | forward | pauses | resets | joint_states checked |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    print(f'| {sequences} | {total.sent} | {total.accepted} | {total.rejected} | '
          f'{total.codes["SUCCEEDED"]} | {total.codes["ABORTED"]} | {total.codes["CANCELED"]} '
          f'| {total.killed_clients} | {total.forward} | {total.pauses} | {total.resets} | '
          f'{total.states} |')
    print()
    print('| clear error | documented result | crash | hang | silent | RSS first | RSS at '
          '1,000 goals | RSS last | wall |')
    print('|---|---|---|---|---|---|---|---|---|')
    print(f'| {outcomes["clear error"]} | {outcomes["documented result"]} | '
          f'{outcomes["crash"]} | {outcomes["hang"]} | {outcomes["silent"]} | '
          f'{rss[0][1] / 1024:.1f} MiB | {first_k / 1024:.1f} MiB | {rss[-1][1] / 1024:.1f} MiB '
          f'| {time.monotonic() - started:.0f} s |')
    print(f'error codes: {dict(sorted(total.error_codes.items()))}; load average '
          f'{os.getloadavg()[0]:.1f}')
    print('RSS by goals sent (KiB): ' + ', '.join(f'{s}: {k}' for s, k in rss))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
