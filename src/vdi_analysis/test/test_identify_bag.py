"""identify on a bag as record writes it: the same Θ as from the run's arrays."""

import math

import numpy as np
from rclpy.serialization import serialize_message
from vdi_analysis.bag import BagWriter
from vdi_analysis.harness import run_closed_loop
from vdi_analysis.harness import Scenario
from vdi_analysis.identify import identify
from vdi_analysis.identify import main
from vdi_analysis.identify import Recording
from vdi_analysis.tune import load_model
from vdi_controller.presets import PRESETS
from vdi_msgs.msg import EffortCommand, Inclination

PRESET = {name: PRESETS['torque'][name] for name in (
    'alpha', 'k', 'gamma', 'theta_hat_initial', 'theta_hat_min', 'theta_hat_max',
    'effort_limit', 'max_inclination')}


def write_bag(path, result):
    """Write the run's inclinations and efforts, each effort stamped like its inclination."""
    start = 1_700_000_000 * 10 ** 9
    with BagWriter(path) as bag:
        bag.add_topic('/vdi/inclination', 'vdi_msgs/msg/Inclination')
        bag.add_topic('/vdi/effort', 'vdi_msgs/msg/EffortCommand')
        for k, t in enumerate(result.t):
            stamp = start + int(round(t * 1e9))
            inclination = Inclination()
            effort = EffortCommand()
            for message in (inclination, effort):
                message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 10 ** 9)
            for name in ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'phi', 'beta'):
                setattr(inclination, name, float(result.estimate[name][k]))
            inclination.status = int(result.estimate['status'][k])
            effort.mode = EffortCommand.MODE_TORQUE
            effort.effort = float(result.effort[k])
            bag.write('/vdi/inclination', stamp, serialize_message(inclination))
            bag.write('/vdi/effort', stamp + 1000, serialize_message(effort))


def test_identify_from_a_bag_equals_the_arrays(tmp_path, capsys):
    result = run_closed_loop(Scenario(initial_beta=math.radians(10.0), controller=PRESET))
    bag = tmp_path / 'run'
    write_bag(bag, result)
    learned = tmp_path / 'learned.yaml'
    assert main([str(bag), '--mode', 'torque', '-o', str(learned)]) == 2
    assert 'refused: K_d' in capsys.readouterr().err and not learned.exists()
    assert main([str(bag), '--mode', 'torque', '-o', str(learned), '--fix', 'K_d=2']) == 0
    expected = identify('torque', [Recording.from_harness(result)], fixed={'K_d': 2.0})
    np.testing.assert_allclose(load_model(learned), expected.theta, rtol=1e-12)
    assert main([str(bag), '--mode', 'acceleration', '-o', str(learned)]) == 2
    assert 'torque mode' in capsys.readouterr().err
