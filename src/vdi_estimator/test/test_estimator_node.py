"""The vdi_estimator node against ros-api.md: outputs, bad input, calibration, parameters."""

import json
import math
import os
import pathlib
import random
import signal
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticStatus
from estimator_harness import ACCEL_SIGMA, Bench, GYRO_SIGMA, PERIOD, stamp_seconds
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from vdi_estimator import make_estimator
from vdi_estimator.estimate import (
    MSG_BAD_VARIANCE, MSG_FREE_FALL, MSG_GYRO_STALE, MSG_GYRO_STALE_NO_RATE, MSG_NONFINITE_ACCEL,
    MSG_NONFINITE_GYRO, MSG_OUT_OF_PLANE, STATUS_DEGRADED, STATUS_INVALID, STATUS_OK)
from vdi_estimator.imu_wire import CDR_LE, imu_values, NotLittleEndianCdr, read_imu
from vdi_estimator.parameters import ESTIMATOR_SCHEMA
from vdi_msgs.msg import EffortCommand

DEFAULTS = ESTIMATOR_SCHEMA.defaults()
FIELDS = ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'phi', 'beta', 'theta_variance',
          'theta_dot_variance', 'g_tilde_variance')


@pytest.fixture
def bench_factory():
    """Return make(overrides) -> Bench; every bench is closed at teardown."""
    benches = []

    def make(overrides=()):
        benches.append(Bench(overrides))
        return benches[-1]

    yield make
    for bench in benches:
        bench.close()


def pure_estimates(samples, **options):
    """Return what the pure estimator gives for the samples, as the node feeds it."""
    # The node's defaults unless given: told the efforts of a torque plant (none come here).
    options = {'mode': DEFAULTS['mode'], 'actuation': DEFAULTS['actuation'], **options}
    estimator = make_estimator(options.pop('mode'), geometry=(2.0, 0.25), **options)
    out = []
    for sample in samples:
        t = stamp_seconds(sample.stamp())
        out.append(estimator.update(t, sample.front, sample.rear, sample.gyro_rate,
                                    (tuple(sample.front_covariance),
                                     tuple(sample.rear_covariance)),
                                    sample.gyro_covariance[1]))
    return out


def assert_same(messages, estimates):
    assert len(messages) == len(estimates)
    for msg, estimate in zip(messages, estimates):
        assert (msg.status, msg.status_message) == (estimate.status, estimate.message)
        got = [getattr(msg, name) for name in FIELDS]
        np.testing.assert_array_equal(got, [getattr(estimate, name) for name in FIELDS])


# Outputs ------------------------------------------------------------------------------------

def test_known_stream_gives_the_pure_estimators_output(bench_factory):
    bench = bench_factory()
    samples = bench.samples(150, base_acceleration=1.5)
    bench.feed(samples)
    messages = bench.inclinations
    assert [msg.header.stamp for msg in messages] == [s.stamp() for s in samples]
    assert all(msg.header.frame_id == 'vdi_body' for msg in messages)
    assert_same(messages, pure_estimates(samples))
    assert all(msg.status == STATUS_OK for msg in messages)


def test_run_time_change_of_centripetal_source_takes_effect(bench_factory):
    bench = bench_factory()
    result = bench.node.set_parameters([Parameter('centripetal_source', value='gyro')])[0]
    assert result.successful, result.reason
    samples = bench.samples(50)
    bench.feed(samples)
    assert_same(bench.inclinations, pure_estimates(samples, centripetal_source='gyro'))


# Effort --------------------------------------------------------------------------------------

EFFORTS = [0.0 if k < 20 else 300.0 * math.sin(0.3 * k) for k in range(80)]   # N m


def effort_publisher(bench):
    """Return a publisher of effort, matched both ways with the node."""
    publisher = bench.tester.create_publisher(EffortCommand, 'effort', 10)
    bench.spin_until(lambda: publisher.get_subscription_count() == 1
                     and bench.node._effort_subscription.get_publisher_count() == 1, 15.0,
                     'the effort match')
    return publisher


