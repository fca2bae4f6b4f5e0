"""The batch harness against the scalar harness, run by run (the scalar one is the truth)."""

from dataclasses import replace
import math
import types

import numpy as np
import pytest
from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_controller.adaptive import make_controller
from vdi_sim.plant import PlantParams
from vdi_sim.profiles import make_profile

TOLERANCE = 1e-9
BOX = {'torque': ([0.0] * 3, [100.0, 1000.0, 2000.0]),
       'acceleration': ([0.0] * 4, [50.0, 500.0, 1000.0, 1000.0])}


def random_scenarios(mode, count, seed):
    """Random angles, plants, seeds and gains; limits that clip and angles that fall included."""
    rng = np.random.default_rng(seed)
    scenarios = []
    for i in range(count):
        plant = PlantParams(mass=rng.uniform(60.0, 120.0), com_distance=rng.uniform(0.9, 1.4),
                            inertia_com=rng.uniform(10.0, 40.0), damping=rng.uniform(1.0, 5.0))
        low, high = BOX[mode]
        controller = {'theta_hat_min': low, 'theta_hat_max': high,
                      'effort_limit': float(rng.choice([600.0, 1000.0, math.inf])),
                      'freeze_when_saturated': bool(i % 4 == 3)}
        if mode == 'torque':
            controller.update(alpha=rng.uniform(2.0, 6.0), k=rng.uniform(2.0, 600.0))
            angle = rng.uniform(-45.0, 45.0)
        else:
            controller.update(acceleration_target='upright' if i % 2 else 'dea',
                              effort_limit=5000.0)
            angle = rng.uniform(-20.0, 20.0)
        scenarios.append(Scenario(
            mode=mode, initial_beta=math.radians(angle), initial_omega=rng.uniform(-0.2, 0.2),
            plant=plant, seed=int(rng.integers(1 << 30)), duration=3.0, controller=controller,
            gyro_bias=rng.uniform(-0.01, 0.01)))
    return scenarios


def assert_same(batch_run, scalar_run, skip=()):
    assert batch_run.fell == scalar_run.fell
    np.testing.assert_array_equal(batch_run.t, scalar_run.t)
    for table in ('truth', 'estimate', 'control'):
        ours, theirs = getattr(batch_run, table), getattr(scalar_run, table)
        for name, column in theirs.items():
            if name in skip:
                continue
            np.testing.assert_allclose(ours[name], column, rtol=TOLERANCE, atol=TOLERANCE,
                                       err_msg=f'{table}.{name}')
    np.testing.assert_allclose(batch_run.theta_hat, scalar_run.theta_hat, rtol=TOLERANCE,
                               atol=TOLERANCE)
    for name in ('settle_time', 'steady_rms', 'peak_effort', 'effort_min', 'effort_max'):
        np.testing.assert_allclose(getattr(batch_run, name), getattr(scalar_run, name),
                                   rtol=TOLERANCE, atol=TOLERANCE, err_msg=name)


def test_twenty_random_scenarios_equal_the_scalar_harness():
    # 14 torque runs (a base moving in three of them), 6 acceleration runs with both targets.
    torque = random_scenarios('torque', 14, seed=7)
    sway = make_profile('sine', amplitude=1.0, period=2.0)
    torque[2:5] = [replace(s, base_profile=sway) for s in torque[2:5]]
    acceleration = random_scenarios('acceleration', 6, seed=8)
    for scenarios, skip in ((torque, ('beta', 'phi', 'beta_variance')), (acceleration, ())):
        batch = run_batch(scenarios)
        for i, scenario in enumerate(scenarios):
            assert_same(batch.result(i), run_closed_loop(scenario), skip)
    # The set must exercise what it claims: falls, settled runs, saturation.
    summary = run_batch(torque, traces=False)
    assert summary.fell.any() and not summary.fell.all()
    assert np.isfinite(summary.settle_time).any()
    assert (summary.peak_effort >= 600.0).any()


