"""Scores of a controller on a run: per motion of the reference motion and per disturbance
(crane-sim score; docs/control.md).

A closed-loop controller commands all along, so its commands do not delimit motions: the motions
are the pulses of the reference motion (control_profiles' duty cycle, unshaped: what the crane
was asked to do), and the disturbances the wind's gusts. Per motion of an actuator, from its
reference start to the start of the next motion (or the end of the run):
- arrival: the first time from which the actuator stays within 1 % of its travel from its
  target, moving at under 5 % of the reference's peak rate (never before the reference
  stops): where the motion as the controller carried it out ends (a shaper's or a
  controller's later end included), the corrections after it being small;
- residual sway: the mean of the rope angle's envelope (crane_sim.report.metrics.envelope, one
  value per sway period) from arrival to the window's end, and of the radial and tangential
  sway's; peak sway over the window;
- settle time: from the reference's stop until the rope angle stays below 1 deg (for at
  least a sway period before the window ends; else None: not settled);
- move time: from the reference's start until the actuator stays within 1 % of its travel
  from its target and the rope angle stays below 1 deg; penalty: the move time less the raw
  move's (the reference pulse's length);
- the actuators' positions' error against the reference at the window's end;
- effort: the integral of |acceleration| and the peak |rate| per actuator; the limits reached.
Per gust, from its start to the next motion's start (or the end): the peak sway, the time from
the gust's end until the sway stays below 1 deg, and the residual sway from
DISTURBANCE_RESIDUAL_AFTER_S after the gust's end. Values that cannot be computed are None.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from crane_sim.bag.errors import BagError
from crane_sim.bag.metadata import dump_yaml
from crane_sim.errors import CraneSimError
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state
from crane_sim.model.schema import ACTUATORS, CONTROL_NODE, DYNAMICS_NODE, max_rates
from crane_sim.model.shaping import sway_modes
from crane_sim.model.system import Trajectory
from crane_sim.params_file import node_parameters, read_params_files
from crane_sim.report.metrics import envelope

Vec = npt.NDArray[np.float64]

REFERENCE_KEY = 'crane_sim.reference'
"""metadata.yaml custom_data key holding control_profiles' parameters (the reference motion)
as a params file."""

SETTLE_DEG = 1.0
"""The sway below which the load counts as settled, deg."""
ARRIVAL_FRACTION = 0.01
"""An actuator is at its target within this fraction of its travel from it."""
ARRIVAL_RATE_FRACTION = 0.05
"""An actuator has arrived (its motion ended) at its target under this fraction of its
reference peak rate."""
DISTURBANCE_RESIDUAL_AFTER_S = 10.0
"""A gust's residual sway is measured from this long after its end, s."""


@dataclass
class WindowScore:
    """The scores of one motion or disturbance (angles deg, times s; None: not computable)."""

    label: str
    kind: str
    start_s: float
    stop_s: float
    end_s: float
    arrival_s: float | None = None
    peak_sway_deg: float | None = None
    residual_sway_deg: float | None = None
    residual_radial_deg: float | None = None
    residual_tangential_deg: float | None = None
    settle_time_s: float | None = None
    move_time_s: float | None = None
    penalty_s: float | None = None
    sway_period_s: float | None = None
    final_error: list[float] = field(default_factory=list)
    effort_accel_integral: list[float] = field(default_factory=list)
    peak_rate: list[float] = field(default_factory=list)
    limits_reached: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _stays_from(t: Vec, ok: npt.NDArray[np.bool_], span_s: float = 0.0) -> float | None:
    """The first time from which ok holds to the end, and for at least span_s before the end
    (None: not so; e.g. a swing that only passes through zero as the window ends)."""
    if len(ok) == 0 or not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    first = float(t[0] if len(bad) == 0 else t[bad[-1] + 1])
    return first if len(bad) == 0 or t[-1] - first >= span_s else None


