"""Sway metrics of a run: how much the load swings during each motion of the duty cycle and after.

A motion is one pulse of one actuator, found from the actuator rates (joint_states velocities
or the run's own columns, at their header stamps, never a bag's log times): it starts at the
last sample at rest before the actuator moves and stops at the first sample at rest after. An
actuator is at rest while its |rate| is at most RATE_TOLERANCE or, with rest_fraction, that
fraction of its largest |rate| in the run (so that a feedback controller's small corrections
count as rest, not as one long motion).

A motion's window runs from its start to the start of the next motion (of any actuator) or to
the end of the run; the part of the window after the motion stops is where its residual sway
is measured. A last window, "after cycle", runs from the stop of the last motion to the end of
the run. Explicit windows (start and end, s) replace the motions' windows: each is measured
whole, as a motion and as its residual (peaks and residual envelope over the window, settle
time from its start): for closed-loop runs, whose command is never zero.

Per window:
- peak during the motion: the largest |angle| from start to stop, for the rope angle from the
  vertical and its radial and tangential parts;
- residual sway: the mean of the sway's upper envelope after the motion stops. The envelope
  is the largest |angle| in each whole sway period (refined by a parabola through the largest
  sample and its neighbours), so a swing of constant amplitude A gives A, whatever the phase
  at which the samples fall;
- peak rope tension over the window and its dynamic factor, peak / (m g);
- the hook's distance from its rest point (below the tip, on the rope stretched by m g / k):
  peak during the motion, residual envelope after;
- settle time: from the stop until the rope angle stays below the threshold;
- the crane's stability (docs/model.md, "The crane on its outriggers"), with the stability
  outputs on: the least tipping margin d over the window (m, with its time and critical edge)
  and the greatest load moment utilisation u (with its time); the same over the whole run.

Everything is computed from a bag's messages (and the crane_dynamics parameters stored in it,
or given), or from an offline Trajectory; what a source lacks is named in one line each, and a
value that cannot be computed is None (JSON null), never NaN. No rclpy.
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
from crane_sim.bag.reader import BagReader
from crane_sim.contract import EDGE_NAMES, LOAD_MOMENT, LOAD_MOMENT_NAMES
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model.enums import Body, RopeModel
from crane_sim.model.params import DynamicsParams
from crane_sim.model.schema import ACTUATORS, DYNAMICS_NODE
from crane_sim.model.system import Trajectory
from crane_sim.params_file import node_parameters
from crane_sim.runs.trajectory import PARAMETERS_KEY, crane_prefix, stored_parameters
from crane_sim.timebase import NS, stamp_ns

Vec = npt.NDArray[np.float64]

DEFAULT_THRESHOLD_DEG = 1.0
RATE_TOLERANCE = 1e-9
"""An actuator is at rest while |rate| <= this (rad/s or m/s)."""


@dataclass(frozen=True)
class LoadInfo:
    """What the metrics need of the parameters: m (kg), g (m/s^2), the rope's static stretch
    m g / k (m; 0 for the rigid rope), and the hook-up point to centre of mass distance (m)."""

    mass_kg: float
    gravity_m_per_s2: float
    static_stretch_m: float
    hook_to_com_m: float

    @classmethod
    def from_params(cls, params: DynamicsParams) -> LoadInfo:
        """From a crane_dynamics parameter set."""
        m, g = params.load.mass_kg, params.gravity_m_per_s2
        stretch = m * g / params.rope.stiffness_n_per_m if params.rope.model is RopeModel.ELASTIC \
            else 0.0
        below = params.load.size_m[2] / 2 if params.load.model is Body.RIGID_BODY else 0.0
        return cls(m, g, stretch, below)


@dataclass(frozen=True)
class Signals:
    """Time series of one run; None where the source lacks them.

    Attributes:
        t_s: sample times (n,), s, increasing.
        rates: actuator rates (n, 4) in the order of schema.ACTUATORS, rad/s or m/s.
        rope_length_m: unstretched rope length l (n,), m.
        sway_rad: radial sway, tangential sway, rope angle from the vertical (n, 3), rad.
        tension_n: rope tension (n,), N.
        hook_m: hook-up point H (n, 3), m, world.
        tip_m: boom tip (n, 3), m, world.
        load: mass, gravity, static stretch (None: no parameters).
        missing: one line per quantity the source lacks, saying what and why.
        margin_m: the tipping margin d (n,), m, positive inside the pads' rectangle.
        utilisation: the load moment utilisation u (n,).
        critical_edge: the margin's edge (n,): 1 pads 1-2, 2 pads 2-3, 3 pads 3-4, 4 pads 4-1.
    """

    t_s: Vec
    rates: Vec
    rope_length_m: Vec | None
    sway_rad: Vec | None
    tension_n: Vec | None
    hook_m: Vec | None
    tip_m: Vec | None
    load: LoadInfo | None
    missing: tuple[str, ...] = ()
    margin_m: Vec | None = None
    utilisation: Vec | None = None
    critical_edge: Vec | None = None


@dataclass(frozen=True)
class Motion:
    """One pulse of one actuator: start and stop, s."""

    actuator: str
    start_s: float
    stop_s: float


@dataclass
class WindowMetrics:
    """The metrics of one window (a motion and what follows it, or the time after the cycle).

    Angles in degrees, tension in N, distances in m, times in s; None: not computable (notes
    says why).
    """

    label: str
    actuator: str | None
    start_s: float
    stop_s: float
    end_s: float
    peak_rope_angle_deg: float | None = None
    peak_radial_deg: float | None = None
    peak_tangential_deg: float | None = None
    residual_rope_angle_deg: float | None = None
    residual_radial_deg: float | None = None
    residual_tangential_deg: float | None = None
    residual_periods: int = 0
    settle_time_s: float | None = None
    peak_tension_n: float | None = None
    dynamic_factor: float | None = None
    peak_hook_offset_m: float | None = None
    residual_hook_offset_m: float | None = None
    least_margin_m: float | None = None
    least_margin_s: float | None = None
    least_margin_edge: str | None = None
    greatest_utilisation: float | None = None
    greatest_utilisation_s: float | None = None
    notes: list[str] = field(default_factory=list)


@dataclass
class SwayReport:
    """The metrics of a run: one WindowMetrics per motion, then the time after the cycle."""

    source: str
    threshold_deg: float
    sway_period_s: float | None
    windows: list[WindowMetrics]
    cannot_compute: list[str]
    stability: WindowMetrics | None = None
    """The stability figures over the whole run (least margin, greatest utilisation, their
    times); None without the stability outputs."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping: non-finite numbers become None."""
        return _finite(asdict(self))


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