def scheduled(scenario, settle_filter):
    """Return the scenario with a settled gain set whose bands a 4 s run enters and leaves."""
    controller = {**scenario.controller, 'settled_alpha': 1.5, 'settle_band': math.radians(1.5),
                  'release_band': math.radians(3.0), 'settle_dwell': 0.2,
                  'settle_filter': settle_filter}
    if scenario.mode == 'torque':
        controller['settled_k'] = 2.0 * controller['k']
    return replace(scenario, initial_beta=math.radians(5.0), duration=4.0, controller=controller)


def settled_samples(run):
    """Replay a run's estimates through its scalar law; return the samples on settled gains."""
    law = make_controller(run.scenario.mode, **run.scenario.controller)
    states = []
    for i, t in enumerate(run.t):
        law.update(t, types.SimpleNamespace(**{name: column[i]
                                               for name, column in run.estimate.items()}))
        states.append(law.settled)
    return np.array(states)


def test_settled_gain_sets_equal_the_scalar_harness():
    # Torque runs with a step of the DEA (4.7 deg at 2.5 s: the error leaves the release band)
    # and a raw-error schedule (settle_filter 0); upright acceleration runs (the shared scheme).
    step = make_profile('step', amplitude=0.8, period=5.0)
    torque = [scheduled(s, f) for s, f in zip(random_scenarios('torque', 4, seed=11),
                                              (0.1, 0.0, 0.1, 0.05))]
    torque[2:] = [replace(s, base_profile=step) for s in torque[2:]]
    # The upright target watches beta, whose filter reports far less than settle_min_sd's 0.1
    # deg: the first run never settles (the gate), the second has the gate off; the third
    # regulates theta to the DEA.
    acceleration = [scheduled(replace(s, controller={
        **s.controller, 'acceleration_target': target, 'settle_min_sd': gate}), 0.1)
        for s, gate, target in zip(random_scenarios('acceleration', 3, seed=12),
                                   (math.radians(0.1), 0.0, math.radians(0.1)),
                                   ('upright', 'upright', 'dea'))]
    for scenarios, skip in ((torque, ('beta', 'phi', 'beta_variance')), (acceleration, ())):
        batch = run_batch(scenarios)
        for i, scenario in enumerate(scenarios):
            scalar = run_closed_loop(scenario)
            assert_same(batch.result(i), scalar, skip)
            states = settled_samples(scalar)
            # Each run but the gated upright one switches to the settled gains (the closed
            # form's theta is noisy enough); the swaying ones also back.
            controller = scenario.controller
            gated = (controller.get('acceleration_target') == 'upright'
                     and controller.get('settle_min_sd') == math.radians(0.1))
            assert states.any() != gated, i
            if scenario.base_profile is not None:
                assert (np.diff(states.astype(int)) == -1).any(), i


def test_summary_without_traces_and_workers_agree():
    scenarios = random_scenarios('torque', 6, seed=3)
    full = run_batch(scenarios)
    for other in (run_batch(scenarios, traces=False), run_batch(scenarios, workers=2)):
        for name, column in full.summary.items():
            np.testing.assert_array_equal(other.summary[name], column)
        np.testing.assert_array_equal(other.length, full.length)


def test_torque_batch_has_no_beta_and_refuses_mixed_batches():
    scenario = Scenario(duration=0.5)
    batch = run_batch([scenario])
    assert np.isnan(batch.estimate['beta']).all()
    with pytest.raises(ValueError, match='shares duration'):
        run_batch([scenario, replace(scenario, duration=1.0)])
    with pytest.raises(ValueError, match='closed form'):
        run_batch([replace(scenario, estimator_mode='fused')])
    with pytest.raises(ValueError, match='tells every estimator the effort'):
        run_batch([replace(scenario, estimator_told_effort=False)])
    with pytest.raises(ValueError, match='without traces'):
        run_batch([scenario], traces=False).result(0)
