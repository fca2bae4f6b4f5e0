"""
A recorded demo run, replayed into a fresh estimator and reprocessed offline, gives it back.

One demo run (torque, 10 deg, 3 s) is recorded with its sensor topics and efforts; `play
--rate 0` sends those into a new estimator_node (config/vdi.yaml: the fused estimator, told the
efforts) and `reprocess` runs the estimator's pure modules over the same bag. Same samples, same
efforts, same synchronization, same arithmetic: both must give the recorded inclination back
sample for sample, to rounding (1e-12; the batch of reprocess is the same code as update).
"""

import re
import subprocess
import time

import numpy as np
from suite import CONFIG, node_command
from vdi_analysis.bag import read_messages
from vdi_common.testing import executable_path
from vdi_msgs.msg import Inclination

SENSOR_TOPICS = ('/vdi/imu/front', '/vdi/imu/rear', '/vdi/gyro')
PLAYED = (*SENSOR_TOPICS, '/vdi/effort')
FIELDS = ('theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'phi', 'beta', 'theta_variance',
          'theta_dot_variance', 'g_tilde_variance')
ANGLE_DEG, DURATION = 10.0, 3.0
RATE_HZ = 100.0


def inclination_table(messages):
    """Return {'stamp': ns, 'status', 'message', field: array} of Inclination messages."""
    return {
        'stamp': np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                           for m in messages], dtype=np.int64),
        'status': np.array([m.status for m in messages]),
        'message': [m.status_message for m in messages],
        'frame_id': {m.header.frame_id for m in messages},
        **{name: np.array([getattr(m, name) for m in messages]) for name in FIELDS}}


def assert_same(replayed, recorded, what):
    """Assert that the first len(recorded) replayed sets equal the recorded ones."""
    count = len(recorded['stamp'])
    np.testing.assert_array_equal(replayed['stamp'][:count], recorded['stamp'], err_msg=what)
    np.testing.assert_array_equal(replayed['status'][:count], recorded['status'], err_msg=what)
    assert replayed['message'][:count] == recorded['message'], what
    assert replayed['frame_id'] == recorded['frame_id'], what
    for name in FIELDS:
        np.testing.assert_allclose(replayed[name][:count], recorded[name], rtol=0.0,
                                   atol=1e-12, err_msg=f'{what}: {name}')


def test_demo_bag_replays_and_reprocesses_to_the_recorded_inclination(
        processes, probe, ros_env, tmp_path):
    result = subprocess.run(
        [str(executable_path('vdi_bringup', 'demo')), 'torque', '--angles', str(ANGLE_DEG),
         '--duration', str(DURATION), '-o', str(tmp_path / 'demo')],
        env=ros_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    bag = tmp_path / 'demo' / f'{ANGLE_DEG:g}deg'
    recorded = inclination_table(
        [m for _, _, _, m in read_messages(bag, ['/vdi/inclination'])])
    stamps = {topic: [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                      for _, _, _, m in read_messages(bag, [topic])] for topic in SENSOR_TOPICS}
    # The samples complete in the bag (its end may cut one): each gives one inclination.
    complete = sorted(set.intersection(*(set(s) for s in stamps.values())))
    assert len(complete) >= RATE_HZ * DURATION
    # Every sample of the run was estimated (lockstep); the last one may miss the bag's end.
    assert len(recorded['stamp']) >= len(complete) - 1
    span = (complete[-1] - complete[0]) * 1e-9

    replayed = probe.record('/vdi/inclination', Inclination)
    # As in the lockstep run, each set waits for the effort answering the previous one.
    estimator = processes(node_command('estimator', {'effort_wait': 1.0},
                                       directory=processes.directory), 'estimator')
    # Matched on the probe's side; the estimator's side completes with it, well before the
    # player's own wait for its subscribers is over.
    assert probe.wait_until(lambda: replayed.subscription.get_publisher_count() == 1,
                            30.0), estimator.output
    player = processes([str(executable_path('vdi_bringup', 'play')), str(bag), '--rate', '0',
                        '--pace-by', 'inclination', '--topics', *PLAYED], 'play')
    assert player.wait(timeout=60) == 0, player.output
    # Paced by the answers: a burst of the whole bag (--rate 0 alone) lost samples between the
    # processes in CI. Anything lost fails below.
    assert probe.wait_until(lambda: len(replayed) >= len(complete), 10.0), (
        len(replayed), player.output, estimator.output)
    time.sleep(0.2)   # nothing more may come
    live = inclination_table([m for _, m in replayed])
    np.testing.assert_array_equal(live['stamp'], complete)
    assert_same(live, recorded, 'play into estimator_node')
    elapsed = float(re.search(r'messages on \d+ topics in ([0-9.]+) s', player.output)[1])
    answering = replayed[-1][0] - replayed[0][0]
    print(f'\nplay --rate 0: {span:.2f} s of {RATE_HZ:g} Hz data (3 topics) in {elapsed:.3f} s, '
          f'{span / elapsed:.1f}x real time; the estimator answered in {answering:.3f} s '
          f'({span / answering:.1f}x; its own speed bounds a replay through it)')

    result = subprocess.run(
        [str(executable_path('vdi_analysis', 'reprocess')), str(bag), '-o',
         str(tmp_path / 'reprocessed'), '--params-file', str(CONFIG)],
        env=ros_env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    offline = inclination_table(
        [m for _, _, _, m in read_messages(tmp_path / 'reprocessed', ['/vdi/inclination'])])
    np.testing.assert_array_equal(offline['stamp'], complete)
    assert_same(offline, recorded, 'reprocess')
    assert_same(offline, live, 'reprocess against play')
    # Speed is printed, not asserted: its figure belongs to bench/reprocess_bench.py.
    print(result.stdout)