# -- the pieces ------------------------------------------------------------------------------

def rest_tolerances(rates: Vec, tolerance: float = RATE_TOLERANCE,
                    rest_fraction: float = 0.0) -> Vec:
    """The |rate| (4,) at or below which each actuator is at rest: tolerance, or rest_fraction
    of the actuator's largest |rate| over rates (n, 4) if that is larger (rad/s or m/s).

    Raises:
        ParameterError: rest_fraction not in [0, 1).
    """
    if not 0.0 <= rest_fraction < 1.0:
        raise ParameterError(f'rest_fraction = {rest_fraction!r}: allowed: a number in [0, 1)')
    peaks = np.max(np.abs(rates), axis=0) if len(rates) else np.zeros(4)
    return np.maximum(tolerance, rest_fraction * peaks)


def find_motions(t_s: Vec, rates: Vec, tolerance: float = RATE_TOLERANCE,
                 rest_fraction: float = 0.0) -> list[Motion]:
    """Every pulse of every actuator, ordered by start.

    Args:
        t_s: sample times (n,), s.
        rates: actuator rates (n, 4), rad/s or m/s.
        tolerance: |rate| at or below this counts as at rest.
        rest_fraction: |rate| at or below this fraction of the actuator's largest |rate|
            counts as at rest too (0: only tolerance).
    Returns:
        The motions; a pulse still running at the end of the run stops at the last sample.
    Raises:
        ParameterError: rest_fraction not in [0, 1).
    """
    rest = rest_tolerances(rates, tolerance, rest_fraction)
    motions = []
    for i, actuator in enumerate(ACTUATORS):
        moving = np.abs(rates[:, i]) > rest[i]
        k = 0
        n = len(t_s)
        while k < n:
            if not moving[k]:
                k += 1
                continue
            first = k
            while k < n and moving[k]:
                k += 1
            start = t_s[max(first - 1, 0)]
            stop = t_s[min(k, n - 1)]
            motions.append(Motion(actuator, float(start), float(stop)))
    return sorted(motions, key=lambda m: (m.start_s, ACTUATORS.index(m.actuator)))


