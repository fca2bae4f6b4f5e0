"""
Closed-loop runs read from bags, and their one-line summary (pure numpy, no rclpy).

A bag's series are found by message type, not topic name (any namespace):
PendulumState -> 'truth', Inclination -> 'estimate', EffortCommand -> 'effort', ControllerState
-> 'control'. Time is the header stamp (sample time, simulated when the sim publishes /clock) in
seconds from the first stamp of the run.

The summary of a run (`summarize`, reused by the demo): settle time = the first time after which
|theta| stays within the band (default +-0.5 deg) up to the end, inf if it never does or the body
fell; steady RMS = RMS of theta from then on (or from steady_after), NaN if not settled;
peak |effort|; fell. theta is the truth when the bag has it, else the estimate.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from vdi_analysis.bag import bag_topics, read_messages
from vdi_analysis.harness import settle_time
from vdi_common.actuation import EFFORT_UNITS
from vdi_controller.adaptive import STATUS_FALLEN

SETTLE_BAND = math.radians(0.5)
# kind: (message type, fields kept as arrays).
SERIES = {
    'truth': ('vdi_msgs/msg/PendulumState',
              ('mode', 'beta', 'omega', 'theta', 'phi', 'g_tilde', 'base_acceleration',
               'base_vertical_acceleration', 'effort', 'fallen')),
    'estimate': ('vdi_msgs/msg/Inclination', ('status', 'theta', 'theta_dot', 'theta_ddot',
                                              'g_tilde', 'phi', 'beta')),
    'effort': ('vdi_msgs/msg/EffortCommand', ('mode', 'effort')),
    'control': ('vdi_msgs/msg/ControllerState', ('status', 'mode', 'effort', 'saturated')),
}


@dataclass(eq=False)
class Run:
    """The series of one bag: series[kind] = {'topic', 'stamp' (ns), 't' (s), field arrays}."""

    name: str
    series: dict
    notes: list = field(default_factory=list)   # what the reader chose, for the user

    def __contains__(self, kind):
        """Return True if the bag has the series kind."""
        return kind in self.series

    def __getitem__(self, kind):
        """Return the series kind."""
        return self.series[kind]

    @property
    def mode(self):
        """Return the EffortCommand mode of the run (0 torque, 1 acceleration)."""
        for kind in ('effort', 'truth', 'control'):
            if kind in self and len(self[kind]['mode']):
                return int(self[kind]['mode'][0])
        return 0

    @property
    def effort_unit(self):
        """Return the unit of the effort: N m (torque) or N (acceleration)."""
        return EFFORT_UNITS.get(self.mode, '')

    def error(self, name):
        """Return (t, estimate - truth) of a field, samples matched by exact stamp."""
        estimate, truth = self['estimate'], self['truth']
        _, i, j = np.intersect1d(estimate['stamp'], truth['stamp'], return_indices=True)
        return estimate['t'][i], estimate[name][i] - truth[name][j]


def load_run(path, name=None):
    """Read the vdi series of the bag at path; raise ValueError if it has none."""
    path = Path(path)
    chosen, notes = {}, []
    topics = bag_topics(path)
    for kind, (msgtype, _) in SERIES.items():
        candidates = sorted(topic for topic, (t, _) in topics.items() if t == msgtype)
        if candidates:
            chosen[candidates[0]] = kind
        if len(candidates) > 1:
            notes.append(f'{path}: several {msgtype} topics, using {candidates[0]}')
    if not chosen:
        raise ValueError(f'{path}: no vdi_msgs topics (PendulumState, Inclination, '
                         'EffortCommand, ControllerState)')
    rows = {kind: ([], []) for kind in chosen.values()}
    for topic, _, _, message in read_messages(path, list(chosen)):
        kind = chosen[topic]
        stamps, values = rows[kind]
        stamps.append(message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
        values.append(tuple(getattr(message, key) for key in SERIES[kind][1]))
    series = {}
    for topic, kind in chosen.items():
        stamps, values = rows[kind]
        fields = SERIES[kind][1]
        table = np.array(values, dtype=float).reshape(len(values), len(fields))
        series[kind] = {'topic': topic, 'stamp': np.array(stamps, dtype=np.int64),
                        **{key: table[:, i] for i, key in enumerate(fields)}}
    starts = [s['stamp'][0] for s in series.values() if len(s['stamp'])]
    origin = min(starts) if starts else 0
    for values in series.values():
        values['t'] = (values['stamp'] - origin) * 1e-9
    return Run(name=name or path.name, series=series, notes=notes)


@dataclass(frozen=True)
class RunSummary:
    """The numbers of one run; angles in rad, times in s."""

    name: str
    settle_time: float        # inf: not settled (or fell)
    steady_rms: float         # NaN when not settled
    peak_effort: float        # max |effort|, NaN without effort data
    fell: bool
    duration: float
    band: float = SETTLE_BAND
    angle_source: str = 'truth'
    effort_unit: str = ''

    def line(self):
        """Return the summary as one line of text."""
        band = f'+-{math.degrees(self.band):g} deg'
        settled = (f'settled into {band} at {self.settle_time:.2f} s'
                   if math.isfinite(self.settle_time) else f'not settled into {band}')
        rms = ('n/a' if math.isnan(self.steady_rms)
               else f'{math.degrees(self.steady_rms):.3f} deg')
        return (f'{self.name}: {settled}, steady theta RMS {rms} ({self.angle_source}), '
                f'peak |effort| {self.peak_effort:.1f} {self.effort_unit}'.rstrip() +
                f', fell: {"yes" if self.fell else "no"} ({self.duration:.2f} s)')


def summarize(name, t, angle, effort, fell, band=SETTLE_BAND, steady_after=None, **labels):
    """
    Return the RunSummary of a run from its arrays.

    t, angle: sample times (s) and the regulated angle (rad); effort: the efforts (any times);
    fell: the body fell during the run. steady_after: start (s) of the RMS window, None for
    the settle time. labels: angle_source, effort_unit of the summary line.
    """
    t = np.asarray(t, dtype=float)
    angle = np.asarray(angle, dtype=float)
    effort = np.asarray(effort, dtype=float)
    settled = settle_time(t, angle, band, fell) if len(t) else math.inf
    start = settled if steady_after is None else steady_after
    steady = angle[t >= start] if math.isfinite(start) else angle[:0]
    return RunSummary(
        name=name, settle_time=settled,
        steady_rms=float(np.sqrt(np.mean(steady ** 2))) if len(steady) else math.nan,
        peak_effort=float(np.max(np.abs(effort))) if len(effort) else math.nan,
        fell=bool(fell), duration=float(t[-1] - t[0]) if len(t) else 0.0, band=band,
        **labels)


def run_summary(run, band=SETTLE_BAND, steady_after=None):
    """Return the RunSummary of a Run: theta of the truth (else the estimate), its efforts."""
    source = 'truth' if 'truth' in run else 'estimate'
    if source not in run:
        raise ValueError(f'{run.name}: no PendulumState or Inclination series to summarize')
    angle = run[source]
    effort = next((run[k]['effort'] for k in ('effort', 'truth', 'control') if k in run), [])
    fell = ('truth' in run and bool(run['truth']['fallen'].any())) or \
        ('control' in run and bool((run['control']['status'] == STATUS_FALLEN).any()))
    return summarize(run.name, angle['t'], angle['theta'], effort, fell, band, steady_after,
                     angle_source=source, effort_unit=run.effort_unit)
