"""
Region of attraction: sweep the initial angle against one parameter with the harness.

Each run starts at rest at beta0 and counts as recovered when the body did not fall and the
regulated angle (theta, or beta for the upright target) ends inside +-0.5 deg and stays there
from its settle time on. Writes roa.csv (one row per run), roa.md (the largest recovered angle
per parameter value and the grid of settle times) and roa.png into the output directory.
"""

import argparse
import csv
from dataclasses import replace
import math
import os
import sys
from types import SimpleNamespace

import numpy as np
from tqdm import tqdm

from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_common.actuation import ACTUATIONS
from vdi_controller.adaptive import true_parameters
from vdi_estimator import ESTIMATOR_MODES
from vdi_sim.plant import PlantParams

CONTROLLER_PARAMETERS = ('alpha', 'k', 'gamma', 'effort_limit', 'bounds_factor')
PLANT_PARAMETERS = ('mass', 'com_distance', 'inertia_com', 'damping')
SCENARIO_PARAMETERS = ('rate_hz', 'accel_noise_density', 'gyro_noise_density')
PARAMETERS = CONTROLLER_PARAMETERS + PLANT_PARAMETERS + SCENARIO_PARAMETERS
CSV_COLUMNS = ('parameter', 'value', 'angle_deg', 'recovered', 'fell', 'settle_time_s',
               'steady_rms_deg', 'peak_effort', 'effort_min', 'effort_max')


def with_parameter(scenario, name, value):
    """
    Return the scenario with one parameter of PARAMETERS set.

    gamma sets every diagonal entry; bounds_factor sets the projection box to
    [0, factor * Theta] with Theta from the nominal plant (the default PlantParams), so that a
    swept plant parameter tests the controller's robustness, not a retuned box.
    """
    if name in PLANT_PARAMETERS:
        return replace(scenario, plant=replace(scenario.plant, **{name: value}))
    if name in SCENARIO_PARAMETERS:
        return replace(scenario, **{name: value})
    if name not in CONTROLLER_PARAMETERS:
        raise ValueError(f'parameter must be one of {PARAMETERS}, got {name!r}')
    controller = dict(scenario.controller)
    size = 3 if scenario.mode == 'torque' else 4
    if name == 'gamma':
        controller['gamma'] = [value] * size
    elif name == 'bounds_factor':
        nominal = np.array(true_parameters(scenario.mode, PlantParams()))
        controller['theta_hat_min'] = [0.0] * size
        controller['theta_hat_max'] = list(value * nominal)
    else:
        controller[name] = value
    return replace(scenario, controller=controller)


def recovered(result):
    """Return True when the run did not fall and ended settled."""
    return not result.fell and math.isfinite(result.settle_time)


def run_at(scenario, angle):
    """Run the scenario from rest at beta0 = angle (rad)."""
    return run_closed_loop(replace(scenario, initial_beta=angle, initial_omega=0.0))


def largest_recoverable(scenario, low, high, step, resolution):
    """
    Return the largest angle (rad) up to which every angle on a grid recovers.

    Scan low, low + step, ... up to high; the first failure is then bracketed by bisection to
    `resolution`. Recovery need not be monotonic in the angle: this is the edge of the first
    hole, and recoveries beyond it are ignored. Return NaN if low itself does not recover.
    """
    good = math.nan
    angle = low
    while angle <= high + 1e-12:
        if not recovered(run_at(scenario, angle)):
            break
        good = angle
        angle += step
    else:
        return good
    if math.isnan(good):
        return good
    bad = angle
    while bad - good > resolution:
        middle = 0.5 * (good + bad)
        if recovered(run_at(scenario, middle)):
            good = middle
        else:
            bad = middle
    return good


def run_all(scenarios, workers=1, progress=None):
    """
    Return the results of the scenarios in order: objects with the ClosedLoopResult summary.

    Closed-form runs go through the batch harness, one batch per loop rate (a batch shares
    it), in `workers` processes; the fused estimator runs in the scalar harness.
    """
    results = [None] * len(scenarios)
    groups = {}
    for i, scenario in enumerate(scenarios):
        if scenario.estimator_mode == 'closed_form':
            groups.setdefault(scenario.rate_hz, []).append(i)
        else:
            results[i] = run_closed_loop(scenario)
            if progress is not None:
                progress.update()
    for indices in groups.values():
        batch = run_batch([scenarios[i] for i in indices], traces=False, workers=workers,
                          progress=progress)
        for j, i in enumerate(indices):
            results[i] = SimpleNamespace(**{name: column[j].item()
                                            for name, column in batch.summary.items()})
    return results