def envelope(t_s: Vec, x: Vec, period_s: float) -> Vec:
    """Upper envelope of |x|: its largest value in each whole period from t_s[0].

    The largest sample of each period is refined by the parabola through it and its
    neighbours (samples outside the period included), so the envelope of a sampled sinusoid is
    its amplitude to a small fraction of the sampling error.

    Args:
        t_s: sample times (n,), s, increasing.
        x: the signal (n,).
        period_s: the sway period, s.
    Returns:
        One value per whole period in [t_s[0], t_s[-1]] (possibly none).
    """
    if len(t_s) < 2 or not period_s > 0:
        return np.zeros(0)
    absx = np.abs(x)
    count = int(math.floor((t_s[-1] - t_s[0]) / period_s + 1e-9))
    values = []
    for j in range(count):
        lo = t_s[0] + j * period_s
        inside = np.nonzero((t_s >= lo - 1e-12) & (t_s <= lo + period_s + 1e-12))[0]
        if len(inside) == 0:
            continue
        k = int(inside[np.argmax(absx[inside])])
        peak = float(absx[k])
        if 0 < k < len(x) - 1:
            a, b, c = absx[k - 1], absx[k], absx[k + 1]
            curve = a - 2 * b + c
            if curve < 0:
                offset = 0.5 * (a - c) / curve
                if abs(offset) <= 1.0:
                    peak = float(b - 0.25 * (a - c) * offset)
        values.append(peak)
    return np.array(values)


def sway_period(signals: Signals, lo: int, hi: int) -> float | None:
    """The sway period (s) over samples lo..hi: from the zero crossings of the larger swing
    component, and never below the simple pendulum's 2 pi sqrt((l + m g / k) / g).

    None without sway data or a rope length.
    """
    model = None
    if signals.rope_length_m is not None:
        stretch = signals.load.static_stretch_m if signals.load else 0.0
        g = signals.load.gravity_m_per_s2 if signals.load else 9.81
        length = float(signals.rope_length_m[lo]) + stretch
        if length > 0 and g > 0:
            model = 2 * math.pi * math.sqrt(length / g)
    if signals.sway_rad is None or hi - lo < 3:
        return model
    t = signals.t_s[lo:hi + 1]
    parts = signals.sway_rad[lo:hi + 1, :2]
    part = parts[:, int(np.argmax(np.std(parts, axis=0)))]
    part = part - part.mean()
    sign = np.signbit(part)
    cross = np.nonzero(sign[1:] != sign[:-1])[0]
    if len(cross) >= 3:
        step = part[cross] / (part[cross] - part[cross + 1])
        times = t[cross] + (t[cross + 1] - t[cross]) * step
        # Every other crossing: a whole period, whatever offset the mean leaves.
        data = float(np.median(times[2:] - times[:-2]))
        return data if model is None else max(data, model)
    return model


def _span(t_s: Vec, start: float, stop: float) -> tuple[int, int]:
    """Indices lo, hi of the samples in [start, stop] (hi < lo: none)."""
    lo = int(np.searchsorted(t_s, start - 1e-9, side='left'))
    hi = int(np.searchsorted(t_s, stop + 1e-9, side='right')) - 1
    return lo, hi


