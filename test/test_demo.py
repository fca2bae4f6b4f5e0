"""
The torque demo through ROS balances the body and matches the pure harness.

Runs `demo` for one initial angle (a bag of the ROS loop in lockstep), with the nodes in their
own processes and composed in one, then judges the bag against its own ground truth and against
an independent harness run of the same scenario.
"""

import math
import subprocess

import numpy as np
import pytest
from suite import ROOT
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.runs import load_run, summarize
from vdi_bringup.reference import scenario_from_system
from vdi_bringup.system import load_system
from vdi_common.testing import executable_path

ANGLE_DEG, DURATION = 10.0, 6.0


@pytest.mark.parametrize('layout', ['separate', 'composed'])
def test_torque_demo_balances_and_matches_the_harness(ros_env, tmp_path, layout):
    result = subprocess.run(
        [str(executable_path('vdi_bringup', 'demo')), 'torque', '--angles', str(ANGLE_DEG),
         '--duration', str(DURATION), '-o', str(tmp_path),
         *(['--composed'] if layout == 'composed' else [])],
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
    # The lockstep loop is deterministic and follows the harness's sampling convention and
    # random stream: the same trajectory sample for sample (rounding only), not just alike.
    samples = len(reference.t)
    assert len(truth['t']) >= samples
    np.testing.assert_allclose(truth['t'][:samples], reference.t, rtol=0.0, atol=1e-6)
    for name in ('theta', 'beta', 'omega', 'effort'):
        np.testing.assert_allclose(truth[name][:samples], reference.truth[name], rtol=0.0,
                                   atol=1e-9, err_msg=name)
    # And it balances: the same scenario in the harness on seeds 0-9 settles into +-0.5 deg in
    # 1.43-1.63 s with a steady RMS of 0.10-0.20 deg (spec section 5: 1.5-1.6 s, 0.11-0.13 deg
    # on one seed); the bounds hold for any of them.
    summary = summarize('ros', truth['t'], truth['theta'], truth['effort'], False)
    assert summary.settle_time <= 1.8
    assert math.degrees(summary.steady_rms) <= 0.25
