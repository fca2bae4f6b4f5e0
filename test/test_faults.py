"""
Faults in a running closed loop: nodes killed and restarted, a sim reset, a mode switch.

The loop runs in real time at 100 Hz (no lockstep: a dead node must not stall the others), from
a small initial angle. Each test judges the safety reaction (zero effort within the timeout)
and the recovery (balanced again) from the topics, against the simulator's ground truth.
"""

import math
import signal

from conftest import Process
import pytest
from std_srvs.srv import Trigger
from suite import node_command, start_suite
from vdi_msgs.msg import ControllerState, EffortCommand, PendulumState
from vdi_msgs.srv import ResetSim

REAL_TIME = {
    'sim': {'rate_hz': 100.0, 'real_time_factor': 1.0, 'lockstep': False,
            'initial_beta': 0.05, 'seed': 3},
}
INPUT_TIMEOUT = 0.1     # config/vdi.yaml, vdi_controller
EFFORT_TIMEOUT = 0.1    # config/vdi.yaml, vdi_sim
SLACK = 0.3             # s, for scheduling on a loaded 2-core machine


def balanced(truth, since, limit_deg=0.5):
    """Return True if every truth sample after `since` (receive time) has |theta| < limit."""
    after = [m.theta for t, m in truth if t >= since]
    return bool(after) and max(abs(x) for x in after) < math.radians(limit_deg)


def wait_balanced(probe, truth, seconds, timeout):
    """Wait until the last `seconds` of truth are balanced; return True if they are."""
    def last_window_balanced():
        if not truth or truth[-1][0] - truth[0][0] < seconds:
            return False
        return balanced(truth, truth[-1][0] - seconds)
    return probe.wait_until(last_window_balanced, timeout)


@pytest.fixture
def running_loop(processes, probe):
    nodes = start_suite(processes, REAL_TIME)
    truth = probe.record('/vdi/truth', PendulumState)
    state = probe.record('/vdi/controller/state', ControllerState)
    assert wait_balanced(probe, truth, 2.0, timeout=30.0), nodes['controller'].output
    return nodes, truth, state


def restart(processes, role):
    return processes(node_command(role), f'{role}-restarted')


def kill(process: Process):
    process.popen.send_signal(signal.SIGKILL)
    process.popen.wait(5)


def test_estimator_killed_controller_goes_to_zero_effort_then_resumes(
        processes, probe, running_loop):
    nodes, truth, state = running_loop
    kill(nodes['estimator'])
    killed_at = truth[-1][0]
    assert probe.wait_until(
        lambda: any(t > killed_at and m.status == ControllerState.STATUS_STALE_INPUT and
                    m.effort == 0.0 for t, m in state), timeout=INPUT_TIMEOUT + 0.01 + SLACK)
    stale_at = next(t for t, m in state
                    if t > killed_at and m.status == ControllerState.STATUS_STALE_INPUT)
    assert stale_at - killed_at <= INPUT_TIMEOUT + 0.01 + SLACK
    restart(processes, 'estimator')
    assert probe.wait_until(
        lambda: state[-1][1].status == ControllerState.STATUS_ACTIVE, timeout=20.0)
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_controller_killed_sim_holds_zero_effort_then_resumes(processes, probe, running_loop):
    nodes, truth, _ = running_loop
    kill(nodes['controller'])
    killed_at = truth[-1][0]
    assert probe.wait_until(
        lambda: any(t > killed_at + EFFORT_TIMEOUT and m.effort == 0.0 for t, m in truth),
        timeout=EFFORT_TIMEOUT + SLACK + 1.0)
    zero_at = next(t for t, m in truth if t > killed_at and m.effort == 0.0)
    assert zero_at - killed_at <= EFFORT_TIMEOUT + SLACK
    # Zero from then on, until a controller is back.
    assert all(m.effort == 0.0 for t, m in truth if t >= zero_at)
    restart(processes, 'controller')
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_sim_reset_mid_run_restarts_plant_and_loop_rebalances(probe, running_loop):
    _, truth, _ = running_loop
    response = probe.call('/vdi/sim/reset', ResetSim, ResetSim.Request(beta=0.12, omega=0.0))
    assert response.success, response.message
    reset_at = truth[-1][0]
    assert probe.wait_until(
        lambda: any(t > reset_at and abs(m.beta - 0.12) < 0.01 for t, m in truth), timeout=5.0)
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in truth]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'time went backwards on reset'
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_mode_switch_at_run_time(probe, running_loop):
    _, truth, state = running_loop
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'hover'})
    assert not results[0].successful and 'hover' in results[0].reason
    assert state[-1][1].mode == EffortCommand.MODE_TORQUE
    # The sim is torque-actuated: in acceleration mode its efforts are refused (zero effort).
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'acceleration'})
    assert results[0].successful, results[0].reason
    switched_at = truth[-1][0]
    assert probe.wait_until(
        lambda: state[-1][1].mode == EffortCommand.MODE_ACCELERATION, timeout=5.0)
    first = next(m for t, m in state
                 if t > switched_at and m.mode == EffortCommand.MODE_ACCELERATION)
    assert first.effort == 0.0 or first.status != ControllerState.STATUS_ACTIVE
    assert all(abs(a - b) < 1e-12 for a, b in zip(first.theta_hat, [0.0] * 4))
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'torque'})
    assert results[0].successful, results[0].reason
    assert probe.call('/vdi/controller/reset', Trigger, Trigger.Request()).success
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)