def _deg(value: float) -> float:
    return math.degrees(value)


def _settle(t: Vec, angle: Vec, threshold: float, period: float) -> float | None:
    """Time from t[0] until |angle| stays below threshold; None if it is still above within
    the last period of the window."""
    above = np.nonzero(np.abs(angle) > threshold)[0]
    if len(above) == 0:
        return 0.0
    k = int(above[-1])
    if k == len(t) - 1 or t[-1] - t[k] < period:
        return None
    a, b = abs(angle[k]), abs(angle[k + 1])
    cross = t[k] + (t[k + 1] - t[k]) * (a - threshold) / (a - b) if a != b else t[k]
    return float(cross - t[0])


def _hook_offset(signals: Signals) -> Vec | None:
    if signals.hook_m is None or signals.tip_m is None or signals.rope_length_m is None \
            or signals.load is None:
        return None
    rest = signals.tip_m.copy()
    rest[:, 2] -= signals.rope_length_m + signals.load.static_stretch_m
    return np.linalg.norm(signals.hook_m - rest, axis=1)


# -- the report ------------------------------------------------------------------------------

def check_windows(windows: list[tuple[float, float]], t_s: Vec) -> None:
    """Refuse an explicit window that is empty, reversed or outside the run.

    Raises:
        ParameterError: naming the window (START:END, s) and the run's span.
    """
    first, last = float(t_s[0]), float(t_s[-1])
    for start, end in windows:
        if not (math.isfinite(start) and math.isfinite(end) and first - 1e-9 <= start < end
                <= last + 1e-9):
            raise ParameterError(
                f'--window {start:g}:{end:g} s: allowed: START < END within the run, '
                f'[{first:g}, {last:g}] s')


def window_metrics(signals: Signals, start_s: float, end_s: float, *,
                   threshold_deg: float = DEFAULT_THRESHOLD_DEG,
                   label: str | None = None) -> WindowMetrics:
    """The metrics of one explicit window [start_s, end_s] (s), measured whole: peaks and
    residual envelope over the window, settle time from start_s, peak tension over it.

    Raises:
        ParameterError: a window outside the run, reversed or empty; threshold_deg not > 0.
    """
    _check_threshold(threshold_deg)
    check_windows([(start_s, end_s)], signals.t_s)
    return _window(signals, _hook_offset(signals), threshold_deg,
                   label or f'{start_s:g}:{end_s:g} s', None, start_s, end_s, end_s,
                   residual_from=start_s)


def _check_threshold(threshold_deg: float) -> None:
    if not (math.isfinite(threshold_deg) and threshold_deg > 0):
        raise ParameterError(f'threshold_deg = {threshold_deg!r} deg: allowed: a number > 0')


def sway_metrics(signals: Signals, *, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
                 source: str = '', windows: list[tuple[float, float]] | None = None,
                 rest_fraction: float = 0.0) -> SwayReport:
    """The metrics of every motion and of the time after the cycle, or of explicit windows.

    Args:
        signals: the run's time series.
        threshold_deg: the settle threshold on the rope angle, deg (> 0).
        source: what the signals came from, for the report.
        windows: (start, end) s of explicit windows (window_metrics), in place of the
            motions' windows; None or []: the motions.
        rest_fraction: at rest below this fraction of an actuator's largest |rate|
            (find_motions).
    Raises:
        ParameterError: threshold_deg not > 0 or not finite, a window outside the run,
            rest_fraction not in [0, 1).
    """
    _check_threshold(threshold_deg)
    t = signals.t_s
    if windows:
        check_windows(windows, t)
        lo, hi = _span(t, windows[0][0], windows[0][1])
        return SwayReport(source, threshold_deg, sway_period(signals, lo, hi),
                          [window_metrics(signals, a, b, threshold_deg=threshold_deg)
                           for a, b in windows], list(signals.missing),
                          _whole_run_stability(signals))
    motions = find_motions(t, signals.rates, rest_fraction=rest_fraction)
    windows: list[tuple[str, str | None, float, float, float]] = []
    counts: dict[str, int] = {}
    for i, motion in enumerate(motions):
        counts[motion.actuator] = counts.get(motion.actuator, 0) + 1
        end = motions[i + 1].start_s if i + 1 < len(motions) else float(t[-1])
        windows.append((f'{motion.actuator} #{counts[motion.actuator]}', motion.actuator,
                        motion.start_s, motion.stop_s, end))
    last_stop = max((m.stop_s for m in motions), default=float(t[0]))
    windows.append(('after cycle', None, last_stop, last_stop, float(t[-1])))

    cannot = list(signals.missing)
    if not motions:
        cannot.append('motions: every actuator rate is zero: the whole run is the window '
                      '"after cycle"')
    hook_offset = _hook_offset(signals)
    lo_all, _ = _span(t, last_stop, float(t[-1]))
    period_all = sway_period(signals, lo_all, len(t) - 1)
    rows = [_window(signals, hook_offset, threshold_deg, *w) for w in windows]
    return SwayReport(source, threshold_deg, period_all, rows, cannot,
                      _whole_run_stability(signals))