def send_effort(publisher, effort, stamp, mode=EffortCommand.MODE_TORQUE):
    msg = EffortCommand(mode=mode, effort=effort)
    msg.header.stamp = stamp
    publisher.publish(msg)


def test_each_set_is_estimated_with_the_effort_held_before_it(bench_factory):
    bench = bench_factory([('mode', 'fused'), ('actuation', 'torque'), ('effort_wait', 5.0)])
    publisher = effort_publisher(bench)
    samples = bench.samples(len(EFFORTS))
    for k, sample in enumerate(samples):
        # The worst order for a lockstep loop: the next sample before the previous answer.
        bench.publish(sample)
        if k > 0:
            bench.spin_for(0.005)
            send_effort(publisher, EFFORTS[k - 1], samples[k - 1].stamp())
        bench.wait_for_inclination(sample)
    assert len(bench.inclinations) == len(samples)
    held = [0.0] + EFFORTS[:-1]   # zero before the first command, as the plant holds it
    estimator = make_estimator('fused', geometry=(2.0, 0.25), actuation='torque')
    expected = [estimator.update(stamp_seconds(s.stamp()), s.front, s.rear, s.gyro_rate,
                                 (tuple(s.front_covariance), tuple(s.rear_covariance)),
                                 s.gyro_covariance[1], applied_effort=u)
                for s, u in zip(samples, held)]
    assert_same(bench.inclinations, expected)
    # The efforts changed the estimate: without them it differs.
    unaware = pure_estimates(samples, mode='fused')
    assert any(m.theta != e.theta for m, e in zip(bench.inclinations, unaware))
    _, values = bench.next_diagnostics()
    assert values['efforts received'] == str(len(samples) - 1)
    assert values['effort waits timed out'] == '0'


def test_a_controller_that_stops_answering_delays_one_set_only(bench_factory):
    bench = bench_factory([('mode', 'fused'), ('effort_wait', 0.2)])
    publisher = effort_publisher(bench)
    first, *rest = bench.samples(30)
    bench.feed([first])
    send_effort(publisher, 10.0, first.stamp())
    bench.spin_for(0.1)
    started = time.monotonic()
    bench.feed(rest)
    # One wait of effort_wait for the missing answer, then no more waiting.
    assert time.monotonic() - started < 0.2 + 5.0
    assert len(bench.inclinations) == 30
    _, values = bench.next_diagnostics()
    assert values['effort waits timed out'] == '1'


def test_efforts_of_another_mode_are_rejected_and_counted(bench_factory):
    bench = bench_factory([('mode', 'fused'), ('actuation', 'torque'), ('effort_wait', 0.0)])
    publisher = effort_publisher(bench)
    samples = bench.samples(20)
    for sample in samples:
        bench.feed([sample])
        send_effort(publisher, 50.0, sample.stamp(), mode=EffortCommand.MODE_ACCELERATION)
    bench.spin_for(0.2)
    # Every command was rejected: the estimates are those of an estimator told nothing.
    assert_same(bench.inclinations, pure_estimates(samples, mode='fused', actuation='torque'))
    _, values = bench.next_diagnostics()
    assert values['efforts rejected mode'] == str(len(samples))


# Bad input: each case feeds good samples, the bad one, good ones again ----------------------

def set_value(source, index, value):
    def mutate(bench, sample):
        if source == 'gyro':
            sample.gyro_rate = value
        else:
            getattr(sample, source)[index] = value
        return [sample]
    return mutate


def set_covariance(source, diagonal):
    def mutate(bench, sample):
        setattr(sample, f'{source}_covariance', list(diagonal))
        return [sample]
    return mutate


def set_frame(source, frame):
    def mutate(bench, sample):
        sample.frames[source] = frame
        return [sample]
    return mutate


def duplicate(bench, sample):
    return [sample, sample]


def out_of_order(bench, sample):
    sample.t -= 1.5 * PERIOD
    return [sample]


def future_stamp(bench, sample):
    sample.t = time.time() + 3600.0
    return [sample]


