"""identify: Θ from recorded inclination and effort against the simulator's true parameters."""

import math
from pathlib import Path

import numpy as np
import pytest
from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.identify import identify
from vdi_analysis.identify import main
from vdi_analysis.identify import Recording
from vdi_analysis.identify import regression
from vdi_analysis.identify import write_learned
from vdi_analysis.parameter_files import node_parameters
from vdi_controller.adaptive import true_parameters
from vdi_controller.parameters import CONTROLLER_SCHEMA
from vdi_controller.presets import PRESETS
from vdi_sim.plant import PlantParams

CONFIG = Path(__file__).resolve().parents[3] / 'config'
QUIET = {'accel_noise_density': 0.0, 'gyro_noise_density': 0.0}


def preset(mode, **extra):
    return {**{name: PRESETS[mode][name] for name in (
        'alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min', 'theta_hat_max',
        'effort_limit', 'max_inclination')}, **extra}


def held_out_plants(count, seed):
    """Plants of the issue's ranges: mass 60-120 kg, r_C 0.9-1.4 m, K_d 1-5, I_C = m L^2/12."""
    rng = np.random.default_rng(seed)
    return [PlantParams(mass=m, com_distance=r, inertia_com=m * 1.8 ** 2 / 12.0, damping=k)
            for m, r, k in zip(rng.uniform(60.0, 120.0, count), rng.uniform(0.9, 1.4, count),
                               rng.uniform(1.0, 5.0, count))]


def recovery(plant, seed, **kwargs):
    """One 10 s recovery from 10 deg with the node's torque preset (the demo's run)."""
    return Scenario(initial_beta=math.radians(10.0), plant=plant, seed=seed,
                    controller=preset('torque'), **kwargs)


def test_noise_free_recovery_gives_the_exact_parameters():
    # Without noise the sampled equation holds exactly: only rounding is left.
    result = run_closed_loop(recovery(PlantParams(), 0, **QUIET))
    found = identify('torque', [Recording.from_harness(result)])
    np.testing.assert_allclose(found.theta, true_parameters('torque', PlantParams()),
                               rtol=1e-9)
    assert found.refusals == ()


def test_acceleration_mode_noise_free():
    # The DEA target from 20 deg; beta is the gravity-angle filter's, not exact: measured 0.15 %
    # off on K_d/r_C, the rest below 0.01 %.
    scenario = Scenario(mode='acceleration', initial_beta=math.radians(20.0),
                        controller=preset('acceleration', acceleration_target='dea'), **QUIET)
    found = identify('acceleration', [Recording.from_harness(run_closed_loop(scenario))])
    np.testing.assert_allclose(found.theta, true_parameters('acceleration', PlantParams()),
                               rtol=0.01)


def test_default_and_held_out_plants_from_one_recovery():
    # Issue 14 for I_O and m r_C: within 3 % (their sd is 0.16 % and 0.49 % over 60 plants, so
    # 3 % is 6 sigma). The issue also asks for a 95 % interval containing the truth on every
    # entry of the 6 plants: calibrated 95 % intervals all contain it with probability
    # 0.95^18 = 0.40 only (on these seeds m r_C of plant 1 misses by 0.002 kg m). What holds
    # for every entry is the simultaneous level 1 - 0.05/18 (Bonferroni): z = 2.99; the 95 %
    # calibration itself is the next test. K_d is not identifiable from one recovery (module
    # docstring: sigma ~ 0.4-0.7 K_d): identify refuses it by default, and with K_d fixed the
    # others keep their accuracy.
    plants = [PlantParams()] + held_out_plants(5, seed=14)
    simultaneous = 2.99
    for i, plant in enumerate(plants):
        recording = Recording.from_harness(run_closed_loop(recovery(plant, seed=140 + i)))
        truth = np.array(true_parameters('torque', plant))
        found = identify('torque', [recording], max_relative_interval=math.inf)
        assert (np.abs(found.theta - truth) <= simultaneous * found.standard_error).all(), i
        np.testing.assert_allclose(found.theta[1:], truth[1:], rtol=0.03)
        refused = identify('torque', [recording]).refusals
        assert len(refused) == 1 and refused[0].startswith('K_d')
        fixed = identify('torque', [recording], fixed={'K_d': plant.damping})
        assert fixed.refusals == () and fixed.theta[0] == plant.damping
        np.testing.assert_allclose(fixed.theta[1:], truth[1:], rtol=0.03)


def test_unbiased_with_calibrated_intervals_where_least_squares_is_biased():
    # 60 held-out plants and seeds. Coverage of a 95 % interval in 60 runs: 57 +- 1.7 (binomial);
    # 52 (3 sigma below) is the floor. Bias: the mean error must be within 3 standard errors of
    # the mean (sd / sqrt(60)) of zero; plain least squares on the same rows is not.
    plants = held_out_plants(60, seed=5)
    batch = run_batch([recovery(p, seed=1000 + i) for i, p in enumerate(plants)])
    errors, inside, least_squares = [], [], []
    for i, plant in enumerate(plants):
        recording = Recording.from_harness(batch.result(i))
        truth = np.array(true_parameters('torque', plant))
        found = identify('torque', [recording], max_relative_interval=math.inf)
        errors.append((found.theta - truth) / truth)
        inside.append(np.abs(found.theta - truth) <= 1.96 * found.standard_error)
        y, x = regression('torque', recording)
        rows = np.isfinite(y) & np.isfinite(x).all(axis=1)
        plain = np.linalg.lstsq(x[rows], y[rows], rcond=None)[0]
        least_squares.append((plain - truth) / truth)
    errors, least_squares = np.array(errors), np.array(least_squares)
    assert (np.sum(inside, axis=0) >= 52).all()
    standard = errors.std(axis=0) / math.sqrt(len(plants))
    assert (np.abs(errors.mean(axis=0)) < 3.0 * standard).all()
    assert (np.abs(least_squares.mean(axis=0)) > 3.0 * least_squares.std(axis=0)
            / math.sqrt(len(plants)))[:2].all()


def test_refusals_name_the_reason():
    at_rest = Scenario(initial_beta=0.0, duration=2.0, controller=preset('torque'), **QUIET)
    found = identify('torque', [Recording.from_harness(run_closed_loop(at_rest))])
    assert found.refusals and 'collinear' in found.refusals[0]
    short = Scenario(initial_beta=0.1, duration=0.3, controller=preset('torque'))
    found = identify('torque', [Recording.from_harness(run_closed_loop(short))])
    assert 'usable samples' in found.refusals[0]
    with pytest.raises(ValueError, match='unknown parameters'):
        identify('torque', [], fixed={'mass': 1.0})


def test_learned_file_is_a_controller_parameter_file(tmp_path):
    result = run_closed_loop(recovery(PlantParams(), 0))
    found = identify('torque', [Recording.from_harness(result)], fixed={'K_d': 2.0})
    path = tmp_path / 'learned.yaml'
    write_learned(path, found)
    # Loaded after config/vdi.yaml, whose flat gains it must override at start-up.
    values = CONTROLLER_SCHEMA.resolve(node_parameters([CONFIG / 'vdi.yaml', path],
                                                       '/vdi/vdi_controller'))
    assert values['torque.theta_hat_initial'] == pytest.approx(list(found.theta))
    assert values['theta_hat_initial'] == pytest.approx(list(found.theta))
    assert '95%' in path.read_text()


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--help'])
    assert exit_info.value.code == 0
    assert '--mode' in capsys.readouterr().out