def _stability(signals: Signals, row: WindowMetrics, lo: int, hi: int) -> None:
    """The least margin and greatest utilisation over samples lo..hi into row."""
    if hi < lo:
        return
    t = signals.t_s
    if signals.margin_m is not None:
        k = lo + int(np.argmin(signals.margin_m[lo:hi + 1]))
        row.least_margin_m, row.least_margin_s = float(signals.margin_m[k]), float(t[k])
        if signals.critical_edge is not None:
            row.least_margin_edge = EDGE_NAMES.get(int(round(float(signals.critical_edge[k]))))
    if signals.utilisation is not None:
        k = lo + int(np.argmax(signals.utilisation[lo:hi + 1]))
        row.greatest_utilisation = float(signals.utilisation[k])
        row.greatest_utilisation_s = float(t[k])


def _whole_run_stability(signals: Signals) -> WindowMetrics | None:
    if signals.margin_m is None and signals.utilisation is None:
        return None
    t = signals.t_s
    row = WindowMetrics('whole run', None, float(t[0]), float(t[-1]), float(t[-1]))
    _stability(signals, row, 0, len(t) - 1)
    return row


def _window(signals: Signals, hook_offset: Vec | None, threshold_deg: float, label: str,
            actuator: str | None, start: float, stop: float, end: float,
            residual_from: float | None = None) -> WindowMetrics:
    """Peaks over [start, stop], residual over [residual_from (default stop), end]."""
    t = signals.t_s
    row = WindowMetrics(label, actuator, start, stop, end)
    after = stop if residual_from is None else residual_from
    m_lo, m_hi = _span(t, start, stop)
    r_lo, r_hi = _span(t, after, end)
    w_lo, w_hi = _span(t, start, end)
    moving = m_hi > m_lo
    resting = r_hi > r_lo
    sway = signals.sway_rad
    if sway is not None and moving:
        peaks = np.max(np.abs(sway[m_lo:m_hi + 1]), axis=0)
        row.peak_radial_deg, row.peak_tangential_deg, row.peak_rope_angle_deg = (
            _deg(float(p)) for p in peaks)
    period = sway_period(signals, r_lo, r_hi) if resting else None
    if not resting:
        row.notes.append(f'no residual window: the next motion starts at {end:.2f} s, before '
                         'or as this one stops' if actuator else 'no time after the last motion')
    elif period is None:
        row.notes.append('no sway period: the source has neither sway nor rope length')
    elif sway is not None:
        tr = t[r_lo:r_hi + 1]
        envelopes = [envelope(tr, sway[r_lo:r_hi + 1, j], period) for j in range(3)]
        row.residual_periods = len(envelopes[2])
        if row.residual_periods == 0:
            row.notes.append(f'residual window of {end - after:.2f} s is shorter than one sway '
                             f'period ({period:.2f} s)')
        else:
            row.residual_radial_deg, row.residual_tangential_deg, row.residual_rope_angle_deg = (
                _deg(float(e.mean())) for e in envelopes)
        row.settle_time_s = _settle(tr, sway[r_lo:r_hi + 1, 2], math.radians(threshold_deg),
                                    period)
        if row.settle_time_s is None:
            row.notes.append(f'sway above {threshold_deg:g} deg within the last sway period of '
                             'the window: not settled')
    if signals.tension_n is not None and w_hi >= w_lo:
        row.peak_tension_n = float(np.max(signals.tension_n[w_lo:w_hi + 1]))
        if signals.load is not None:
            static = signals.load.mass_kg * signals.load.gravity_m_per_s2
            row.dynamic_factor = row.peak_tension_n / static if static > 0 else None
    _stability(signals, row, w_lo, w_hi)
    if hook_offset is not None:
        if moving:
            row.peak_hook_offset_m = float(np.max(hook_offset[m_lo:m_hi + 1]))
        if resting and period is not None:
            values = envelope(t[r_lo:r_hi + 1], hook_offset[r_lo:r_hi + 1], period)
            if len(values):
                row.residual_hook_offset_m = float(values.mean())
    return row