def free_fall(bench, sample):
    sample.front, sample.rear = [0.0, 0.0, 0.5], [0.0, 0.0, 0.5]
    return [sample]


NAN, INF = math.nan, math.inf
INVALID_ACCEL = (STATUS_INVALID, MSG_NONFINITE_ACCEL)
INVALID_VARIANCE = (STATUS_INVALID, MSG_BAD_VARIANCE)
OK = (STATUS_OK, '')
BAD_INPUT = {
    # name: (mutation, (status, message) of the sample or None for no output, counters that grow)
    'front x NaN': (set_value('front', 0, NAN), INVALID_ACCEL,
                    {'imu/front flagged nonfinite_value': 1}),
    'front y inf': (set_value('front', 1, INF), INVALID_ACCEL,
                    {'imu/front flagged nonfinite_value': 1}),
    'front z -inf': (set_value('front', 2, -INF), INVALID_ACCEL, {}),
    'rear x inf': (set_value('rear', 0, INF), INVALID_ACCEL,
                   {'imu/rear flagged nonfinite_value': 1}),
    'rear y NaN': (set_value('rear', 1, NAN), INVALID_ACCEL, {}),
    'rear z NaN': (set_value('rear', 2, NAN), INVALID_ACCEL, {}),
    'gyro NaN': (set_value('gyro', 1, NAN), (STATUS_INVALID, MSG_NONFINITE_GYRO),
                 {'gyro flagged nonfinite_value': 1}),
    'gyro -inf': (set_value('gyro', 1, -INF), (STATUS_INVALID, MSG_NONFINITE_GYRO), {}),
    'front covariance negative': (set_covariance('front', [1e-4, -1e-4, 1e-4]), INVALID_VARIANCE,
                                  {'imu/front flagged bad_covariance': 1}),
    'rear covariance NaN': (set_covariance('rear', [1e-4, 1e-4, NAN]), INVALID_VARIANCE,
                            {'imu/rear flagged bad_covariance': 1}),
    'rear covariance inf': (set_covariance('rear', [INF, 1e-4, 1e-4]), INVALID_VARIANCE, {}),
    'gyro covariance negative': (set_covariance('gyro', [1e-6, -1e-6, 1e-6]), INVALID_VARIANCE,
                                 {'gyro flagged bad_covariance': 1}),
    'front covariance zero (unknown)': (set_covariance('front', [0.0, 0.0, 0.0]), OK,
                                        {'imu/front flagged unknown_covariance': 1}),
    'rear covariance -1 (unknown)': (set_covariance('rear', [-1.0, 0.0, 0.0]), OK,
                                     {'imu/rear flagged unknown_covariance': 1}),
    'gyro covariance -1 (unknown)': (set_covariance('gyro', [-1.0, 0.0, 0.0]), OK,
                                     {'gyro flagged unknown_covariance': 1}),
    'front message on imu/rear': (set_frame('rear', 'vdi_front'), None,
                                  {'imu/rear rejected wrong_frame_id': 1,
                                   'imu/front dropped unmatched': 1}),
    'rear message on imu/front': (set_frame('front', 'vdi_rear'), None,
                                  {'imu/front rejected wrong_frame_id': 1}),
    'gyro without frame_id': (set_frame('gyro', ''), (STATUS_DEGRADED, MSG_GYRO_STALE),
                              {'gyro rejected wrong_frame_id': 1}),
    'duplicate stamps': (duplicate, OK, {'imu/front dropped duplicate': 1,
                                         'imu/rear dropped duplicate': 1,
                                         'gyro dropped duplicate': 1}),
    'out-of-order stamps': (out_of_order, None, {'imu/front dropped out_of_order': 1,
                                                 'imu/rear dropped out_of_order': 1,
                                                 'gyro dropped out_of_order': 1}),
    'stamp an hour in the future': (future_stamp, None, {'imu/front rejected future_stamp': 1,
                                                         'imu/rear rejected future_stamp': 1,
                                                         'gyro rejected future_stamp': 1}),
    'out-of-plane motion': (set_value('front', 1, 3.0), (STATUS_DEGRADED, MSG_OUT_OF_PLANE), {}),
    'free fall': (free_fall, (STATUS_INVALID, MSG_FREE_FALL), {}),
}