def slowest_period(params: DynamicsParams, rope_length_m: float) -> float:
    """The period (s) of the slowest sway mode of either swing plane on the rope length."""
    omega = min(sway_modes(params, rope_length_m, axis)[0]
                for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    return 2.0 * math.pi / omega


def score_run(run: Trajectory, params: DynamicsParams, reference: DutyCycle,
              parameters: dict[str, Any] | None = None) -> list[WindowScore]:
    """The scores of every motion of the reference and of every gust of the wind.

    Args:
        run: the run (offline, or rebuilt from a bag).
        params: its crane and load.
        reference: the reference motion (the duty cycle, unshaped).
        parameters: the crane_dynamics parameters as given (for the max_rate.* limits; None:
            the defaults).
    """
    t = run.t
    q, rates, accel = (np.column_stack([run[a + suffix] for a in ACTUATORS])
                       for suffix in ('', '_rate', '_accel'))
    sway = np.degrees(np.abs(run['rope_angle']))
    planes = np.degrees(np.abs(np.column_stack([run['sway_radial'], run['sway_tangential']])))
    limits = np.array([v for _, v in max_rates(parameters or {})])
    pulses = sorted(((p.start_s, p.stop_s, abs(p.peak_velocity), i)
                     for i, own in enumerate(reference.pulses) for p in own))
    starts = [p[0] for p in pulses]
    end_run = float(t[-1])
    scores = []
    counts: dict[str, int] = {}
    for start, stop, peak, i in pulses:
        name = ACTUATORS[i]
        counts[name] = counts.get(name, 0) + 1
        end = min([s for s in starts if s > start] + [end_run])
        row = WindowScore(f'{name} #{counts[name]}', 'motion', start, stop, end)
        lo, hi = _span(t, start, end)
        if hi - lo < 2:
            row.notes.append('the run does not cover this motion')
            scores.append(row)
            continue
        tw = t[lo:hi + 1]
        ref_q = np.array([actuator_state(reference, params.q0, float(x))[0] for x in tw])
        target = ref_q[-1, i]
        travel = abs(target - actuator_state(reference, params.q0, start)[0][i])
        near = np.abs(q[lo:hi + 1, i] - target) <= ARRIVAL_FRACTION * travel + 1e-12
        slow = np.abs(rates[lo:hi + 1, i]) <= ARRIVAL_RATE_FRACTION * peak + 1e-12
        arrived = _stays_from(tw, near & slow)
        calm = sway[lo:hi + 1] < SETTLE_DEG
        row.arrival_s = None if arrived is None else max(arrived, stop)
        _common(row, tw, sway[lo:hi + 1], calm, stop, params, float(q[lo, 3]))
        if row.arrival_s is not None:
            a_lo, _ = _span(t, row.arrival_s, end)
            _residuals(row, t[a_lo:hi + 1], sway[a_lo:hi + 1], planes[a_lo:hi + 1])
        both = _stays_from(tw, near & calm, row.sway_period_s or 0.0)
        if both is not None:
            row.move_time_s = max(both, stop) - start
            row.penalty_s = row.move_time_s - (stop - start)
        else:
            row.notes.append('not settled within the window (actuator within 1 % of its '
                             'travel and sway under 1 deg)')
        row.final_error = [float(x) for x in q[hi] - ref_q[-1]]
        _effort(row, tw, rates[lo:hi + 1], accel[lo:hi + 1], q[lo:hi + 1], limits, params)
        scores.append(row)
    wind = params.wind
    if wind.drag and wind.gust_speed_m_per_s > 0.0:
        start, stop = wind.gust_start_s, wind.gust_start_s + wind.gust_duration_s
        end = min([s for s in starts if s > stop] + [end_run])
        row = WindowScore('gust #1', 'disturbance', start, stop, end)
        lo, hi = _span(t, start, end)
        if hi - lo >= 2:
            tw = t[lo:hi + 1]
            _common(row, tw, sway[lo:hi + 1], sway[lo:hi + 1] < SETTLE_DEG, stop, params,
                    float(q[lo, 3]))
            r_lo, _ = _span(t, stop + DISTURBANCE_RESIDUAL_AFTER_S, end)
            _residuals(row, t[r_lo:hi + 1], sway[r_lo:hi + 1], planes[r_lo:hi + 1])
            _effort(row, tw, rates[lo:hi + 1], accel[lo:hi + 1], q[lo:hi + 1], limits, params)
        else:
            row.notes.append('the run does not cover this gust')
        scores.append(row)
    return scores


def _span(t: Vec, start: float, stop: float) -> tuple[int, int]:
    lo = int(np.searchsorted(t, start - 1e-9, side='left'))
    hi = int(np.searchsorted(t, stop + 1e-9, side='right')) - 1
    return lo, hi


def _common(row: WindowScore, tw: Vec, sway: Vec, calm: npt.NDArray[np.bool_], stop: float,
            params: DynamicsParams, rope_length_m: float) -> None:
    row.peak_sway_deg = float(sway.max())
    row.sway_period_s = slowest_period(params, rope_length_m)
    after = tw >= stop - 1e-9
    settled = (_stays_from(tw[after], calm[after], row.sway_period_s or 0.0) if after.any()
               else None)
    row.settle_time_s = None if settled is None else settled - stop
    if settled is None:
        if not calm[-1]:
            row.notes.append(f'sway still above {SETTLE_DEG:g} deg at the end of the window '
                             f'({float(sway[-1]):.3f} deg)')
        elif after.any():
            below = _stays_from(tw[after], calm[after]) or float(tw[-1])
            row.notes.append(
                f'sway below {SETTLE_DEG:g} deg at the end of the window ({float(sway[-1]):.3f} '
                f'deg), but only for the last {float(tw[-1]) - below:.2f} s, less than one sway '
                f'period ({row.sway_period_s:.2f} s): settle time not measured')


def _residuals(row: WindowScore, tw: Vec, sway: Vec, planes: Vec) -> None:
    """The residual sway of the rope angle and of its radial and tangential parts (deg)."""
    row.residual_sway_deg = _residual(tw, sway, row.sway_period_s, row)
    if row.residual_sway_deg is not None:
        row.residual_radial_deg = _residual(tw, planes[:, 0], row.sway_period_s, row)
        row.residual_tangential_deg = _residual(tw, planes[:, 1], row.sway_period_s, row)


def _residual(tw: Vec, sway: Vec, period: float | None, row: WindowScore) -> float | None:
    values = envelope(tw, sway, period) if period else np.zeros(0)
    if len(values) == 0:
        note = 'residual window shorter than one sway period'
        if note not in row.notes:
            row.notes.append(note)
        return None
    return float(values.mean())


def _effort(row: WindowScore, tw: Vec, rates: Vec, accel: Vec, q: Vec, limits: Vec,
            params: DynamicsParams) -> None:
    dt = np.diff(tw)
    row.effort_accel_integral = [float(np.sum(np.abs(accel[:-1, j]) * dt)) for j in range(4)]
    row.peak_rate = [float(np.max(np.abs(rates[:, j]))) for j in range(4)]
    for j, name in enumerate(ACTUATORS):
        if len(limits) and row.peak_rate[j] >= limits[j] * (1.0 - 1e-9):
            row.limits_reached.append(f'max_rate of {name}')
        low, high = params.q_low[j], params.q_high[j]
        if q[:, j].min() <= low + 1e-9 or q[:, j].max() >= high - 1e-9:
            row.limits_reached.append(f'position limit of {name}')


def _f(x: float | None, spec: str) -> str:
    return 'n/a' if x is None or not math.isfinite(x) else format(x, spec)


def _share(x: float | None, raw: float | None) -> str:
    """x as a share of raw's, %."""
    return 'n/a' if x is None or not raw else f'{100.0 * x / raw:.1f} %'


def format_scores(source: str, scores: list[WindowScore],
                  raw: list[WindowScore] | None = None) -> str:
    """The scores as text tables (the sway and times; the effort and peak rate per actuator),
    then the notes; with raw (the scores of the raw run of the same reference), each residual's
    share of raw's for the same window."""
    raw_of = {w.label: w for w in raw or []}
    lines = [f'{source}: motions from the reference motion; sway = rope angle from the '
             f'vertical, settled below {SETTLE_DEG:g} deg; residual: total (radial, tangential)'
             + ("; share: of the raw run's residual" if raw is not None else ''),
             f'{"window":<14}{"start":>7}{"stop":>7}{"arrive":>7}{"end":>7} {"peak":>7} '
             f'{"resid.":>7} {"(rad.":>7} {"tang.)":>7} '
             + (f'{"share":>8} ' if raw is not None else '')
             + f'{"settle":>7} {"move":>7} {"penalty":>8} {"max |error|":>12}  limits',
             f'{"":<14}{"s":>7}{"s":>7}{"s":>7}{"s":>7} {"deg":>7} {"deg":>7} {"deg":>7} '
             f'{"deg":>7} ' + (f'{"":>8} ' if raw is not None else '')
             + f'{"s":>7} {"s":>7} {"s":>8} {"rad or m":>12}']
    for w in scores:
        err = max((abs(e) for e in w.final_error), default=None)
        share = ''
        if raw is not None:
            other = raw_of.get(w.label)
            base = other.residual_sway_deg if other else None
            share = f'{_share(w.residual_sway_deg, base):>8} '
        lines.append(
            f'{w.label:<14}{w.start_s:7.2f}{w.stop_s:7.2f}{_f(w.arrival_s, ".2f"):>7}'
            f'{w.end_s:7.2f} {_f(w.peak_sway_deg, ".3f"):>7} '
            f'{_f(w.residual_sway_deg, ".3f"):>7} {_f(w.residual_radial_deg, ".3f"):>7} '
            f'{_f(w.residual_tangential_deg, ".3f"):>7} {share}'
            f'{_f(w.settle_time_s, ".2f"):>7} {_f(w.move_time_s, ".2f"):>7} '
            f'{_f(w.penalty_s, ".2f"):>8} {_f(err, ".2e"):>12}  '
            f'{", ".join(w.limits_reached) or "none"}')
    short = {'slew': 'slew', 'luff_cylinder': 'luff', 'telescope': 'tele', 'winch': 'winch'}
    lines.append('effort (integral of |acceleration|, rad/s or m/s) and peak |rate| (rad/s or '
                 'm/s) per actuator:')
    lines.append(f'{"window":<14}' + ''.join(f'{"effort " + short[a]:>13}' for a in ACTUATORS)
                 + ''.join(f'{"peak " + short[a]:>12}' for a in ACTUATORS))
    for w in scores:
        if not w.peak_rate:
            continue
        lines.append(f'{w.label:<14}' + ''.join(f'{x:13.4f}' for x in w.effort_accel_integral)
                     + ''.join(f'{x:12.4f}' for x in w.peak_rate))
    for w in scores:
        for note in w.notes:
            lines.append(f'  {w.label}: {note}')
    return '\n'.join(lines)


def format_side_by_side(reports: list[tuple[str, list[WindowScore]]],
                        raw: list[WindowScore] | None = None) -> str:
    """Several runs of the same reference side by side: per window, each run's residual sway
    (its share of raw's, with raw), peak sway and move-time penalty; runs named 1, 2, ... in the
    order given (the key below the table)."""
    labels = list(dict.fromkeys(w.label for _, ws in reports for w in ws))
    by = [{w.label: w for w in ws} for _, ws in reports]
    raw_of = {w.label: w for w in raw or []}
    head = 'residual deg' + (' (share of raw)' if raw is not None else '') + \
        ', peak deg, penalty s'
    lines = [f'side by side: {head}', f'{"window":<14}' + ''.join(
        f' | {"run " + str(i + 1):<30}' for i in range(len(reports)))]
    for label in labels:
        cells = []
        for runs in by:
            w = runs.get(label)
            if w is None:
                cells.append(f' | {"(no such window)":<30}')
                continue
            share = ''
            if raw is not None:
                other = raw_of.get(label)
                base = other.residual_sway_deg if other else None
                share = f' ({_share(w.residual_sway_deg, base)})'
            cells.append(f' | {_f(w.residual_sway_deg, ".3f") + share + ", "}'
                         f'{_f(w.peak_sway_deg, ".2f")}, {_f(w.penalty_s, ".2f"):<6}'.ljust(33))
        lines.append(f'{label:<14}' + ''.join(cells))
    lines += [f'  run {i + 1}: {source}' for i, (source, _) in enumerate(reports)]
    return '\n'.join(lines)


def write_scores_json(reports: list[tuple[str, list[WindowScore]]], path: str | Path) -> Path:
    """The scores as JSON, one entry per source."""
    out = Path(path)
    text = json.dumps([{'source': s, 'windows': [asdict(w) for w in ws]} for s, ws in reports],
                      indent=2, allow_nan=False) + '\n'
    try:
        out.write_text(text)
    except OSError as err:
        raise CraneSimError(f'--json {out}: cannot write: {err.strerror}') from err
    return out


def reference_yaml(paths: list[Path], overrides: dict[str, Any]) -> str:
    """A params file of the control_profiles parameters of params files (overrides last), for
    custom_data."""
    given = node_parameters(read_params_files(paths), CONTROL_NODE) | overrides
    return dump_yaml({f'/**/{CONTROL_NODE}': {'ros__parameters': given}}, sort_keys=True)


def run_from_bag(bag: Path, params_files: list[Path] | None) -> tuple[
        Trajectory, DynamicsParams, DutyCycle, dict[str, Any]]:
    """A bag's run, crane and load, reference motion (unshaped) and crane_dynamics parameters:
    from params_files, else from what the bag stores.

    Raises:
        BagError: the bag stores no reference (and no params files are given), or its stored
            parameters disagree with their digest.
    """
    from crane_sim.bag.reader import BagReader
    from crane_sim.runs.trajectory import stored_parameters, trajectory_from_bag
    if params_files:
        sections = read_params_files(params_files)
    else:
        with BagReader(bag) as reader:
            custom = reader.metadata.custom_data
        if REFERENCE_KEY not in custom:
            raise BagError(f'{bag}: the bag stores no {REFERENCE_KEY} (the reference motion); '
                           'give the params files the run used (--params)')
        sections = {}
        for text in (stored_parameters(custom, bag), custom[REFERENCE_KEY]):
            doc = yaml.safe_load(text or '{}') or {}
            sections.update({k: v['ros__parameters'] for k, v in doc.items()})
    given = node_parameters(sections, DYNAMICS_NODE)
    params = DynamicsParams.from_parameters(given)
    run, _ = trajectory_from_bag(bag, params)
    return run, params, DutyCycle.from_parameters(node_parameters(sections, CONTROL_NODE)), given
