"""
Bad input at the node level: each node is fed malformed streams, in both layouts.

Each node runs alone, in its own process or composed in a container process.

Every case checks that the node keeps running, reports what the contract documents (a status and
message on its output, or a rejection it counts), and recovers when good input returns. Inputs
come from a probe node; the expected values are the kinematics of a body at rest.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from sensor_msgs.msg import Imu
from suite import LAYOUTS, start_suite
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination, PendulumState

G = 9.81
THETA = 0.05              # rad, the body at rest, leaning forward
ACCEL_VARIANCE = 1.2e-4   # (m/s^2)^2, about the datasheet noise at 100 Hz
GYRO_VARIANCE = 3.4e-6
RATE_HZ = 100.0


def imu(frame_id, stamp_ns, accel=None, rate=None):
    """Return an Imu message as the contract describes it (unused parts marked -1)."""
    message = Imu()
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    message.orientation_covariance[0] = -1.0
    if accel is None:
        message.linear_acceleration_covariance[0] = -1.0
    else:
        message.linear_acceleration.x, message.linear_acceleration.z = accel
        message.linear_acceleration_covariance[0::4] = [ACCEL_VARIANCE] * 3
    if rate is None:
        message.angular_velocity_covariance[0] = -1.0
    else:
        message.angular_velocity.y = rate
        message.angular_velocity_covariance[0::4] = [GYRO_VARIANCE] * 3
    return message


class SensorFeed:
    """Publish sample sets of a body at rest at THETA, stamped with the wall clock."""

    def __init__(self, probe):
        self.publishers = {name: probe.publisher(f'/vdi/{name}', Imu)
                           for name in ('imu/front', 'imu/rear', 'gyro')}

    def sample(self, stamp_ns):
        at_rest = (-G * math.sin(THETA), G * math.cos(THETA))
        return {'imu/front': imu('vdi_front', stamp_ns, accel=at_rest),
                'imu/rear': imu('vdi_rear', stamp_ns, accel=at_rest),
                'gyro': imu('vdi_gyro', stamp_ns, rate=0.0)}

    def send_until(self, probe, predicate, timeout):
        """Send good sets in 0.1 s bursts until predicate() holds; return whether it did."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(0.1)
            if probe.wait_until(predicate, timeout=0.0):
                return True
        return probe.wait_until(predicate, timeout=0.5)

    def send(self, seconds, change=None, skip=()):
        """Send sets for a while; change(messages) may spoil each set; skip silences topics."""
        for _ in range(int(seconds * RATE_HZ)):
            messages = self.sample(time.time_ns())
            if change:
                change(messages)
            for name, message in messages.items():
                if name not in skip:
                    self.publishers[name].publish(message)
            time.sleep(1.0 / RATE_HZ)


@pytest.fixture(params=LAYOUTS)
def estimator(processes, probe, request):
    nodes = start_suite(processes, roles=('estimator',), layout=request.param)
    inclination = probe.record('/vdi/inclination', Inclination)
    feed = SensorFeed(probe)
    # Sets sent before the estimator's subscriptions are matched are lost, not estimated.
    assert probe.wait_until(lambda: all(p.get_subscription_count() > 0
                                        for p in feed.publishers.values()), timeout=20.0), \
        nodes['estimator'].output
    # Until the node answers: a match seen from the publisher's side may not yet be one on the
    # subscriber's.
    assert feed.send_until(probe, lambda: inclination and inclination[-1][1].status ==
                           Inclination.STATUS_OK, timeout=20.0), nodes['estimator'].output
    return nodes['estimator'], feed, inclination


def spoil(name, field, value):
    def change(messages):
        message = messages[name]
        if field == 'frame_id':
            message.header.frame_id = value
        elif field.startswith('cov'):
            message.linear_acceleration_covariance[0] = value
        elif field == 'rate':
            message.angular_velocity.y = value
        else:
            setattr(message.linear_acceleration, field, value)
    return change


@pytest.mark.parametrize('change,status,words', [
    (spoil('imu/front', 'x', math.nan), Inclination.STATUS_INVALID, 'non-finite accelerometer'),
    (spoil('imu/rear', 'z', math.inf), Inclination.STATUS_INVALID, 'non-finite accelerometer'),
    (spoil('imu/front', 'y', -math.inf), Inclination.STATUS_INVALID, 'non-finite accelerometer'),
    (spoil('gyro', 'rate', math.nan), Inclination.STATUS_INVALID, 'non-finite gyro'),
    (spoil('imu/front', 'cov', -1e-4), Inclination.STATUS_INVALID, 'invalid sensor variance'),
    (spoil('imu/rear', 'y', 3.0), Inclination.STATUS_DEGRADED, 'out-of-plane'),
], ids=['nan-front-x', 'inf-rear-z', 'inf-front-y', 'nan-gyro', 'negative-covariance',
        'out-of-plane'])