# -- sources ---------------------------------------------------------------------------------

def signals_from_trajectory(trajectory: Trajectory, params: DynamicsParams) -> Signals:
    """The signals of an offline run (or of a run rebuilt from a bag)."""
    return Signals(
        t_s=trajectory.t,
        rates=np.column_stack([trajectory[f'{a}_rate'] for a in ACTUATORS]),
        rope_length_m=trajectory['winch'].copy(),
        sway_rad=np.column_stack([trajectory['sway_radial'], trajectory['sway_tangential'],
                                  trajectory['rope_angle']]),
        tension_n=trajectory['tension'].copy(),
        hook_m=trajectory.vector('hook'),
        tip_m=trajectory.vector('tip'),
        load=LoadInfo.from_params(params),
        **_stability_columns(trajectory, params))


def _stability_columns(trajectory: Trajectory, params: DynamicsParams) -> dict[str, Any]:
    """margin_m, utilisation, critical_edge of a run with the stability outputs on (its
    columns are zero with them off: then none)."""
    if not params.stability.outputs:
        return {}
    return {'margin_m': trajectory['tipping_margin'].copy(),
            'utilisation': trajectory['utilisation'].copy(),
            'critical_edge': trajectory['critical_edge'].copy()}


def _stored_params(text: str) -> DynamicsParams:
    doc = yaml.safe_load(text)
    sections = {k: v['ros__parameters'] for k, v in doc.items()}
    return DynamicsParams.from_parameters(node_parameters(sections, DYNAMICS_NODE))