@pytest.fixture(scope='module')
def shared_bench():
    bench = Bench()
    yield bench
    bench.close()


def counters(bench):
    """Return the numeric values of the node's diagnostics report."""
    _, _, values = bench.node._report()
    return {key: int(value) for key, value in values.items() if str(value).isdigit()}


@pytest.mark.parametrize('case', BAD_INPUT)
def test_bad_input_gets_its_status_and_the_node_recovers(shared_bench, case):
    mutate, expected, growth = BAD_INPUT[case]
    bench = shared_bench
    bench.feed(bench.samples(3))
    before = counters(bench)
    first = len(bench.inclinations)
    bad = bench.samples(1)[0]
    published = mutate(bench, bad)
    for sample in published:
        bench.publish(sample)
    good = bench.samples(3)
    bench.feed(good)
    outputs = bench.inclinations[first:]
    bad_stamp = published[0].stamp()
    for_bad = [(m.status, m.status_message) for m in outputs if m.header.stamp == bad_stamp]
    assert for_bad == ([] if expected is None else [expected])
    others = [m for m in outputs if m.header.stamp != bad_stamp]
    assert [m.header.stamp for m in others] == [s.stamp() for s in good], 'each good one once'
    assert all(m.status == STATUS_OK for m in others), [m.status_message for m in others]
    after = counters(bench)
    for key, count in growth.items():
        assert after[key] - before[key] == count, key


def test_gyro_silent_gives_degraded_after_gyro_timeout_then_recovers(bench_factory):
    bench = bench_factory([('gyro_timeout', 0.05)])
    bench.feed(bench.samples(20))
    first = len(bench.inclinations)
    silent = []
    deadline = time.monotonic() + 1.5   # beyond SILENT_AFTER for the diagnostics
    while time.monotonic() < deadline or len(silent) < 30:
        silent += bench.samples(1)
        bench.deliver(silent[-1], ('front', 'rear'))
        bench.spin_for(PERIOD)
    bench.wait_for_inclination(silent[-1])
    outputs = bench.inclinations[first:]
    assert [m.header.stamp for m in outputs] == [s.stamp() for s in silent]
    assert {(m.status, m.status_message) for m in outputs} == {(STATUS_DEGRADED, MSG_GYRO_STALE)}
    assert all(math.isfinite(m.theta) and math.isfinite(m.theta_dot) for m in outputs)
    status, values = bench.next_diagnostics()
    assert status.level == DiagnosticStatus.WARN
    assert 'no data on gyro' in status.message
    assert int(values['sets without gyro']) == len(silent)
    first = len(bench.inclinations)
    bench.feed(bench.samples(5))
    # While the gyro is stale a set does not wait for it: the first one back may go without.
    assert [m.status for m in bench.inclinations[first + 1:]] == [STATUS_OK] * 4


def test_gyro_never_seen_gives_degraded_without_rate(bench_factory):
    # The closed form's rule (fused carries a rate from the accelerometers, with its variance).
    bench = bench_factory([('gyro_timeout', 0.05), ('mode', 'closed_form')])
    bench.feed(bench.samples(20), ('front', 'rear'), lagging=True)
    assert len(bench.inclinations) == 20
    assert {(m.status, m.status_message) for m in bench.inclinations} == {
        (STATUS_DEGRADED, MSG_GYRO_STALE_NO_RATE)}
    assert all(math.isnan(m.theta_dot) and math.isfinite(m.theta) for m in bench.inclinations)


