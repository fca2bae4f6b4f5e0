"""The installed sim_node as its own process: start-up errors, 100 Hz pacing, lockstep speed."""

import time

from ament_index_python.packages import get_package_prefix
import pytest
from sim_probe import Probe, spin_for, spin_until, stamp_ns, vector

SIM_NODE = f"{get_package_prefix('vdi_sim')}/lib/vdi_sim/sim_node"
ACCEL_VARIANCE = 1.57e-3 ** 2 * 100.0 / 2  # sigma^2 = rho^2 f_s / 2 at the defaults
GYRO_VARIANCE = 2.62e-4 ** 2 * 100.0 / 2
START_TIMEOUT = 30.0


def sim_args(namespace, *parameters):
    args = [SIM_NODE, '--ros-args', '-r', f'__ns:={namespace}']
    for parameter in parameters:
        args += ['-p', parameter]
    return args


@pytest.mark.parametrize('parameters,words', [
    (['rate_hz:=0.5'], "parameter 'rate_hz'"),
    (['actuation:=hover'], "parameter 'actuation': 'hover' is not one of torque, acceleration"),
    (['seed:=1.5'], "parameter 'seed'"),
    (['actuation:=acceleration', 'base_profile:=square'], "parameter 'base_profile'"),
    (['initial_beta:=1.6'], "parameter 'initial_beta'"),
])
def test_bad_start_up_parameter_exits_2_naming_it(start_process, namespace, parameters, words):
    sim = start_process(sim_args(namespace, *parameters), 'sim')
    assert sim.wait(START_TIMEOUT) == 2, sim.output
    assert '[FATAL]' in sim.output and words in sim.output, sim.output
    assert 'Traceback' not in sim.output


def covariance_diagonal(covariance):
    return [covariance[i] for i in (0, 4, 8)], [covariance[i] for i in (1, 2, 3, 5, 6, 7)]


def test_paced_100_hz_for_five_seconds(start_process, context, executor, namespace):
    probe = Probe(context, namespace)
    executor.add_node(probe.node)
    # Upright and unforced, the body stays balanced (the noise is on the sensors only).
    sim = start_process(sim_args(namespace, 'initial_beta:=0.0'), 'sim')
    assert spin_until(executor, lambda: len(probe.truth) >= 10, START_TIMEOUT), sim.output
    first = len(probe.truth) - 1
    assert spin_until(executor, lambda: probe.received_at[-1] - probe.received_at[first] >= 5.0,
                      30.0)
    last = len(probe.truth) - 1
    wall = probe.received_at[last] - probe.received_at[first]
    samples = (stamp_ns(probe.truth[last]) - stamp_ns(probe.truth[first])) // 10_000_000
    print(f'\npaced 100 Hz: {samples} samples in {wall:.3f} s of wall time '
          f'({samples / wall:.2f} Hz)')
    assert last - first == samples, 'truth messages lost'
    assert samples == pytest.approx(100.0 * wall, rel=0.02)
    spin_for(executor, 0.5)  # the sensor messages of the last sample counted may still come
    assert sim.interrupt(10.0) == 0, sim.output

    stamps = {topic: [stamp_ns(msg) for msg in probe.messages[topic]]
              for topic in ('imu/front', 'imu/rear', 'gyro', 'truth')}
    for topic, values in stamps.items():
        assert all(b > a for a, b in zip(values, values[1:])), f'{topic}: stamps not increasing'
    # Over the measured window (discovery may match the four topics at different times).
    window = {topic: [stamp for stamp in values
                      if stamps['truth'][first] <= stamp <= stamps['truth'][last]]
              for topic, values in stamps.items()}
    assert window['imu/front'] == window['imu/rear'] == window['gyro'] == window['truth']
    # Wall clock at start + sim time: a latency of well under a second.
    assert abs(probe.received_at[last] - time.monotonic() + time.time()
               - stamps['truth'][last] * 1e-9) < 1.0

    for frame, msg in zip(('vdi_front', 'vdi_rear'), (probe.messages['imu/front'][-1],
                                                      probe.messages['imu/rear'][-1])):
        assert msg.header.frame_id == frame
        assert msg.orientation_covariance[0] == -1.0
        assert msg.angular_velocity_covariance[0] == -1.0
        diagonal, off = covariance_diagonal(msg.linear_acceleration_covariance)
        assert diagonal == pytest.approx([ACCEL_VARIANCE] * 3, rel=1e-12) and off == [0.0] * 6
        assert vector(msg.linear_acceleration)[2] == pytest.approx(9.81, abs=0.05)
    gyro = probe.messages['gyro'][-1]
    assert gyro.header.frame_id == 'vdi_gyro'
    assert gyro.orientation_covariance[0] == -1.0
    assert gyro.linear_acceleration_covariance[0] == -1.0
    diagonal, off = covariance_diagonal(gyro.angular_velocity_covariance)
    assert diagonal == pytest.approx([GYRO_VARIANCE] * 3, rel=1e-12) and off == [0.0] * 6
    assert probe.truth[-1].header.frame_id == 'world'
    status, values = probe.sim_status()
    assert status.level == status.OK, status
    assert float(values['sample_rate_hz']) > 50.0


def test_lockstep_runs_20_s_of_sim_time_well_under_20_s(start_process, context, executor,
                                                        namespace):
    sim_time = 20.0
    samples = int(sim_time * 100) + 1

    def respond(k, truth):
        return -2000.0 * truth.beta - 500.0 * truth.omega
    probe = Probe(context, namespace, respond=respond, topics=('truth',))
    executor.add_node(probe.node)
    sim = start_process(sim_args(namespace, 'lockstep:=true', 'real_time_factor:=0.0',
                                 'lockstep_timeout:=5.0'), 'sim')
    assert spin_until(executor, lambda: len(probe.truth) >= 1, START_TIMEOUT), sim.output
    assert spin_until(executor, lambda: len(probe.truth) >= samples, 2 * sim_time), sim.output
    wall = probe.received_at[samples - 1] - probe.received_at[0]
    print(f'\nlockstep through two processes: {samples - 1} steps in {wall:.2f} s = '
          f'{(samples - 1) / wall:.0f} steps/s ({sim_time / wall:.1f}x real time)')
    truth = probe.truth[:samples]
    assert [stamp_ns(b) - stamp_ns(a) for a, b in zip(truth, truth[1:])] == \
        [10_000_000] * (samples - 1)
    # Every step used the answer to its sample: no lockstep timeout.
    assert all(b.effort == respond(k, a) for k, (a, b) in enumerate(zip(truth, truth[1:])))
    assert wall < 0.5 * sim_time
    assert sim.interrupt(10.0) == 0, sim.output
