"""
PNG figures and a one-line summary per run from bags of closed-loop runs (matplotlib, Agg).

usage: plot BAG [BAG ...] [-o DIR] [--band DEG] [--steady-after S]

Per bag (run), the paper's figures when the bag comes from the demos:
  RUN_angles.png  theta and beta vs time, estimate and truth (Figs 4, 6)
  RUN_effort.png  effort vs time: torque in N m or base force in N (Figs 5, 7)
  RUN_base.png    g_tilde and the base acceleration vs time (Fig 8)
  RUN_error.png   estimate - truth of theta, beta and g_tilde, samples matched by stamp
With several bags, overlay_*.png show all runs together (e.g. the four initial angles).
A figure is left out when the bag lacks its data (no truth: no error figure).
"""

import argparse
import math
from pathlib import Path
import sys

from matplotlib.figure import Figure
import numpy as np

from vdi_analysis.runs import load_run, run_summary, SETTLE_BAND
from vdi_common.actuation import MODE_ACCELERATION

TRUTH_STYLE = {'linestyle': '-', 'linewidth': 1.2}
ESTIMATE_STYLE = {'linestyle': ':', 'linewidth': 1.0}


def _label(runs, run, what):
    return what if len(runs) == 1 else f'{run.name} {what}'


def _new_figure(rows, title):
    figure = Figure(figsize=(8.0, 2.6 * rows), layout='constrained')
    axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    figure.suptitle(title)
    axes[-1].set_xlabel('time (s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return figure, axes


def _truth_and_estimate(ax, runs, colors, field, scale, ylabel):
    for run, color in zip(runs, colors):
        if 'truth' in run:
            ax.plot(run['truth']['t'], scale * run['truth'][field], color=color,
                    label=_label(runs, run, 'truth'), **TRUTH_STYLE)
        if 'estimate' in run:
            ax.plot(run['estimate']['t'], scale * run['estimate'][field], color=color,
                    label=_label(runs, run, 'estimate'), **ESTIMATE_STYLE)
    ax.set_ylabel(ylabel)
    ax.legend(loc='best', fontsize='small')


def angles_figure(runs, colors):
    """Return theta and beta vs time (degrees), truth solid, estimate dotted."""
    if not any('truth' in r or 'estimate' in r for r in runs):
        return None
    figure, (theta, beta) = _new_figure(2, 'Inclination')
    _truth_and_estimate(theta, runs, colors, 'theta', math.degrees(1.0), 'theta (deg)')
    _truth_and_estimate(beta, runs, colors, 'beta', math.degrees(1.0), 'beta (deg)')
    return figure


def effort_figure(runs, colors):
    """Return the commanded effort vs time (truth's applied effort when no command series)."""
    runs_with = [r for r in runs if 'effort' in r or 'truth' in r]
    if not runs_with:
        return None
    figure, (ax,) = _new_figure(1, 'Effort')
    for run, color in zip(runs, colors):
        series = run['effort'] if 'effort' in run else run['truth'] if 'truth' in run else None
        if series is not None:
            ax.plot(series['t'], series['effort'], color=color, label=run.name, **TRUTH_STYLE)
    units = sorted({r.effort_unit for r in runs_with})
    accelerating = runs_with[0].mode == MODE_ACCELERATION
    name = 'base force' if accelerating and len(units) == 1 else 'effort'
    ax.set_ylabel(f'{name} ({", ".join(units)})')
    if len(runs) > 1:
        ax.legend(loc='best', fontsize='small')
    return figure


def base_figure(runs, colors):
    """Return g_tilde (truth and estimate) and the base acceleration (truth) vs time."""
    if not any('truth' in r or 'estimate' in r for r in runs):
        return None
    figure, (g_tilde, acceleration) = _new_figure(2, 'Specific force at the base and base '
                                                     'acceleration')
    _truth_and_estimate(g_tilde, runs, colors, 'g_tilde', 1.0, 'g_tilde (m/s^2)')
    for run, color in zip(runs, colors):
        if 'truth' in run:
            acceleration.plot(run['truth']['t'], run['truth']['base_acceleration'], color=color,
                              label=_label(runs, run, 'horizontal'), **TRUTH_STYLE)
            if np.any(run['truth']['base_vertical_acceleration']):
                acceleration.plot(run['truth']['t'], run['truth']['base_vertical_acceleration'],
                                  color=color, label=_label(runs, run, 'vertical'),
                                  linestyle='--', linewidth=1.0)
    acceleration.set_ylabel('base acceleration (m/s^2)')
    if acceleration.lines:
        acceleration.legend(loc='best', fontsize='small')
    return figure


def error_figure(runs, colors):
    """Return estimate - truth of theta, beta (deg) and g_tilde, matched by stamp."""
    runs_with = [r for r in runs if 'truth' in r and 'estimate' in r]
    if not runs_with:
        return None
    figure, axes = _new_figure(3, 'Estimator error (estimate - truth)')
    for ax, (field, scale, ylabel) in zip(axes, (
            ('theta', math.degrees(1.0), 'theta error (deg)'),
            ('beta', math.degrees(1.0), 'beta error (deg)'),
            ('g_tilde', 1.0, 'g_tilde error (m/s^2)'))):
        for run, color in zip(runs, colors):
            if 'truth' in run and 'estimate' in run:
                t, error = run.error(field)
                ax.plot(t, scale * error, color=color, label=run.name, linewidth=0.8)
        ax.set_ylabel(ylabel)
        if len(runs) > 1:
            ax.legend(loc='best', fontsize='small')
    return figure


FIGURES = {'angles': angles_figure, 'effort': effort_figure, 'base': base_figure,
           'error': error_figure}


def write_figures(runs, output, prefix):
    """Write the figures of runs as output/PREFIX_KIND.png; return the paths written."""
    output.mkdir(parents=True, exist_ok=True)
    colors = [f'C{i % 10}' for i in range(len(runs))]
    written = []
    for kind, make in FIGURES.items():
        figure = make(runs, colors)
        if figure is not None:
            path = output / f'{prefix}_{kind}.png'
            figure.savefig(path, dpi=120)
            written.append(path)
    return written


def parse_arguments(argv):
    """Return the options of the command line."""
    parser = argparse.ArgumentParser(
        prog='plot', description='PNG figures (angles, effort, base, estimator error) and a '
        'one-line summary per run from rosbag2 bags of closed-loop runs.')
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='bag directories')
    parser.add_argument('-o', '--output', type=Path, default=Path('.'),
                        help='directory for the figures (default: current directory)')
    parser.add_argument('--band', type=float, default=math.degrees(SETTLE_BAND), metavar='DEG',
                        help='settle band half-width in degrees (default %(default)g)')
    parser.add_argument('--steady-after', type=float, metavar='S',
                        help='start of the steady RMS window in s (default: the settle time)')
    return parser.parse_args(argv)


def main(argv=None):
    """Write the figures, print the summaries; return the exit code."""
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    runs = []
    for path in options.bags:
        try:
            run = load_run(path)
        except (ValueError, OSError) as error:
            print(f'plot: {error}', file=sys.stderr)
            return 1
        for note in run.notes:
            print(f'plot: {note}', file=sys.stderr)
        runs.append(run)
    names = [run.name for run in runs]
    if len(set(names)) != len(names):
        for index, run in enumerate(runs):
            run.name = f'{index}_{run.name}'
    written = [p for run in runs for p in write_figures([run], options.output, run.name)]
    if len(runs) > 1:
        written += write_figures(runs, options.output, 'overlay')
    for path in written:
        print(f'plot: wrote {path}')
    for run in runs:
        if 'truth' in run or 'estimate' in run:
            summary = run_summary(run, math.radians(options.band), options.steady_after)
            print(summary.line())
    return 0