def sweep(scenario, parameter, values, angles, progress=None, workers=1):
    """Run every (value, angle) pair; return one dict per run with the CSV_COLUMNS."""
    pairs = [(value, angle) for value in values for angle in angles]
    scenarios = [replace(with_parameter(scenario, parameter, value),
                         initial_beta=math.radians(angle), initial_omega=0.0)
                 for value, angle in pairs]
    rows = []
    for (value, angle), result in zip(pairs, run_all(scenarios, workers, progress)):
        rows.append({
            'parameter': parameter, 'value': value, 'angle_deg': angle,
            'recovered': recovered(result), 'fell': result.fell,
            'settle_time_s': result.settle_time,
            'steady_rms_deg': math.degrees(result.steady_rms),
            'peak_effort': result.peak_effort, 'effort_min': result.effort_min,
            'effort_max': result.effort_max})
    return rows


def region_of_attraction(rows, values, angles):
    """Return {value: largest angle such that it and every smaller swept angle recovered}."""
    table = {}
    for value in values:
        largest = math.nan
        for angle in sorted(angles):
            row = next(r for r in rows if r['value'] == value and r['angle_deg'] == angle)
            if not row['recovered']:
                break
            largest = angle
        table[value] = largest
    return table


def write_csv(path, rows):
    with open(path, 'w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def write_markdown(path, rows, parameter, values, angles, roa, settings):
    lines = ['# Region of attraction', '', settings, '',
             'Largest initial angle from which every smaller swept angle also recovered '
             '(into +-0.5 deg and staying); cells give the settle time in s, `fell` or '
             '`no` (did not settle).', '',
             f'| {parameter} | largest recovered (deg) | '
             + ' | '.join(f'{a:g} deg' for a in angles) + ' |',
             '|---|---|' + '---|' * len(angles)]
    for value in values:
        cells = []
        for angle in angles:
            row = next(r for r in rows if r['value'] == value and r['angle_deg'] == angle)
            cells.append(f'{row["settle_time_s"]:.2f}' if row['recovered']
                         else ('fell' if row['fell'] else 'no'))
        largest = 'none' if math.isnan(roa[value]) else f'{roa[value]:g}'
        lines.append(f'| {value:g} | {largest} | ' + ' | '.join(cells) + ' |')
    with open(path, 'w') as stream:
        stream.write('\n'.join(lines) + '\n')


def write_plot(path, rows, parameter, values, angles, roa, settings):
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot

    figure, axes = pyplot.subplots(figsize=(8.0, 4.5))
    index = {value: i for i, value in enumerate(values)}
    good = [r for r in rows if r['recovered']]
    bad = [r for r in rows if not r['recovered']]
    if good:
        points = axes.scatter([r['angle_deg'] for r in good],
                              [index[r['value']] for r in good],
                              c=[r['settle_time_s'] for r in good], cmap='viridis', s=60)
        figure.colorbar(points, ax=axes, label='settle time into +-0.5 deg (s)')
    if bad:
        axes.scatter([r['angle_deg'] for r in bad], [index[r['value']] for r in bad],
                     marker='x', color='tab:red', s=60, label='not recovered')
        axes.legend(loc='upper right')
    for value, largest in roa.items():
        if not math.isnan(largest):
            axes.plot([min(angles), largest], [index[value]] * 2, color='0.6', zorder=0)
    axes.set_yticks(range(len(values)), [f'{v:g}' for v in values])
    axes.set_xlabel('initial angle beta0 (deg)')
    axes.set_ylabel(parameter)
    axes.set_title(settings, fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    pyplot.close(figure)


def parse_angles(text):
    """Return the angles of 'start:stop:step' (stop included) or a comma list, in deg."""
    if ':' in text:
        start, stop, step = (float(x) for x in text.split(':'))
        if step <= 0.0 or stop < start:
            raise argparse.ArgumentTypeError(f'need start <= stop and step > 0, got {text!r}')
        return [float(x) for x in np.round(np.arange(start, stop + 0.5 * step, step), 9)]
    return [float(x) for x in text.split(',')]


def parse_values(text):
    """Return the comma-separated values as floats ('inf' allowed)."""
    return [float(x) for x in text.split(',')]


def build_parser():
    parser = argparse.ArgumentParser(
        prog='sweep', description=__doc__.split('\n\n')[0],
        epilog='Example: sweep --param effort_limit --values 1000,1500 --angles 10:60:5 '
               '--bounds-factor 3 --out out/roa')
    parser.add_argument('--mode', choices=ACTUATIONS, default='torque')
    parser.add_argument('--target', choices=('dea', 'upright'), default='dea',
                        help='acceleration_target in acceleration mode')
    parser.add_argument('--angles', type=parse_angles, default=parse_angles('5:40:5'),
                        help="initial angles in deg: 'start:stop:step' or a comma list "
                             '(default 5:40:5)')
    parser.add_argument('--param', choices=PARAMETERS, default='effort_limit',
                        help='the swept parameter (default effort_limit)')
    parser.add_argument('--values', type=parse_values, default=[1000.0, 1500.0, math.inf],
                        help='comma-separated values of --param (default 1000,1500,inf)')
    parser.add_argument('--effort-limit', type=float, default=math.inf,
                        help='effort limit when it is not the swept parameter (default inf)')
    parser.add_argument('--bounds-factor', type=float, default=None,
                        help='projection box [0, F * Theta_nominal] when bounds_factor is not '
                             'swept (default: no box)')
    parser.add_argument('--duration', type=float, default=10.0, help='s per run (default 10)')
    parser.add_argument('--rate', type=float, default=100.0, help='loop rate in Hz')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-noise', action='store_true', help='noise-free sensors')
    parser.add_argument('--estimator', choices=ESTIMATOR_MODES, default='closed_form')
    parser.add_argument('--workers', type=int, default=1,
                        help='processes for the closed-form batches (default 1)')
    parser.add_argument('--out', required=True, help='output directory (created)')
    return parser


def main(argv=None):
    """Run the sweep of the command line; return the exit status."""
    args = build_parser().parse_args(argv)
    scenario = Scenario(mode=args.mode, duration=args.duration, rate_hz=args.rate,
                        seed=args.seed, estimator_mode=args.estimator,
                        controller={'acceleration_target': args.target})
    if args.no_noise:
        scenario = replace(scenario, accel_noise_density=0.0, gyro_noise_density=0.0)
    if args.param != 'effort_limit':
        scenario = with_parameter(scenario, 'effort_limit', args.effort_limit)
    if args.bounds_factor is not None and args.param != 'bounds_factor':
        scenario = with_parameter(scenario, 'bounds_factor', args.bounds_factor)
    try:
        for value in args.values:  # fail on a bad value before the long part
            run_closed_loop(replace(with_parameter(scenario, args.param, value), duration=0.0))
    except ValueError as error:
        print(f'sweep: {args.param}={value:g}: {error}', file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    # A bar on a terminal only (disable=None): in a pipe or a log it would be noise.
    with tqdm(total=len(args.values) * len(args.angles), unit='run', disable=None) as progress:
        rows = sweep(scenario, args.param, args.values, args.angles, progress, args.workers)
    roa = region_of_attraction(rows, args.values, args.angles)
    target = f' ({args.target})' if args.mode == 'acceleration' else ''
    settings = (f'{args.mode} mode{target}, {args.rate:g} Hz, {args.duration:g} s, '
                f'{"no noise" if args.no_noise else "datasheet noise"}, seed {args.seed}, '
                f'{args.estimator}')
    write_csv(os.path.join(args.out, 'roa.csv'), rows)
    write_markdown(os.path.join(args.out, 'roa.md'), rows, args.param, args.values,
                   args.angles, roa, settings)
    write_plot(os.path.join(args.out, 'roa.png'), rows, args.param, args.values, args.angles,
               roa, settings)
    for value in args.values:
        print(f'{args.param}={value:g}: largest recovered {roa[value]:g} deg')
    print(f'wrote roa.csv, roa.md, roa.png to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