def test_estimator_reports_bad_readings_and_recovers(probe, estimator, change, status, words):
    node, feed, inclination = estimator
    since = len(inclination)
    feed.send(0.5, change)
    assert probe.wait_until(lambda: any(
        m.status == status and words in m.status_message for _, m in inclination[since:]),
        timeout=5.0), [m.status_message for _, m in inclination[since:]][-3:]
    recovers(probe, node, feed, inclination)


def recovers(probe, node, feed, inclination):
    since = len(inclination)
    # Good sets until OK again, within 5 s (the mounting monitor averages over about 0.5 s).
    assert feed.send_until(probe, lambda: len(inclination) > since and
                           inclination[-1][1].status == Inclination.STATUS_OK,
                           timeout=5.0), node.output
    assert abs(inclination[-1][1].theta - THETA) < math.radians(3.0)
    assert node.popen.poll() is None, node.output


def test_estimator_gyro_silent_is_degraded_then_recovers(probe, estimator):
    node, feed, inclination = estimator
    since = len(inclination)
    feed.send(0.6, skip=('gyro',))
    assert probe.wait_until(lambda: any(
        m.status == Inclination.STATUS_DEGRADED and 'gyro stale' in m.status_message
        for _, m in inclination[since:]), timeout=5.0)
    recovers(probe, node, feed, inclination)


@pytest.mark.parametrize('name,spoiler', [
    ('frame_id', spoil('imu/front', 'frame_id', 'vdi_rear')),
    ('rear_silent', None),
    ('stamp_in_future', None),
])
def test_estimator_rejects_unusable_sets_without_output(probe, estimator, name, spoiler):
    node, feed, inclination = estimator
    if name == 'stamp_in_future':
        def spoiler(messages):
            for message in messages.values():
                message.header.stamp.sec += 3600
    feed.send(0.3, spoiler, skip=('imu/rear',) if name == 'rear_silent' else ())
    time.sleep(0.3)
    count = len(inclination)
    feed.send(0.3, spoiler, skip=('imu/rear',) if name == 'rear_silent' else ())
    time.sleep(0.3)
    # No set is complete or acceptable: nothing comes out, and the node stays up.
    assert len(inclination) == count, [m.status_message for _, m in inclination[count:]]
    recovers(probe, node, feed, inclination)


def test_estimator_drops_duplicate_and_old_stamps_and_survives_a_burst(probe, estimator):
    node, feed, inclination = estimator
    stamp = time.time_ns()
    for messages in (feed.sample(stamp), feed.sample(stamp), feed.sample(stamp - 10**8)):
        for topic, message in messages.items():
            feed.publishers[topic].publish(message)
    time.sleep(0.5)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in inclination]
    assert stamps.count(stamp) <= 1 and (stamp - 10**8) not in stamps
    # 10^4 messages at once on one topic.
    burst = feed.sample(time.time_ns())['imu/front']
    for _ in range(10**4):
        feed.publishers['imu/front'].publish(burst)
    recovers(probe, node, feed, inclination)


def inclination_message(stamp_ns, theta=0.02, status=Inclination.STATUS_OK):
    message = Inclination(status=status, theta=theta, theta_dot=0.0, theta_ddot=0.0,
                          g_tilde=G, phi=0.0, beta=theta)
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    message.header.frame_id = 'vdi_body'
    return message


