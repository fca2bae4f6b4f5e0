"""
Tests of the region-of-attraction sweep tool.

The physical bound used here: from rest, a torque limit T_max cannot stop a body whose gravity
torque m r_C g sin(theta0) exceeds it, so no theta0 above asin(T_max / (m r_C g)) recovers.
"""

import csv
from dataclasses import replace
import math

import pytest

from vdi_analysis.harness import Scenario
from vdi_analysis.sweep import largest_recoverable
from vdi_analysis.sweep import main
from vdi_analysis.sweep import recovered
from vdi_analysis.sweep import run_at
from vdi_analysis.sweep import with_parameter
from vdi_sim.plant import PlantParams


def test_help_exits_cleanly(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--help'])
    assert exit_info.value.code == 0
    assert '--param' in capsys.readouterr().out


def test_tiny_sweep_writes_table_and_plot(tmp_path, capsys):
    out = tmp_path / 'roa'
    code = main(['--param', 'effort_limit', '--values', '50,inf', '--angles', '5,10',
                 '--duration', '3', '--no-noise', '--out', str(out)])
    assert code == 0
    with open(out / 'roa.csv') as stream:
        rows = list(csv.DictReader(stream))
    assert [(r['value'], r['angle_deg'], r['recovered']) for r in rows] == [
        ('50.0', '5.0', 'False'), ('50.0', '10.0', 'False'),
        ('inf', '5.0', 'True'), ('inf', '10.0', 'True')]
    # 50 N m is below the gravity torque at 5 deg (91 N m): the body falls with the limit
    # binding (the law asks for more; a peak below 50 would mean another cause).
    assert rows[0]['fell'] == 'True' and float(rows[0]['peak_effort']) == 50.0
    markdown = (out / 'roa.md').read_text()
    assert '| 50 | none | fell | fell |' in markdown
    assert '| inf | 10 |' in markdown
    assert (out / 'roa.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'largest recovered 10 deg' in capsys.readouterr().out


def test_invalid_value_is_reported_before_running(tmp_path, capsys):
    code = main(['--param', 'alpha', '--values', '4,0.3', '--out', str(tmp_path / 'x')])
    assert code == 2
    assert 'alpha' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_with_parameter_targets_plant_controller_and_box():
    scenario = Scenario()
    assert with_parameter(scenario, 'mass', 90.0).plant.mass == 90.0
    assert with_parameter(scenario, 'gamma', 5.0).controller['gamma'] == [5.0] * 3
    boxed = with_parameter(scenario, 'bounds_factor', 2.0).controller
    assert boxed['theta_hat_min'] == [0.0] * 3
    assert boxed['theta_hat_max'] == pytest.approx([4.0, 212.5, 2 * (22.95 + 85 * 1.25 ** 2)])
    with pytest.raises(ValueError, match='parameter'):
        with_parameter(scenario, 'colour', 1.0)


def test_largest_recoverable_respects_the_static_torque_bound():
    limit = 300.0
    plant = PlantParams()
    scenario = with_parameter(replace(Scenario(duration=5.0), accel_noise_density=0.0,
                                      gyro_noise_density=0.0), 'effort_limit', limit)
    resolution = math.radians(0.5)
    angle = largest_recoverable(scenario, math.radians(2.0), math.radians(30.0),
                                math.radians(4.0), resolution)
    bound = math.asin(limit / (plant.mass * plant.com_distance * plant.gravity))
    assert math.radians(6.0) <= angle < bound
    assert recovered(run_at(scenario, angle))
    assert not recovered(run_at(scenario, angle + resolution))
