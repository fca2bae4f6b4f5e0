"""
Issue 14's second run on held-out plants: tune's gains with their settled gain set and without.

Per plant (the default and test_tune's five held-out ones): identify from one recovery with the
node's preset (seed 300 + i), tune for 600 N m (settle target 0.85 s, as the test), then the
second runs from 10 deg at 600 N m and from 45 deg at 1000 N m, seed 400 + i (the test's) and
three more, with the settled set and with it off (same transient gains); closed form through
the batch harness, the fused estimator (the node's default) through the scalar one. Last, the
cost of the schedule per controller update. Run from the repository root:

    PYTHONPATH=src/vdi_sim:src/vdi_estimator:src/vdi_controller:src/vdi_common:src/vdi_analysis:\
src/vdi_analysis/test python bench/settled_gains_bench.py [--fused]
"""

import argparse
import math
import timeit
import types

import numpy as np

from test_tune import held_out_plants
from test_tune import PRESET
from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.identify import identify
from vdi_analysis.identify import Recording
from vdi_analysis.tune import gains_text
from vdi_analysis.tune import tune
from vdi_controller.adaptive import TorqueController
from vdi_sim.plant import PlantParams

SEED_OFFSETS = (400, 500, 600, 700)


def tuned_for(plant, i):
    first = run_closed_loop(Scenario(initial_beta=math.radians(10.0), plant=plant,
                                     seed=300 + i, controller=PRESET))
    found = identify('torque', [Recording.from_harness(first)], max_relative_interval=math.inf)
    best, _, _ = tune(list(found.theta), 600.0, settle_target=0.85)
    return best.controller


def line(label, settle, peak, rms):
    return (f'  {label:24s} settle {np.round(settle, 2)} peak {np.round(peak).astype(int)} '
            f'RMS deg {np.round(np.degrees(rms), 3)}')


def second_runs(plant, i, controller, fused):
    seeds = [offset + i for offset in SEED_OFFSETS]
    batch = run_batch([Scenario(plant=plant, seed=s, controller=controller) for s in seeds]
                      + [Scenario(initial_beta=math.radians(45.0), plant=plant, seed=s,
                                  controller={**controller, 'effort_limit': 1000.0})
                         for s in seeds], traces=False)
    n = len(seeds)
    rows = [line('closed form 10 deg', batch.settle_time[:n], batch.peak_effort[:n],
                 batch.steady_rms[:n]),
            line('closed form 45 deg', batch.settle_time[n:], batch.peak_effort[n:],
                 batch.steady_rms[n:]) + f' fell {batch.fell[n:].any()}']
    if fused:
        runs = [run_closed_loop(Scenario(plant=plant, seed=s, controller=controller,
                                         estimator_mode='fused')) for s in seeds]
        rows.append(line('fused 10 deg', [r.settle_time for r in runs],
                         [r.peak_effort for r in runs], [r.steady_rms for r in runs]))
    return rows


def update_cost(controller):
    """Return the mean time of one TorqueController.update (s) on settled-loop samples."""
    noise = np.random.default_rng(0).normal(0.0, 0.005, 1000)
    # the closed form's reported sd (0.735 deg): the schedule's gate is open
    samples = [types.SimpleNamespace(status=0, theta=x, theta_dot=0.0, g_tilde=9.81,
                                     theta_variance=math.radians(0.735) ** 2) for x in noise]
    law = TorqueController(**controller)

    def answer_all():
        for k, sample in enumerate(samples):
            law.update(0.01 * k, sample)

    return min(timeit.repeat(answer_all, number=3, repeat=5)) / (3 * len(samples))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--fused', action='store_true',
                        help='also the fused estimator (scalar harness, slower)')
    args = parser.parse_args()
    plants = [PlantParams()] + held_out_plants(5, seed=14)
    for i, plant in enumerate(plants):
        on = tuned_for(plant, i)
        print(f'plant {i}: m {plant.mass:.1f} kg, r_C {plant.com_distance:.2f} m, K_d '
              f'{plant.damping:.2f}; tuned {gains_text(on)}')
        for label, controller in (('settled set', on),
                                  ('off', {**on, 'settled_alpha': 0.0, 'settled_k': 0.0})):
            print(f' {label}, seeds {[offset + i for offset in SEED_OFFSETS]}')
            print('\n'.join(second_runs(plant, i, controller, args.fused)))
    for label, schedule in (('off', {}), ('on', {'settled_alpha': 1.0, 'settled_k': 6000.0})):
        cost = update_cost({'theta_hat_initial': [2.0, 106.0, 156.0], 'gamma': [30.0] * 3,
                            **schedule})
        print(f'TorqueController.update, schedule {label}: {cost * 1e6:.1f} us')


if __name__ == '__main__':
    main()
