"""tune: gains for an identified plant, checked on the true plant with a seed tune never ran."""

import math
from pathlib import Path

import numpy as np
import pytest
from vdi_analysis.batch_harness import run_batch
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.identify import identify
from vdi_analysis.identify import Recording
from vdi_analysis.identify import write_learned
from vdi_analysis.parameter_files import node_parameters
from vdi_analysis.tune import equivalent_plant
from vdi_analysis.tune import load_model
from vdi_analysis.tune import main
from vdi_analysis.tune import tune
from vdi_controller.adaptive import true_parameters
from vdi_controller.parameters import CONTROLLER_SCHEMA
from vdi_controller.presets import NO_SCHEDULE, PRESETS
from vdi_sim.plant import PlantParams
import yaml

CONFIG = Path(__file__).resolve().parents[3] / 'config'

PRESET = {name: PRESETS['torque'][name] for name in (
    'alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min', 'theta_hat_max',
    'effort_limit', 'max_inclination')}


def held_out_plants(count, seed):
    rng = np.random.default_rng(seed)
    return [PlantParams(mass=m, com_distance=r, inertia_com=m * 1.8 ** 2 / 12.0, damping=k)
            for m, r, k in zip(rng.uniform(60.0, 120.0, count), rng.uniform(0.9, 1.4, count),
                               rng.uniform(1.0, 5.0, count))]


def test_equivalent_plant_has_the_parameters():
    theta = (3.0, 100.0, 150.0)
    np.testing.assert_allclose(true_parameters('torque', equivalent_plant(theta)), theta)
    with pytest.raises(ValueError):
        equivalent_plant((1.0, -1.0, 150.0))


def test_second_run_with_tuned_gains_on_held_out_plants():
    # Issue 14: identify from one recovery (the node's preset, 1000 N m), tune for 600 N m, then
    # a second run on the true plant with a seed tune did not use: from 10 deg settle <= 1.0 s,
    # peak <= 600 N m and steady RMS <= 0.10 deg (closed form) on every plant; from 45 deg
    # recovered within 1000 N m. Fixed gains cannot meet the RMS with that settle (tune's
    # docstring: >= 0.104 deg); the settled gain set tune adds is what meets it. It must also be
    # no worse than today's (the preset at 600 N m on the same plant and seed).
    plants = [PlantParams()] + held_out_plants(5, seed=14)
    for i, plant in enumerate(plants):
        first = run_closed_loop(Scenario(initial_beta=math.radians(10.0), plant=plant,
                                         seed=300 + i, controller=PRESET))
        found = identify('torque', [Recording.from_harness(first)],
                         max_relative_interval=math.inf)
        best, _, _ = tune(list(found.theta), 600.0, settle_target=0.85)
        assert best is not None
        seed = 400 + i
        second = run_batch([
            Scenario(initial_beta=math.radians(10.0), plant=plant, seed=seed,
                     controller=best.controller),
            Scenario(initial_beta=math.radians(10.0), plant=plant, seed=seed,
                     controller={**PRESET, 'effort_limit': 600.0}),
            Scenario(initial_beta=math.radians(45.0), plant=plant, seed=seed,
                     controller={**best.controller, 'effort_limit': 1000.0})], traces=False)
        assert second.settle_time[0] <= 1.0, i
        assert second.peak_effort[0] <= 600.0
        assert second.steady_rms[0] <= math.radians(0.10), i
        assert second.steady_rms[0] <= second.steady_rms[1], i
        assert not second.fell[2] and math.isfinite(second.settle_time[2])
        assert second.peak_effort[2] <= 1000.0


def test_command_line_writes_a_parameter_file(tmp_path):
    result = run_closed_loop(Scenario(initial_beta=math.radians(10.0), controller=PRESET))
    learned = tmp_path / 'learned.yaml'
    write_learned(learned, identify('torque', [Recording.from_harness(result)],
                                    fixed={'K_d': 2.0}))
    assert load_model(learned)[0] == 2.0
    tuned = tmp_path / 'tuned.yaml'
    assert main(['--model', str(learned), '--effort-limit', '600', '-o', str(tuned),
                 '--seeds', '1']) == 0
    # After config/vdi.yaml, whose flat gains they override at start-up.
    values = CONTROLLER_SCHEMA.resolve(node_parameters([CONFIG / 'vdi.yaml', learned, tuned],
                                                       '/vdi/vdi_controller'))
    assert values['effort_limit'] == 600.0
    assert values['theta_hat_initial'] == pytest.approx(load_model(learned))
    assert values['k'] == values['torque.k'] != PRESET['k']
    # The file carries the settled gain set too (0 when fixed gains won).
    written = yaml.safe_load(tuned.read_text())['/**/vdi_controller']['ros__parameters']
    for name in NO_SCHEDULE:
        assert written[name] == written['torque'][name] == values[f'torque.{name}'], name


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--help'])
    assert exit_info.value.code == 0
    assert '--effort-limit' in capsys.readouterr().out
