"""
tune: gains for an identified plant, searched with the batch harness under datasheet noise.

usage: tune --model learned.yaml --effort-limit N -o tuned.yaml [--workers N]

Torque mode. Θ̂ starts at the identified Θ (learned.yaml's theta_hat_initial) and the grid
searches α, k = rate · I_O (the filtered error's decay rate, so the grid scales with the plant),
Γ (the same on every element) and the projection box [(1 − w) Θ, (1 + w) Θ]. Each candidate runs
on the identified plant and on two plants at the edges of what one recovery identifies (m r_C and
I_O ±2 % the opposite ways, K_d ∓2 N m s/rad), `--seeds` seeds each:

* from 10° with the effort limit: the settle time into ±0.5° (the largest) and the steady θ RMS
  over the second half (the mean);
* from `--large-angle` (45°) with `--large-limit` (1000 N m): it must recover (settle) on all.

Then the fastest of those fixed gains (SETTLED_SEARCHED, within `--settle-target` if given) run
again with each settled gain set of a second grid (settled_alpha, settled_k = rate · I_O; the
bands, dwell and filter of the preset): the law drops to them once the loop has settled and
returns at once when the error grows (vdi_controller.adaptive).

A candidate qualifies when every run settles and its mean steady RMS is at most the budget:
`--max-steady-rms`, by default issue 14's 0.10° (the node's preset on the same runs is printed
alongside). Of those the fastest settle wins (then the lower RMS); with `--settle-target` the
lowest RMS of those that settle within it. The output sets the torque preset (alpha, k, gamma,
theta_hat_initial, theta_hat_min, theta_hat_max, effort_limit and the settled gain set, 0 when
fixed gains won) of /**/vdi_controller; load it after config/vdi.yaml.

What the gains can do. Linearized with Θ̂ = Θ the loop is I_O θ̈ = −K θ_m − B θ̇ + m r_C g θ
with K = m r_C g + k α, B = k + α I_O, θ_m = θ + n and n the closed form's white noise
(σ_θ = 0.735° a sample at 100 Hz). Its closed-loop poles are α and k / I_O, and the steady
variance of θ is σ_θ² dt (K / I_O)² / (2 a b (a + b)) for poles a, b: at least
σ_θ² dt a / 2 · (K / (K − m r_C g))² for the slower pole a, whatever the faster. Settling from 10°
into 0.5° within 1.0 s at 600 N m needs a ≈ 4 (the saturated start takes ~0.2 s; measured
0.93-0.97 s at α = 4, 1.03-1.08 s at 3.5), so RMS ≥ 0.735° √(4 · 0.01 / 2) = 0.104° for any
fixed gains on the closed form (measured mean 0.109-0.113°). The bound is for fixed gains: the
settled set keeps the transient's settle and lowers the slow pole to settled_alpha (k / I_O
stays large), so RMS ≈ 0.735° √(a dt / 2) = 0.052° at a = 1 (measured on held-out plants:
mean 0.056°, 0.03-0.08° a run, one of 24 at 0.12°: a 5 s window of a 1 s loop is short).
With the fused estimator, whose θ is quiet, the gyro's noise dominates instead and a small α
passes more of it (rate noise not shared by θ reaches θ through 1 / (s + α), at least
σ_ω √(dt / (2 α))): the settled set would add RMS there (0.013-0.018° → 0.016-0.032° measured
on the default plant), so the controller settles only on an estimate noisier than
`settle_min_sd` (0.1°: the closed form, not fused), and the file serves both.
"""

import argparse
from dataclasses import dataclass
import itertools
import math
import sys

import numpy as np
from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import Scenario
from vdi_analysis.parameter_files import node_parameters
from vdi_controller.parameters import mode_parameter_document
from vdi_controller.presets import NO_SCHEDULE, PRESETS
from vdi_sim.plant import PlantParams
import yaml