def test_one_accelerometer_silent_is_an_error_and_recovers(bench_factory):
    bench = bench_factory()
    bench.feed(bench.samples(5))
    first = len(bench.inclinations)
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        bench.publish(bench.samples(1)[0], ('front', 'gyro'))
        bench.spin_for(PERIOD)
    status, values = bench.next_diagnostics()
    assert len(bench.inclinations) == first, 'no set without the rear accelerometer'
    assert status.level == DiagnosticStatus.ERROR
    assert 'no data on imu/rear' in status.message
    assert float(values['imu/rear rate (Hz)']) == 0.0
    assert float(values['imu/front rate (Hz)']) > 10.0
    bench.feed(bench.samples(5))
    assert [m.status for m in bench.inclinations[first:]] == [STATUS_OK] * 5
    status, _ = bench.next_diagnostics()
    assert status.level != DiagnosticStatus.ERROR, status.message


def test_burst_of_ten_thousand_messages_is_survived(bench_factory):
    bench = bench_factory()
    bench.feed(bench.samples(5))
    burst = bench.samples(10000)
    messages = [sample.messages() for sample in burst]
    for source in ('front', 'rear', 'gyro'):
        for msg in messages:
            bench.publishers[source].publish(msg[source])
    bench.spin_for(2.0)
    pending = bench.node._sync.pending()
    assert max(pending.values()) <= bench.node._sync.max_pending
    first = len(bench.inclinations)
    good = bench.samples(5)
    bench.feed(good, timeout=30.0)
    outputs = bench.inclinations[first:]
    assert [m.header.stamp for m in outputs[-5:]] == [s.stamp() for s in good]
    assert all(m.status == STATUS_OK for m in outputs)
    status, values = bench.next_diagnostics()
    print(f'burst: {int(values["sets published"])} sets published, diagnostics: {status.message}')


def test_stamps_jumping_back_restart_the_pipeline(bench_factory):
    bench = bench_factory()
    bench.feed(bench.samples(5))
    first = len(bench.inclinations)
    bench.next_stamp = 10.0   # a restarted simulator
    restarted = bench.samples(5)
    bench.publish(restarted[0])
    bench.feed(restarted[1:])
    outputs = bench.inclinations[first:]
    assert [m.header.stamp for m in outputs] == [s.stamp() for s in restarted[1:]]
    assert all(m.status == STATUS_OK for m in outputs)
    assert counters(bench)['clock restarts'] == 1


def test_pause_of_all_inputs_then_resume(bench_factory):
    bench = bench_factory()
    bench.feed(bench.samples(5))
    bench.next_stamp += 5.0
    first = len(bench.inclinations)
    resumed = bench.samples(5)
    bench.feed(resumed)
    outputs = bench.inclinations[first:]
    assert [m.header.stamp for m in outputs] == [s.stamp() for s in resumed]
    # sync.py releases the first pair after a pause before its gyro can arrive (reported).
    assert (outputs[0].status, outputs[0].status_message) in [OK, (STATUS_DEGRADED,
                                                                   MSG_GYRO_STALE)]
    assert [m.status for m in outputs[1:]] == [STATUS_OK] * 4


def test_future_check_follows_sim_time_once_a_clock_arrives(bench_factory):
    bench = bench_factory([('use_sim_time', True)])
    bench.feed(bench.samples(3))   # no /clock yet: the node clock reads zero, no future check
    clock = bench.tester.create_publisher(Clock, '/clock', 10)
    bench.spin_until(lambda: clock.get_subscription_count() > 0, 10.0, '/clock subscriber')

    def set_sim_time(seconds):
        nanoseconds = round(seconds * 1e9)
        clock.publish(Clock(clock=rclpy.time.Time(nanoseconds=nanoseconds).to_msg()))
        bench.spin_until(lambda: bench.node.get_clock().now().nanoseconds == nanoseconds, 10.0,
                         'the simulated time')
    set_sim_time(bench.next_stamp - 10.0)
    bench.publish(bench.samples(1)[0])   # 10 s ahead of the simulated clock
    bench.spin_until(lambda: counters(bench)['gyro rejected future_stamp'] == 1, 10.0,
                     'the rejection')
    assert counters(bench)['imu/front rejected future_stamp'] == 1
    set_sim_time(bench.next_stamp)
    bench.feed(bench.samples(3))
    assert [m.status for m in bench.inclinations] == [STATUS_OK] * 6