def signals_from_bag(path: str | Path, params: DynamicsParams | None = None,
                     namespace: str | None = None) -> Signals:
    """The signals of a bag of crane_sim's topics: offline, recorded or replayed.

    Samples are the header stamps present on joint_states and on every other topic read
    (load/sway, rope/wrench, load/hook, boom/tip), each stamp once (a looped replay repeats
    them).

    Args:
        path: bag folder or .mcap file.
        params: the crane and load; default the crane_dynamics parameters stored in the bag.
        namespace: the crane's namespace; default the first that has joint_states.
    Raises:
        BagError: unreadable, or no joint_states (the motions cannot be found without them).
    """
    wanted = {'sway': 'load/sway', 'wrench': 'rope/wrench', 'hook': 'load/hook',
              'tip': 'boom/tip'}
    optional = {'load_moment': LOAD_MOMENT.name}   # read where the bag has it
    missing = []
    with BagReader(path) as reader:
        if params is None:
            text = stored_parameters(reader.metadata.custom_data, path)
            if text is None:
                missing.append(f'dynamic factor, hook distance from rest: the bag stores no '
                               f'{PARAMETERS_KEY} (mass, rope stiffness); give --params')
            else:
                params = _stored_params(text)
        names = {t.name for t in reader.topics}
        prefix = crane_prefix(names, ('joint_states',), namespace)
        if prefix is None:
            raise BagError(f'{path}: no joint_states topic: the motions cannot be found without '
                           'the actuator rates')
        present = {key: prefix + topic for key, topic in (wanted | optional).items()
                   if prefix + topic in names}
        for key, topic in wanted.items():
            if key not in present:
                what = {'sway': 'sway angles (peak, residual, settle time)',
                        'wrench': 'rope tension and dynamic factor',
                        'hook': 'hook distance from rest', 'tip': 'hook distance from rest'}[key]
                missing.append(f'{what}: the bag has no {prefix}{topic}')
        data: dict[str, dict[int, Any]] = {key: {} for key in ('joints', *present)}
        topic_key = {prefix + 'joint_states': 'joints', **{v: k for k, v in present.items()}}
        for msg in reader.messages(topics=list(topic_key)):
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            data[topic_key[msg.topic]].setdefault(stamp_ns(decoded.header.stamp), decoded)
    stamps = sorted(set.intersection(*(set(d) for d in data.values())))
    if len(stamps) < 2:
        raise BagError(f'{path}: fewer than two stamps common to ' + ', '.join(
            [prefix + 'joint_states', *present.values()]))
    n = len(stamps)
    rates, length = np.zeros((n, 4)), np.zeros(n)
    for k, stamp in enumerate(stamps):
        joints = data['joints'][stamp]
        index = {name: i for i, name in enumerate(joints.name)}
        for i, name in enumerate(ACTUATORS):
            if name in index and len(joints.velocity) > index[name]:
                rates[k, i] = joints.velocity[index[name]]
        if 'winch' in index:
            length[k] = joints.position[index['winch']]

    def series(key: str, get: Any) -> Vec | None:
        if key not in present:
            return None
        return np.array([get(data[key][s]) for s in stamps], dtype=float)

    wrench = series('wrench', lambda m: (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z))
    moment = series('load_moment', _load_moment_values)
    indicator = {} if moment is None else {
        'margin_m': moment[:, LOAD_MOMENT_NAMES.index('tipping_margin_m')],
        'utilisation': moment[:, LOAD_MOMENT_NAMES.index('utilisation')],
        'critical_edge': moment[:, LOAD_MOMENT_NAMES.index('critical_edge')]}
    return Signals(
        t_s=np.array(stamps, dtype=float) / NS, rates=rates, rope_length_m=length,
        sway_rad=series('sway', lambda m: (m.vector.x, m.vector.y, m.vector.z)),
        tension_n=None if wrench is None else np.linalg.norm(wrench, axis=1),
        hook_m=series('hook', lambda m: (m.point.x, m.point.y, m.point.z)),
        tip_m=series('tip', lambda m: (m.point.x, m.point.y, m.point.z)),
        load=None if params is None else LoadInfo.from_params(params),
        missing=tuple(dict.fromkeys(missing)), **indicator)


def _load_moment_values(msg: Any) -> list[float]:
    """crane/load_moment's values in the order of LOAD_MOMENT_NAMES, by name.

    Raises:
        BagError: a name of LOAD_MOMENT_NAMES is missing (not crane_sim's load moment).
    """
    index = {name: i for i, name in enumerate(msg.name)}
    try:
        return [float(msg.position[index[name]]) for name in LOAD_MOMENT_NAMES]
    except (KeyError, IndexError) as err:
        raise BagError(f'{LOAD_MOMENT.name} names {list(msg.name)}, not '
                       f"{list(LOAD_MOMENT_NAMES)}: not crane_sim's load moment") from err