ALPHAS = (3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 8.0)
RATES = (3.0, 4.0, 5.0, 6.0, 8.0, 12.0, 20.0, 40.0)   # k / I_O in 1/s
GAMMAS = (0.0, 30.0)
BOX_WIDTHS = (0.2,)
# The settled gain set: alpha >= 1 bounds the offset b / alpha a gyro bias b gives; k / I_O
# <= 40 (0.4 a sample at 100 Hz) keeps the fast pole well inside the sampled loop's reach.
SETTLED_ALPHAS = (1.0, 1.5, 2.0)
SETTLED_RATES = (20.0, 40.0)
SETTLED_SEARCHED = 8            # fastest-settling fixed gains given a settled set each
DEFAULT_MAX_STEADY_RMS = math.radians(0.10)    # issue 14's budget
SCHEDULE_NAMES = tuple(NO_SCHEDULE)
IDENTIFIED_SPREAD = 0.02        # relative, m r_C and I_O
DAMPING_SPREAD = 2.0            # N m s/rad
TORQUE_PRESET = PRESETS['torque']


def equivalent_plant(theta, gravity=9.81):
    """
    Return a PlantParams whose torque-mode dynamics are those of Θ = [K_d, m r_C, I_O].

    Torque mode depends on Θ only; r_C = I_O / (2 m r_C) makes I_C = I_O / 2 > 0.
    """
    damping, mass_com, inertia = (float(v) for v in theta)
    if not (mass_com > 0.0 and inertia > 0.0):
        raise ValueError(f'need m r_C > 0 and I_O > 0, got {list(theta)}')
    com = 0.5 * inertia / mass_com
    return PlantParams(mass=mass_com / com, com_distance=com, inertia_com=0.5 * inertia,
                       damping=max(damping, 0.0), gravity=gravity)


def edge_plants(theta, gravity=9.81):
    """Return the identified plant and two at the edges of what one recovery identifies."""
    damping, mass_com, inertia = theta
    plants = [equivalent_plant(theta, gravity)]
    for sign in (1.0, -1.0):
        plants.append(equivalent_plant(
            (max(damping - sign * DAMPING_SPREAD, 0.0),
             mass_com * (1.0 + sign * IDENTIFIED_SPREAD),
             inertia * (1.0 - sign * IDENTIFIED_SPREAD)), gravity))
    return plants


@dataclass(frozen=True)
class Candidate:
    """Gains of one grid point and their figures over the plants and seeds."""

    controller: dict
    settle_max: float = math.nan
    steady_rms_mean: float = math.nan
    large_settle_max: float = math.nan
    qualifies: bool = False


def candidate_gains(theta):
    """Return the controller dicts of the grid for Θ."""
    # A damping estimate below 0 (K_d is weakly identified) starts at 0, inside the box.
    theta = np.maximum(np.asarray(theta, dtype=float), 0.0)
    grid = []
    for alpha, rate, gamma, width in itertools.product(ALPHAS, RATES, GAMMAS, BOX_WIDTHS):
        grid.append({
            'alpha': alpha, 'k': rate * float(theta[2]), 'gamma': [gamma] * 3,
            'theta_hat_initial': [float(v) for v in theta],
            'theta_hat_min': [float(v) for v in (1.0 - width) * theta],
            'theta_hat_max': [float(v) for v in (1.0 + width) * theta],
            'max_inclination': TORQUE_PRESET['max_inclination']})
    return grid


def settled_gains(controller):
    """Return the controller with each settled gain set of the grid (the bands the presets')."""
    inertia = controller['theta_hat_initial'][2]
    return [{**controller, 'settled_alpha': alpha, 'settled_k': rate * inertia}
            for alpha, rate in itertools.product(SETTLED_ALPHAS, SETTLED_RATES)]