def test_namespace_remap_moves_node_and_topics():
    executable = pathlib.Path(get_package_prefix('vdi_estimator'), 'lib', 'vdi_estimator',
                              'estimator_node')
    domain = random.randint(150, 230)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    node = subprocess.Popen([str(executable), '--ros-args', '-r', '__ns:=/robot1'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        observer = Node('namespace_observer', context=context)
        expected = {'/robot1/inclination', '/robot1/imu/front', '/robot1/imu/rear',
                    '/robot1/gyro', '/robot1/estimator/calibrate_gyro'}
        deadline = time.monotonic() + 20.0
        names, nodes = set(), []
        while time.monotonic() < deadline and not (expected <= names and nodes):
            names = {name for name, _ in observer.get_topic_names_and_types()}
            names |= {name for name, _ in observer.get_service_names_and_types()}
            nodes = [n for n in observer.get_node_names_and_namespaces()
                     if n == ('vdi_estimator', '/robot1')]
            time.sleep(0.1)
        assert expected <= names
        assert nodes, observer.get_node_names_and_namespaces()
    finally:
        context.try_shutdown()
        node.send_signal(signal.SIGINT)
        try:
            assert node.wait(10.0) == 0
        finally:
            if node.poll() is None:
                node.kill()
                node.wait(5.0)


def test_diagnostics_report_rates_and_status(bench_factory):
    bench = bench_factory()
    status, values = bench.next_diagnostics()
    assert status.level != DiagnosticStatus.OK
    assert 'no data on imu/front' in status.message or 'waiting' in status.message
    assert status.name == '/vdi/vdi_estimator'
    deadline = time.monotonic() + 1.5
    while time.monotonic() < deadline:
        bench.feed(bench.samples(1))
        bench.spin_for(PERIOD)
    status, values = bench.next_diagnostics()
    assert status.level == DiagnosticStatus.OK, status.message
    assert values['mode'] == DEFAULTS['mode'] and values['status'] == 'OK'
    assert 20.0 < float(values['inclination rate (Hz)']) < 150.0
    assert int(values['sets published']) == len(bench.inclinations)


# Calibration ---------------------------------------------------------------------------------

def at_rest(bench, **sway_options):
    """Yield the samples of a body at rest, tilted 0.05 rad, one by one."""
    options = {'amplitude': 0.0, 'tilt': 0.05, **sway_options}
    while True:
        yield bench.samples(1, **options)[0]


def test_calibrate_gyro_at_rest_stores_the_injected_bias(bench_factory):
    bench = bench_factory([('calibration_duration', 1.0)])
    bias = 0.0123
    response = bench.call('gyro', at_rest(bench, gyro_bias=bias))
    assert response.success, response.message
    stored = bench.node.get_parameter('gyro_bias').value
    n = 1.0 / PERIOD
    assert stored == pytest.approx(bias, abs=5.0 * GYRO_SIGMA / math.sqrt(n))
    assert f'{stored:.6g}' in response.message
    first = len(bench.inclinations)
    bench.feed(bench.samples(100, amplitude=0.0, gyro_bias=bias))
    rates = [m.theta_dot for m in bench.inclinations[first:]]
    assert abs(np.mean(rates)) < 5.0 * GYRO_SIGMA / math.sqrt(len(rates)) + abs(stored - bias)


def test_calibrate_accelerometers_at_rest_stores_the_split_difference(bench_factory):
    common = [0.1, -0.2, 0.05]
    bench = bench_factory([('calibration_duration', 2.0), ('accel_bias_front', common),
                           ('accel_bias_rear', common)])
    front_bias, rear_bias = np.array([0.02, -0.01, 0.03]), np.array([-0.01, 0.0, 0.01])
    response = bench.call('accelerometers', at_rest(
        bench, front_bias=front_bias, rear_bias=rear_bias))
    assert response.success, response.message
    difference = front_bias - rear_bias
    tolerance = 5.0 * ACCEL_SIGMA * math.sqrt(2.0 / 200.0) / 2.0
    front = np.array(bench.node.get_parameter('accel_bias_front').value)
    rear = np.array(bench.node.get_parameter('accel_bias_rear').value)
    np.testing.assert_allclose(front, np.add(common, difference / 2), atol=tolerance)
    np.testing.assert_allclose(rear, np.subtract(common, difference / 2), atol=tolerance)
    assert 'accel_bias_front' in response.message


def test_calibration_refused_while_moving(bench_factory):
    bench = bench_factory([('calibration_duration', 1.0)])
    swaying = at_rest(bench, amplitude=0.1, frequency=1.0)
    for kind in ('gyro', 'accelerometers'):
        response = bench.call(kind, swaying)
        assert not response.success
        assert 'moving' in response.message, response.message
    assert bench.node.get_parameter('gyro_bias').value == 0.0
    assert list(bench.node.get_parameter('accel_bias_front').value) == [0.0] * 3


def test_calibrate_gyro_refused_without_gyro_data(bench_factory):
    bench = bench_factory([('calibration_duration', 0.5)])
    response = bench.call('gyro', at_rest(bench), sources=('front', 'rear'))
    assert not response.success
    assert 'no gyro data' in response.message, response.message


def test_calibration_times_out_without_samples(bench_factory):
    bench = bench_factory([('calibration_duration', 0.5)])
    started = time.monotonic()
    response = bench.call('accelerometers')
    assert not response.success and 'no data' in response.message, response.message
    print(f'calibration time-out after {time.monotonic() - started:.2f} s (expected 2.0 s)')


def test_second_calibration_request_is_refused_while_one_runs(bench_factory):
    bench = bench_factory([('calibration_duration', 0.5)])
    first = bench.clients['gyro'].call_async(bench.clients['gyro'].srv_type.Request())
    bench.spin_until(lambda: bench.node._calibration is not None, 10.0, 'calibration start')
    second = bench.call('accelerometers')
    assert not second.success and 'already running' in second.message
    samples = at_rest(bench)
    deadline = time.monotonic() + 30.0
    while not first.done() and time.monotonic() < deadline:
        bench.feed([next(samples)])
    assert first.done() and first.result().success, first.result()


# Parameters ----------------------------------------------------------------------------------

@pytest.mark.parametrize('name,value,words', [
    ('sensor_baseline', '-0.25', 'sensor_baseline'),
    ('sensor_distance', '0.0', 'sensor_distance'),
    ('mode', 'hover', "'hover' is not one of"),
    ('sync_tolerance', 'fast', 'sync_tolerance'),
    ('accel_bias_front', '[0.1, 0.2]', 'needs 3 elements'),
])
def test_bad_start_up_parameter_exits_2_naming_it(name, value, words):
    executable = pathlib.Path(get_package_prefix('vdi_estimator'), 'lib', 'vdi_estimator',
                              'estimator_node')
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(150, 230)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([str(executable), '--ros-args', '-p', f'{name}:={value}'], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert words in result.stderr and name in result.stderr, result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize('name,value,words', [
    ('mode', 'hover', "'hover' is not one of"),
    ('sensor_baseline', 0.0, 'sensor_baseline'),
    ('sensor_distance', -2.0, 'sensor_distance'),
    ('gyro_bias', math.nan, 'gyro_bias'),
    ('accel_bias_rear', [0.0, 0.0], 'needs 3 elements'),
    ('queue_depth', 10, 'read-only'),
])
def test_bad_run_time_parameter_is_rejected_with_reason(bench_factory, name, value, words):
    bench = bench_factory()
    before = bench.node.get_parameter(name).value
    result = bench.node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert words in result.reason, result.reason
    assert np.array_equal(bench.node.get_parameter(name).value, before)
    bench.feed(bench.samples(3))
    assert [m.status for m in bench.inclinations] == [STATUS_OK] * 3


def test_mode_fused_is_accepted_when_available_else_rejected(bench_factory):
    bench = bench_factory([('mode', 'closed_form')])
    result = bench.node.set_parameters([Parameter('mode', value='fused')])[0]
    try:
        make_estimator('fused', geometry=(2.0, 0.25))
    except ImportError:
        assert not result.successful and 'not available' in result.reason
        return
    assert result.successful, result.reason
    samples = bench.samples(50)
    bench.feed(samples)
    # The node's output is the fused estimator's (of the default actuation), sample for
    # sample, and not the closed form's.
    assert_same(bench.inclinations, pure_estimates(samples, mode='fused', actuation='torque'))
    closed = pure_estimates(samples, mode='closed_form')
    assert not np.allclose([m.theta for m in bench.inclinations], [e.theta for e in closed])
    assert bench.node._report()[2]['mode'] == 'fused'


def workspace_file(relative):
    """Return a file of the workspace (the checkout above this package)."""
    return next(p / relative for p in pathlib.Path(__file__).resolve().parents
                if (p / relative).is_file())


# A stream through a separate node process loses nothing and every set is answered. The speed
# (1 kHz without drops) is the benchmark's figure, not a timed test: `python
# bench/estimator_node_bench.py --rate 1000 --duration 10` prints it.
def test_a_stream_through_the_node_process_loses_nothing():
    bench = subprocess.Popen(
        [sys.executable, str(workspace_file('bench/estimator_node_bench.py')), '--rate', '250',
         '--duration', '10', '--json'], stdout=subprocess.PIPE, text=True)
    try:
        output, _ = bench.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        bench.terminate()   # the bench stops its node on SIGTERM
        bench.communicate(timeout=30)
        pytest.fail('the 250 Hz bench did not finish within 180 s')
    print(output)
    report = json.loads(output.strip().splitlines()[-1])
    assert report['sent'] == 2500
    assert report['node_drops'] == 0, report['node_problems']
    assert report['node_sets_published'] == report['sent']
    assert report['received'] == report['sent']
    assert bench.returncode == 0


def test_declared_defaults_start_the_node(bench_factory):
    bench = bench_factory()
    for row in ESTIMATOR_SCHEMA.rows:
        value = bench.node.get_parameter(row.name).value
        value = list(value) if row.length else value
        assert value == row.default, row.name
        assert bench.node.describe_parameter(row.name).description == row.description


@pytest.mark.parametrize('frame_id', ['', 'a', 'vdi_front', 'vdi_gyro', 'seven77', 'x' * 21, 'ü'])
def test_read_imu_gives_every_field_of_the_serialized_message(frame_id):
    rng = np.random.default_rng(len(frame_id))
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1765432109, 987654321
    msg.header.frame_id = frame_id
    values = rng.standard_normal(37)
    for vector, start, axes in ((msg.orientation, 0, 'xyzw'), (msg.angular_velocity, 13, 'xyz'),
                                (msg.linear_acceleration, 25, 'xyz')):
        for offset, axis in enumerate(axes):
            setattr(vector, axis, float(values[start + offset]))
    msg.orientation_covariance = values[4:13]
    msg.angular_velocity_covariance = values[16:25]
    msg.linear_acceleration_covariance = values[28:37]
    data = serialize_message(msg)
    assert data[:2] == CDR_LE
    expected = (1765432109, 987654321, frame_id, tuple(values))
    assert read_imu(data) == expected
    # What the node reads of a deserialized message (any other encapsulation) is the same.
    assert imu_values(deserialize_message(data, Imu)) == expected
    with pytest.raises(NotLittleEndianCdr):
        read_imu(b'\x00\x00' + data[2:])


def test_malformed_data_is_rejected_not_raised(bench_factory):
    with pytest.raises(ValueError, match='malformed'):
        read_imu(CDR_LE + b'\x00\x00' + bytes(20))
    bench = bench_factory()
    for data in (CDR_LE + bytes(30), b'\x00\x07' + bytes(30), b''):
        bench.node._on_accel('front', data)
    assert counters(bench)['imu/front rejected malformed'] == 3
    bench.feed(bench.samples(3))
    assert [m.status for m in bench.inclinations] == [STATUS_OK] * 3