def find_bags(path: str | Path) -> list[Path]:
    """The bags a BAG_OR_RUN argument names: a bag folder or .mcap file itself, the `bag`
    folder of a run's output, or every bag folder directly inside a folder (e.g. paper/bags).

    Raises:
        BagError: the path does not exist or holds no bag.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path} does not exist')
    if path.is_file() or (path / 'metadata.yaml').is_file():
        return [path]
    if (path / 'bag' / 'metadata.yaml').is_file():
        return [path / 'bag']
    inside = sorted(p for p in path.iterdir() if (p / 'metadata.yaml').is_file())
    if not inside:
        raise BagError(f'{path}: not a bag, and holds no bag (a folder with metadata.yaml)')
    return inside


# -- presentation ----------------------------------------------------------------------------

def _fmt(value: float | None, spec: str) -> str:
    return 'n/a' if value is None or not math.isfinite(value) else format(value, spec)


def format_report(report: SwayReport) -> str:
    """The report as a text table, then one line per quantity that cannot be computed."""
    period = _fmt(report.sway_period_s, '.3f')
    lines = [f'{report.source}: sway period {period} s, settle threshold '
             f'{report.threshold_deg:g} deg',
             f'{"window":<16}{"start":>7}{"stop":>7}{"end":>7} | {"peak angle":>10} '
             f'{"radial":>7} {"tang.":>7} | {"residual":>8} {"radial":>7} {"tang.":>7} '
             f'{"settle":>7} | {"peak T":>8} {"T/mg":>6} | {"hook peak":>9} {"resid.":>7}',
             f'{"":<16}{"s":>7}{"s":>7}{"s":>7} | {"deg":>10} {"deg":>7} {"deg":>7} | '
             f'{"deg":>8} {"deg":>7} {"deg":>7} {"s":>7} | {"N":>8} {"":>6} | {"m":>9} '
             f'{"m":>7}']
    for w in report.windows:
        lines.append(
            f'{w.label:<16}{w.start_s:7.2f}{w.stop_s:7.2f}{w.end_s:7.2f} | '
            f'{_fmt(w.peak_rope_angle_deg, ".3f"):>10} {_fmt(w.peak_radial_deg, ".3f"):>7} '
            f'{_fmt(w.peak_tangential_deg, ".3f"):>7} | '
            f'{_fmt(w.residual_rope_angle_deg, ".3f"):>8} '
            f'{_fmt(w.residual_radial_deg, ".3f"):>7} '
            f'{_fmt(w.residual_tangential_deg, ".3f"):>7} {_fmt(w.settle_time_s, ".2f"):>7} | '
            f'{_fmt(w.peak_tension_n, ".1f"):>8} {_fmt(w.dynamic_factor, ".3f"):>6} | '
            f'{_fmt(w.peak_hook_offset_m, ".4f"):>9} {_fmt(w.residual_hook_offset_m, ".4f"):>7}')
    if report.stability is not None:
        lines.append(f'{"window":<16} | {"least margin":>12} {"at":>7} {"edge":>5} | '
                     f'{"greatest u":>10} {"at":>7}')
        lines.append(f'{"":<16} | {"m":>12} {"s":>7} {"":>5} | {"":>10} {"s":>7}')
        for w in [*report.windows, report.stability]:
            lines.append(
                f'{w.label:<16} | {_fmt(w.least_margin_m, ".4f"):>12} '
                f'{_fmt(w.least_margin_s, ".2f"):>7} {w.least_margin_edge or "n/a":>5} | '
                f'{_fmt(w.greatest_utilisation, ".4f"):>10} '
                f'{_fmt(w.greatest_utilisation_s, ".2f"):>7}')
    for w in report.windows:
        for note in w.notes:
            lines.append(f'  {w.label}: {note}')
    for line in report.cannot_compute:
        lines.append(f'cannot compute {line}')
    return '\n'.join(lines)


def write_json(reports: list[SwayReport], path: str | Path) -> Path:
    """The reports as JSON (null where a value cannot be computed; never NaN)."""
    out = Path(path)
    text = json.dumps([r.to_dict() for r in reports], indent=2, allow_nan=False) + '\n'
    try:
        out.write_text(text)
    except OSError as err:
        raise CraneSimError(f'--json {out}: cannot write: {err.strerror}') from err
    return out