def evaluate(controllers, theta, effort_limit, large_angle, large_limit, seeds, duration=10.0,
             workers=1, progress=None):
    """Return a Candidate (unranked) per controller dict, from batch runs."""
    plants = edge_plants(theta)
    cases = [(plant, seed) for plant in plants for seed in seeds]
    scenarios = []
    for controller in controllers:
        for angle, limit in ((math.radians(10.0), effort_limit), (large_angle, large_limit)):
            scenarios += [Scenario(initial_beta=angle, plant=plant, seed=seed, duration=duration,
                                   controller={**controller, 'effort_limit': limit})
                          for plant, seed in cases]
    batch = run_batch(scenarios, traces=False, workers=workers, progress=progress)
    per = len(cases)
    results = []
    for i, controller in enumerate(controllers):
        small = slice(2 * i * per, (2 * i + 1) * per)
        large = slice((2 * i + 1) * per, (2 * i + 2) * per)
        settle = batch.settle_time[small]
        large_settle = batch.settle_time[large]
        rms = batch.steady_rms[small]
        results.append(Candidate(
            {**controller, 'effort_limit': effort_limit}, float(settle.max()),
            float(np.mean(rms)), float(large_settle.max()),
            bool(np.isfinite(settle).all() and np.isfinite(large_settle).all())))
    return results


def runs(theta, seeds):
    """Return how many runs tune makes for Θ with that many seeds (for a progress bar)."""
    fixed = len(candidate_gains(theta)) + 1
    return (fixed + SETTLED_SEARCHED * len(SETTLED_ALPHAS) * len(SETTLED_RATES)) * 2 * 3 * seeds


def tune(theta, effort_limit, large_angle=math.radians(45.0), large_limit=1000.0,
         seeds=(0, 1), max_steady_rms=DEFAULT_MAX_STEADY_RMS, settle_target=None, workers=1,
         progress=None):
    """
    Return (best Candidate or None, today's Candidate, all candidates) for Θ.

    The fixed gains of the grid first; then the SETTLED_SEARCHED fastest of them that settle
    every run (within settle_target if given) with each settled gain set of the grid.
    max_steady_rms (rad): the budget of the mean steady RMS (issue 14's 0.10° by default).
    settle_target (s): instead of the fastest settle, the lowest RMS among the candidates that
    settle within it.
    """
    today = {name: TORQUE_PRESET[name] for name in (
        'alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min', 'theta_hat_max',
        'max_inclination')}
    figures = evaluate([today] + candidate_gains(theta), theta, effort_limit, large_angle,
                       large_limit, seeds, workers=workers, progress=progress)
    baseline, candidates = figures[0], figures[1:]
    fastest = sorted((c for c in candidates if c.qualifies and
                      (settle_target is None or c.settle_max <= settle_target)),
                     key=lambda c: (c.settle_max, c.steady_rms_mean))[:SETTLED_SEARCHED]
    if fastest:
        settled = [gains for c in fastest for gains in settled_gains(c.controller)]
        candidates += evaluate(settled, theta, effort_limit, large_angle, large_limit, seeds,
                               workers=workers, progress=progress)
    qualified = [c for c in candidates if c.qualifies and c.steady_rms_mean <= max_steady_rms]
    if settle_target is None:
        best = min(qualified, key=lambda c: (c.settle_max, c.steady_rms_mean), default=None)
    else:
        best = min((c for c in qualified if c.settle_max <= settle_target),
                   key=lambda c: (c.steady_rms_mean, c.settle_max), default=None)
    return best, baseline, candidates


def load_model(path):
    """Return the torque Θ (theta_hat_initial) a learned parameter file gives the controller."""
    values = node_parameters([path], '/vdi/vdi_controller')
    theta = values.get('torque.theta_hat_initial')
    if theta is None or len(theta) != 3:
        raise ValueError(f'{path}: no torque theta_hat_initial [K_d, m r_C, I_O] for '
                         '/**/vdi_controller')
    return [float(v) for v in theta]


