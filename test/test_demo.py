"""
The torque demo through ROS balances the body and matches the pure harness.

Runs `demo` for one initial angle (a bag of the ROS loop in lockstep), then judges the bag
against its own ground truth and against an independent harness run of the same scenario.
"""

import math
import subprocess

import numpy as np
from suite import ROOT
from vdi_bringup.reference import scenario_from_system
from vdi_bringup.runs import load_run
from vdi_bringup.system import load_system
from vdi_common.testing import executable_path
from vdi_controller.harness import run_closed_loop

ANGLE_DEG, DURATION = 10.0, 6.0


def test_torque_demo_balances_and_matches_the_harness(ros_env, tmp_path):
    result = subprocess.run(
        [str(executable_path('vdi_bringup', 'demo')), 'torque', '--angles', str(ANGLE_DEG),
         '--duration', str(DURATION), '-o', str(tmp_path)],
        env=ros_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    truth = load_run(tmp_path / f'{ANGLE_DEG:g}deg')['truth']
    assert truth['t'][-1] >= DURATION - 0.02 and not np.any(truth['fallen'])
    assert abs(truth['theta'][0] - math.radians(ANGLE_DEG)) < 1e-9
    # Balanced from 3 s of simulated time on.
    assert np.max(np.abs(truth['theta'][truth['t'] >= 3.0])) < math.radians(0.5)

    system = load_system(ROOT / 'config' / 'torque_demo.yaml').with_parameters(
        {'vdi_sim': {'initial_beta': math.radians(ANGLE_DEG)}})
    reference = run_closed_loop(scenario_from_system(system, DURATION))
    samples = min(len(truth['t']), len(reference.t))
    assert np.allclose(truth['t'][:samples], reference.t[:samples], atol=1e-6)
    difference = truth['theta'][:samples] - reference.truth['theta'][:samples]
    assert math.degrees(float(np.sqrt(np.mean(difference ** 2)))) < 0.1
