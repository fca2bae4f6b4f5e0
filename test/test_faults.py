"""
Faults in a running closed loop: nodes killed and restarted, a sim reset, a mode switch.

The loop runs in real time at 100 Hz (no lockstep: a dead node must not stall the others), from
a small initial angle. Each test judges the safety reaction (zero effort within the timeout)
and the recovery (balanced again) from the topics, against the simulator's ground truth. With
zero effort the upright body falls within a second or two (it is unstable), so after a node is
back the plant is reset, as an operator would, and the loop must balance it again. The tests that
kill no node run in both layouts (three processes, and composed in one container).
"""

import math
import signal
import time

import pytest
from std_srvs.srv import Trigger
from suite import LAYOUTS, node_command, start_suite
from vdi_msgs.msg import ControllerState, EffortCommand, PendulumState
from vdi_msgs.srv import ResetSim

REAL_TIME = {
    'sim': {'rate_hz': 100.0, 'real_time_factor': 1.0, 'lockstep': False,
            'initial_beta': 0.05, 'seed': 3},
}
INPUT_TIMEOUT = 0.1     # config/vdi.yaml, vdi_controller
EFFORT_TIMEOUT = 0.1    # config/vdi.yaml, vdi_sim
SLACK = 0.3             # s, for scheduling on a loaded 2-core machine


def stamp(message):
    """Return the header stamp in s: the wall clock of the sample in real-time mode."""
    return message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec


def since(records, start):
    """Return the messages stamped after start, scanning back from the newest."""
    newer = []
    for _, message in reversed(records):
        if stamp(message) <= start:
            break
        newer.append(message)
    return newer[::-1]


def wait_balanced(probe, truth, seconds, timeout, limit_deg=0.5):
    """Wait until the truth of the last `seconds` (by stamp) keeps |theta| < limit."""
    def last_window_balanced():
        if not truth or stamp(truth[-1][1]) - stamp(truth[0][1]) < seconds:
            return False
        window = since(truth, stamp(truth[-1][1]) - seconds)
        return max(abs(m.theta) for m in window) < math.radians(limit_deg)
    return probe.wait_until(last_window_balanced, timeout)


@pytest.fixture
def running_loop(processes, probe):
    return start_loop(processes, probe, 'separate')


@pytest.fixture(params=LAYOUTS)
def running_loop_in_each_layout(processes, probe, request):
    return start_loop(processes, probe, request.param)


def start_loop(processes, probe, layout):
    nodes = start_suite(processes, REAL_TIME, layout=layout)
    truth = probe.record('/vdi/truth', PendulumState)
    state = probe.record('/vdi/controller/state', ControllerState)
    assert wait_balanced(probe, truth, 2.0, timeout=30.0), nodes['controller'].output
    return nodes, truth, state


def reset_loop(probe, truth):
    """Put the plant back near upright, then restart the adaptation, as after a fall."""
    before = len(truth)
    response = probe.call('/vdi/sim/reset', ResetSim, ResetSim.Request(beta=0.05, omega=0.0))
    assert response.success, response.message
    # The controller is reset once its input shows the new state, or it would fall again.
    assert probe.wait_until(lambda: any(
        not m.fallen and abs(m.beta) < 0.1 for _, m in truth[before:]), timeout=5.0)
    time.sleep(0.1)
    assert probe.call('/vdi/controller/reset', Trigger, Trigger.Request()).success


def restart(processes, role):
    return processes(node_command(role), f'{role}-restarted')


def kill(process):
    """Kill the process; return the wall time of the kill."""
    process.popen.send_signal(signal.SIGKILL)
    killed_at = time.time()
    process.popen.wait(5)
    return killed_at


def test_estimator_killed_controller_goes_to_zero_effort_then_resumes(
        processes, probe, running_loop):
    nodes, truth, state = running_loop
    killed_at = kill(nodes['estimator'])

    def stale():
        return [m for m in since(state, killed_at)
                if m.status == ControllerState.STATUS_STALE_INPUT and m.effort == 0.0]
    assert probe.wait_until(stale, timeout=5.0)
    # Stale messages are stamped with the controller's clock, here the wall clock.
    assert stamp(stale()[0]) - killed_at <= INPUT_TIMEOUT + 0.01 + SLACK
    restarted_at = time.time()
    restart(processes, 'estimator')
    assert probe.wait_until(lambda: any(m.status in (
        ControllerState.STATUS_ACTIVE, ControllerState.STATUS_FALLEN)
        for m in since(state, restarted_at)), timeout=20.0), \
        'no inclination reached the controller after the restart'
    reset_loop(probe, truth)
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_controller_killed_sim_holds_zero_effort_then_resumes(processes, probe, running_loop):
    nodes, truth, state = running_loop
    killed_at = kill(nodes['controller'])

    def zero_effort():
        return [m for m in since(truth, killed_at) if m.effort == 0.0]
    assert probe.wait_until(zero_effort, timeout=5.0)
    zero_at = stamp(zero_effort()[0])
    assert zero_at - killed_at <= EFFORT_TIMEOUT + SLACK
    # Zero from then on, until a controller is back.
    assert all(m.effort == 0.0 for m in since(truth, zero_at))
    restarted_at = time.time()
    restart(processes, 'controller')
    # Up when it answers again (a killed node's endpoints stay in the graph for a while).
    assert probe.wait_until(lambda: since(state, restarted_at), timeout=20.0)
    reset_loop(probe, truth)
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_sim_reset_mid_run_restarts_plant_and_loop_rebalances(probe, running_loop_in_each_layout):
    _, truth, _ = running_loop_in_each_layout
    # By arrival, not by stamp: paced stamps may lag the wall clock on a loaded machine.
    before = len(truth)
    response = probe.call('/vdi/sim/reset', ResetSim, ResetSim.Request(beta=0.12, omega=0.0))
    assert response.success, response.message
    assert probe.wait_until(
        lambda: any(abs(m.beta - 0.12) < 0.01 for _, m in truth[before:]), timeout=5.0)
    stamps = [stamp(m) for _, m in truth]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'time went backwards on reset'
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)


def test_mode_switch_at_run_time(probe, running_loop_in_each_layout):
    _, truth, state = running_loop_in_each_layout
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'hover'})
    assert not results[0].successful and 'hover' in results[0].reason
    assert state[-1][1].mode == EffortCommand.MODE_TORQUE
    # The sim is torque-actuated: in acceleration mode its efforts are refused (zero effort).
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'acceleration'})
    assert results[0].successful, results[0].reason
    assert probe.wait_until(
        lambda: state[-1][1].mode == EffortCommand.MODE_ACCELERATION, timeout=5.0)
    # The switch starts from zero effort with the adaptation at the new mode's start.
    first = next(m for _, m in state if m.mode == EffortCommand.MODE_ACCELERATION)
    assert first.effort == 0.0 and first.status == ControllerState.STATUS_HOLD
    assert list(first.theta_hat) == [0.0] * 4
    results = probe.set_parameters('/vdi/vdi_controller', {'mode': 'torque'})
    assert results[0].successful, results[0].reason
    assert probe.call('/vdi/controller/reset', Trigger, Trigger.Request()).success
    assert wait_balanced(probe, truth, 2.0, timeout=20.0)
