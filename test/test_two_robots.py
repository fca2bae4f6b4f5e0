"""Two robots side by side under /robot1 and /robot2 on one domain do not cross-talk."""

import math
import time

from suite import start_suite
from vdi_msgs.msg import PendulumState

ROBOTS = {'/robot1': 0.08, '/robot2': -0.08}   # initial beta, rad: opposite leans


def test_two_namespaced_robots_balance_independently(processes, probe):
    truth = {}
    for namespace, beta in ROBOTS.items():
        # Lockstep: a loop that lags on these shared cores slows its own sim down instead of
        # letting its body fall (two robots in real time need about two cores of their own).
        start_suite(processes, {'sim': {'initial_beta': beta, 'real_time_factor': 1.0,
                                        'lockstep': True, 'paused': True}},
                    namespace=namespace)
        truth[namespace] = probe.record(f'{namespace}/truth', PendulumState)
    # Recorded from the first sample on: each sim starts once the probe is matched, and each body
    # steps only on its own loop's answers.
    for namespace in ROBOTS:
        assert probe.wait_until(
            lambda: probe.node.count_publishers(f'{namespace}/truth') == 1, timeout=30.0)
        time.sleep(1.0)
        (result,) = probe.set_parameters(f'{namespace}/vdi_sim', {'paused': False})
        assert result.successful, result.reason
    assert probe.wait_until(lambda: all(len(t) > 1000 for t in truth.values()), timeout=60.0)
    for namespace, beta in ROBOTS.items():
        samples = [m for _, m in truth[namespace]]
        # Each plant started from its own state and was brought upright by its own loop.
        assert abs(samples[0].beta - beta) < 0.05, namespace
        steady = [m.theta for m in samples[-300:]]
        assert math.sqrt(sum(t * t for t in steady) / len(steady)) < math.radians(0.3), namespace
        assert max(abs(t) for t in steady) < math.radians(1.0), namespace
        effort = f'{namespace}/effort'
        assert probe.node.count_publishers(effort) == 1, effort
        assert probe.node.count_subscribers(effort) == 2, effort   # its sim and estimator
    # Nothing of the default namespace exists.
    topics = [name for name, _ in probe.node.get_topic_names_and_types()]
    assert not [name for name in topics if name.startswith('/vdi/')], topics