def tuned_parameters(candidate):
    """Return the parameter file's mapping of the candidate (torque preset and flat gains)."""
    names = ('alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min', 'theta_hat_max',
             'effort_limit', *SCHEDULE_NAMES)
    return mode_parameter_document('torque', {
        name: candidate.controller.get(name, TORQUE_PRESET[name]) for name in names})


def gains_text(controller):
    """Return the searched gains of a controller dict as text."""
    inertia = controller['theta_hat_initial'][2]
    text = (f'alpha {controller["alpha"]:g}, k {controller["k"]:.0f} '
            f'({controller["k"] / inertia:g} I_O), gamma {controller["gamma"][0]:g}')
    if controller.get('settled_alpha') or controller.get('settled_k'):
        text += (f'; settled alpha {controller["settled_alpha"]:g}, k '
                 f'{controller["settled_k"]:.0f} ({controller["settled_k"] / inertia:g} I_O)')
    return text


def figures_line(label, candidate):
    """Return a candidate's figures as one line."""
    return (f'{label}: settle from 10 deg <= {candidate.settle_max:.2f} s, steady RMS '
            f'{math.degrees(candidate.steady_rms_mean):.3f} deg (mean), large angle settle '
            f'<= {candidate.large_settle_max:.2f} s')


def build_parser():
    parser = argparse.ArgumentParser(
        prog='tune', description=__doc__.split('\n\n')[0],
        epilog='Example: tune --model learned.yaml --effort-limit 600 -o tuned.yaml')
    parser.add_argument('--model', required=True, help='learned.yaml written by identify')
    parser.add_argument('--effort-limit', type=float, required=True, help='N m')
    parser.add_argument('-o', '--output', required=True, help='tuned parameter file')
    parser.add_argument('--large-angle', type=float, default=45.0,
                        help='deg: must recover from it with --large-limit (default 45)')
    parser.add_argument('--large-limit', type=float, default=1000.0,
                        help='N m, effort limit of the large-angle runs (default 1000)')
    parser.add_argument('--seeds', type=int, default=2, help='seeds per plant (default 2)')
    parser.add_argument('--max-steady-rms', type=float,
                        default=math.degrees(DEFAULT_MAX_STEADY_RMS),
                        help='deg, budget of the mean steady RMS (default 0.10, issue 14)')
    parser.add_argument('--settle-target', type=float, default=None,
                        help='s: the lowest steady RMS among gains settling within it, instead '
                             'of the fastest settle')
    parser.add_argument('--workers', type=int, default=1, help='processes (default 1)')
    return parser


def main(argv=None):
    """Tune the gains of the command line; return the exit status."""
    from tqdm import tqdm

    args = build_parser().parse_args(argv)
    try:
        theta = load_model(args.model)
        equivalent_plant(theta)
    except (OSError, ValueError) as error:
        print(f'tune: {error}', file=sys.stderr)
        return 2
    with tqdm(total=runs(theta, args.seeds), unit='run', disable=None) as progress:
        best, baseline, _ = tune(theta, args.effort_limit, math.radians(args.large_angle),
                                 args.large_limit, tuple(range(args.seeds)),
                                 math.radians(args.max_steady_rms), args.settle_target,
                                 args.workers, progress)
    print(figures_line("today's preset", baseline))
    if best is None:
        print('tune: no gains of the grid settle every run within the steady RMS budget',
              file=sys.stderr)
        return 2
    print(figures_line(f'tuned {gains_text(best.controller)}', best))
    with open(args.output, 'w') as stream:
        stream.write(f'# tune: gains for Theta = {theta}, effort limit {args.effort_limit:g} N m; '
                     'load after config/vdi.yaml\n')
        stream.write(f'#   {figures_line("predicted", best)}\n')
        stream.write(f'#   {figures_line("today", baseline)}\n')
        yaml.safe_dump(tuned_parameters(best), stream, default_flow_style=None,
                       sort_keys=False)
    print(f'wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