@pytest.mark.parametrize('layout', LAYOUTS)
def test_controller_acts_only_on_usable_inclinations(processes, probe, layout):
    nodes = start_suite(processes, roles=('controller',), layout=layout)
    effort = probe.record('/vdi/effort', EffortCommand)
    state = probe.record('/vdi/controller/state', ControllerState)
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    publisher = probe.publisher('/vdi/inclination', Inclination)

    def stamp_ns(message):
        return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec

    def answered():
        return {stamp_ns(m) for _, m in effort}

    def acted_on():
        return {stamp_ns(m) for _, m in state}

    def ignored():
        # How many inclinations the controller counted as not acted on (its /diagnostics).
        statuses = [s for _, m in diagnostics for s in m.status
                    if s.name == '/vdi/vdi_controller']
        values = {v.key: v.value for v in statuses[-1].values} if statuses else {}
        return int(values.get('invalid', 0)) + int(values.get('unusable', 0))

    def send(count, **fields):
        for _ in range(count):
            publisher.publish(inclination_message(time.time_ns(), **fields))
            time.sleep(1.0 / RATE_HZ)

    # Inclinations sent before the controller's subscription is matched are lost, not ignored.
    assert probe.wait_until(lambda: publisher.get_subscription_count() > 0, timeout=20.0), \
        nodes['controller'].output
    deadline = time.monotonic() + 20.0
    while not probe.wait_until(lambda: effort and effort[-1][1].effort != 0.0, timeout=0.0):
        assert time.monotonic() < deadline, nodes['controller'].output
        send(10)   # until the controller answers (its side of the match may lag)
    for count, bad in enumerate(({'status': Inclination.STATUS_INVALID}, {'theta': math.nan},
                                 {'theta': math.inf}), start=1):
        stamp = time.time_ns()
        publisher.publish(inclination_message(stamp, **bad))
        follower = stamp + 10**6
        publisher.publish(inclination_message(follower))
        # The controller takes them in order: once the good one is answered and the bad one
        # counted as ignored, the bad one was taken and not acted on: answered with the effort
        # sent before it (a lockstep sim steps on), without a controller state.
        assert probe.wait_until(lambda: follower in acted_on() and ignored() == count,
                                timeout=5.0), (bad, ignored())
        assert stamp not in acted_on(), bad
        replies = [m.effort for _, m in effort]
        stamps = [stamp_ns(m) for _, m in effort]
        assert stamp in answered() and replies[stamps.index(stamp)] == \
            replies[stamps.index(stamp) - 1], bad
    send(5, theta=2.0)                       # far beyond max_inclination: FALLEN
    assert probe.wait_until(
        lambda: state[-1][1].status == ControllerState.STATUS_FALLEN, timeout=5.0)
    send(20)
    assert state[-1][1].status == ControllerState.STATUS_FALLEN and effort[-1][1].effort == 0.0
    assert nodes['controller'].popen.poll() is None


@pytest.mark.parametrize('layout', LAYOUTS)
def test_sim_rejects_bad_efforts_and_keeps_publishing(processes, probe, layout):
    nodes = start_suite(processes, {'sim': {'initial_beta': 0.0}}, roles=('sim',), layout=layout)
    truth = probe.record('/vdi/truth', PendulumState)
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    publisher = probe.publisher('/vdi/effort', EffortCommand)
    # Messages sent before the sim's subscription is matched would be lost, not rejected.
    assert probe.wait_until(lambda: len(truth) > 50 and publisher.get_subscription_count() > 0,
                            timeout=20.0), nodes['sim'].output

    def command(effort, mode=EffortCommand.MODE_TORQUE, ahead_ns=0):
        message = EffortCommand(mode=mode, effort=effort)
        latest = truth[-1][1].header.stamp
        stamp = latest.sec * 10**9 + latest.nanosec + ahead_ns
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 10**9)
        return message

    def sim_counts():
        statuses = [s for _, m in diagnostics for s in m.status if s.name == '/vdi/vdi_sim']
        return {v.key: int(v.value) for v in statuses[-1].values
                if v.key.startswith('efforts_')} if statuses else {}

    for bad in (command(math.nan), command(math.inf),
                command(50.0, EffortCommand.MODE_ACCELERATION),
                command(50.0, ahead_ns=3600 * 10**9)):
        publisher.publish(bad)
        time.sleep(0.05)   # one at a time: the sim's queue is 10 deep
    expected = {'efforts_rejected_non_finite': 2, 'efforts_rejected_mode': 1,
                'efforts_rejected_stamp': 1}
    assert probe.wait_until(lambda: all(sim_counts().get(key, 0) >= count
                                        for key, count in expected.items()), timeout=5.0), \
        sim_counts()
    for _ in range(10**4):
        publisher.publish(command(-math.inf))
    time.sleep(1.0)
    assert all(m.effort == 0.0 for _, m in truth[-50:])
    assert nodes['sim'].popen.poll() is None
    count = len(truth)
    assert probe.wait_until(lambda: len(truth) > count + 50, timeout=10.0)
    # A good command is applied again.
    publisher.publish(command(30.0))
    assert probe.wait_until(lambda: truth[-1][1].effort == 30.0, timeout=5.0)
