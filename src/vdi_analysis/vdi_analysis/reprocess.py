"""
The estimator over a recorded bag, offline: the node's pure modules, in the node's order.

usage: reprocess BAG -o OUT [--mode closed_form|fused] [-p NAME:=VALUE ...]
                 [--params-file FILE ...] [--namespace NS] [--csv FILE]

The estimator's parameters are resolved against `vdi_estimator.parameters.ESTIMATOR_SCHEMA` as
the node would: the defaults, then each --params-file as rcl applies it to the node
NS/vdi_estimator, then -p (YAML values), then --mode. The bag's NS/imu/front, NS/imu/rear and
NS/gyro (sensor_msgs/Imu) are read in the bag's order as raw CDR (`imu_wire.read_imu`) and go
through what the node does with them: the frame_id check, `vdi_estimator.readings` (the
rotation by each sensor's `*_rotation` into vdi_body, covariance defaults, flags),
`sync.StampSynchronizer` from `build_synchronizer`, the restart when time jumps back, the
estimator from `build_estimator`. The completed sets are estimated in chunks with the
estimator's batch, which gives the results of one update per set, and each set goes through the
node's mounting monitor (`readings.check_mounting`), whose failed checks turn an OK or DEGRADED
estimate into DEGRADED with its message (`mounting_check.mounting_status`). What the node checks
against its own clock (a stamp max_future ahead of it) has no counterpart offline. The
commands on NS/effort of the estimator's `actuation`, when the bag has them, give each set the
effort held before it, as the node takes it in a lockstep loop.

OUT is a new bag with NS/inclination (vdi_msgs/Inclination, stamped with the front stamp, frame
body_frame_id, as the node publishes it; bag time: that of the message that completed the set)
and, when the input has it, NS/truth copied as it is, so that `plot OUT` compares with the
truth. The CSV (default OUT/inclination.csv) has one row per inclination: stamp (ns), t (s from
the first), status, status_message, the estimate's fields and, with a truth, truth_theta (the
truth sample of the same stamp, empty if none). The summary printed at the end: sets per status,
dropped and rejected samples, sets per failed mounting check (as the node's counters), the theta
error against the truth, and the speed.
"""

import argparse
import csv
import math
from pathlib import Path
import sys
import time
from typing import NamedTuple

import numpy as np
from rosbags.rosbag2 import Reader, ReaderError
from tqdm import tqdm
from vdi_analysis.bag import BagWriter, make_typestore, register_type
from vdi_analysis.inclination_cdr import serialize_inclination, VALUE_FIELDS
from vdi_analysis.parameter_files import node_parameters
from vdi_common.actuation import mode_code
from vdi_common.mounting import Mounting
from vdi_common.schema import ParameterError
from vdi_common.stamps import NANOSECONDS
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from vdi_estimator.imu_wire import imu_values, NotLittleEndianCdr, read_imu
from vdi_estimator.mounting_check import CHECKS, mounting_status, MountingMonitor
from vdi_estimator.parameters import build_estimator, build_synchronizer, ESTIMATOR_SCHEMA
from vdi_estimator.parameters import NO_ACTUATION
from vdi_estimator.readings import accel_input, check_mounting, estimate_sets, gyro_input
from vdi_estimator.readings import RestartDetector
from vdi_estimator.sync import SOURCES
import yaml

IMU_TYPE = 'sensor_msgs/msg/Imu'
TRUTH_TYPE = 'vdi_msgs/msg/PendulumState'
EFFORT_TYPE = 'vdi_msgs/msg/EffortCommand'
INCLINATION_TYPE = 'vdi_msgs/msg/Inclination'
TOPICS = {'front': 'imu/front', 'rear': 'imu/rear', 'gyro': 'gyro'}
STATUS_NAMES = {STATUS_OK: 'OK', STATUS_DEGRADED: 'DEGRADED', STATUS_INVALID: 'INVALID'}


CHUNK = 256   # sets estimated at once


class Row(NamedTuple):
    """One inclination: stamp (ns), status, status message, the VALUE_FIELDS in order."""

    stamp: int
    status: int
    message: str
    values: list


class BagInputError(ValueError):
    """A bag that cannot be reprocessed (missing, unreadable, without the sensor topics)."""


class Reprocessor:
    """
    The estimator node's input path, estimator and mounting monitor, fed message by message.

    Completed sets are estimated in chunks of CHUNK with the estimators' batch, which gives the
    results of one update per set; each result, with the mounting monitor's verdict on its set,
    goes to sink(timestamp, Row) in set order. `mounting_failed`: sets per failed check.
    """

    def __init__(self, values, sink, efforts=None):
        """
        Build the estimator and synchronizer of resolved estimator parameter values.

        efforts: (stamps ns increasing, efforts) of the commands of the estimator's actuation,
        or None: each set gets the newest one stamped before it (zero before the first), as
        the node gives it in a lockstep loop.
        """
        self.values = values
        self._efforts = efforts
        self.estimator = build_estimator(values)
        self.synchronizer = build_synchronizer(values)
        self.restart = RestartDetector(values['max_future'])
        self.monitor = MountingMonitor((values['sensor_distance'], values['sensor_baseline']))
        self.mounting_failed = dict.fromkeys(CHECKS, 0)
        self.rejected = {source: {'wrong_frame_id': 0, 'malformed': 0} for source in SOURCES}
        self.flagged = {source: {} for source in SOURCES}
        # source: (expected frame_id, Imu fields -> input, default variance, mounting)
        self._inputs = {
            source: (values[f'{source}_frame_id'], gyro_input if source == 'gyro' else accel_input,
                     values['gyro_noise_variance' if source == 'gyro' else 'accel_noise_variance'],
                     Mounting(values[f'{source}_rotation']))
            for source in SOURCES}
        self._sink = sink
        self._pending = []   # (bag timestamp, SampleSet) not estimated yet
        self._typestore = None

    def push(self, source, data, timestamp):
        """Take one serialized Imu of source, received at the bag timestamp (ns)."""
        try:
            try:
                sec, nanosec, frame_id, fields = read_imu(data)
            except NotLittleEndianCdr:
                sec, nanosec, frame_id, fields = imu_values(self._deserialize(data))
        except Exception:   # whatever a malformed message raises, as the node counts it
            self.rejected[source]['malformed'] += 1
            return
        expected, to_input, default_variance, mounting = self._inputs[source]
        if frame_id != expected:
            self.rejected[source]['wrong_frame_id'] += 1
            return
        sample, flags = to_input(fields, default_variance, mounting)
        if flags:
            for flag, _ in flags:
                self.flagged[source][flag] = self.flagged[source].get(flag, 0) + 1
        t = sec + nanosec * 1e-9
        if self.restart.jumped_back(source, t):
            self.flush()
            self.synchronizer.reset()
            self.estimator.reset()
            self.monitor.reset()
        completed = self.synchronizer.push(source, t, ((sec, nanosec), sample))
        if completed:
            self._pending.extend((timestamp, sample_set) for sample_set in completed)
            if len(self._pending) >= CHUNK:
                self.flush()

    def flush(self):
        """Estimate the pending sets and hand them to the sink."""
        if not self._pending:
            return
        sets = [sample_set for _, sample_set in self._pending]
        applied = None
        if self._efforts is not None:
            stamps, efforts = self._efforts
            set_stamps = [sec * NANOSECONDS + nanosec
                          for (sec, nanosec), _ in (s.front for s in sets)]
            before = np.searchsorted(stamps, set_stamps, side='left') - 1
            applied = np.where(before >= 0, efforts[np.maximum(before, 0)], 0.0)
        results = estimate_sets(self.estimator, sets, applied)
        values = np.column_stack([results[name] for name in VALUE_FIELDS]).tolist()
        for (timestamp, sample_set), status, message, row in zip(
                self._pending, results['status'].tolist(), results['message'], values):
            failed = check_mounting(self.monitor, sample_set)
            if failed:
                for check in failed:
                    self.mounting_failed[check] += 1
                status, message = mounting_status(status, message, failed)
            sec, nanosec = sample_set.front[0]
            self._sink(timestamp, Row(sec * NANOSECONDS + nanosec, status, message, row))
        self._pending = []

    def _deserialize(self, data):
        if self._typestore is None:
            self._typestore = make_typestore()
        return self._typestore.deserialize_cdr(data, IMU_TYPE)


def sensor_connections(reader, namespace):
    """Return {source: connection} of the bag's sensor topics in namespace."""
    found = {}
    for source, name in TOPICS.items():
        topic = f'{namespace.rstrip("/")}/{name}'
        matches = [c for c in reader.connections if c.topic == topic]
        if not matches:
            raise BagInputError(f'no {topic} in the bag (it has '
                                f'{", ".join(sorted({c.topic for c in reader.connections}))})')
        if matches[0].msgtype != IMU_TYPE:
            raise BagInputError(f'{topic} is {matches[0].msgtype}, not {IMU_TYPE}')
        found[source] = matches[0]
    return found


def read_efforts(reader, namespace, actuation):
    """
    Return (stamps ns, efforts) of the bag's commands on namespace/effort of actuation.

    None when the estimator ignores efforts (actuation 'none') or the bag has none.
    """
    connections = [c for c in reader.connections
                   if c.topic == f'{namespace}/effort' and c.msgtype == EFFORT_TYPE]
    if actuation == NO_ACTUATION or not connections:
        return None
    typestore = make_typestore()
    register_type(typestore, EFFORT_TYPE)
    commands = {}
    mode = mode_code(actuation)
    for _, _, data in reader.messages(connections=connections):
        message = typestore.deserialize_cdr(data, EFFORT_TYPE)
        if message.mode == mode and math.isfinite(message.effort):
            stamp = message.header.stamp
            commands[stamp.sec * NANOSECONDS + stamp.nanosec] = message.effort
    stamps = sorted(commands)
    return np.array(stamps, dtype=np.int64), np.array([commands[s] for s in stamps])


def reprocess(bag, output, values, namespace='/vdi', csv_path=None, progress=None):
    """
    Run the estimator over bag, write the output bag and CSV; return the summary dict.

    progress: tqdm's disable (None: a bar on a terminal only). Raise BagInputError for a bag
    that cannot be read or lacks the sensor topics, before anything is written.
    """
    namespace = '/' + namespace.strip('/')
    frame_id = values['body_frame_id']
    rows, truth_theta = [], {}
    try:
        reader = Reader(bag)
        reader.open()
    except (ReaderError, OSError) as error:
        raise BagInputError(f'cannot read the bag {bag}: {error}') from None
    try:
        inputs = sensor_connections(reader, namespace)
        sources = {connection.id: source for source, connection in inputs.items()}
        truth = [c for c in reader.connections
                 if c.topic == f'{namespace}/truth' and c.msgtype == TRUTH_TYPE][:1]
        inclination_topic = f'{namespace}/inclination'
        with BagWriter(output) as writer, tqdm(
                total=sum(c.msgcount for c in [*inputs.values(), *truth]), desc='reprocess',
                unit='msg', disable=progress, leave=False) as bar:
            writer.add_topic(inclination_topic, INCLINATION_TYPE)
            for connection in truth:
                writer.add_topic(connection.topic, TRUTH_TYPE)

            def write(timestamp, row):
                writer.write(inclination_topic, timestamp, serialize_inclination(
                    *divmod(row.stamp, NANOSECONDS), frame_id, row.status, row.message,
                    row.values))
                rows.append(row)

            processor = Reprocessor(values, write,
                                    read_efforts(reader, namespace, values['actuation']))
            # The speed is that of the loop: reading the bag's index and the type store are
            # a fixed cost of about a second.
            started, cpu_started = time.perf_counter(), time.process_time()
            for connection, timestamp, data in reader.messages(
                    connections=[*inputs.values(), *truth]):
                bar.update()
                source = sources.get(connection.id)
                if source is not None:
                    processor.push(source, data, timestamp)
                    continue
                writer.write(connection.topic, timestamp, data)
                message = writer.typestore.deserialize_cdr(data, TRUTH_TYPE)
                stamp = message.header.stamp
                truth_theta[stamp.sec * NANOSECONDS + stamp.nanosec] = message.theta
            processor.flush()
            elapsed = time.perf_counter() - started, time.process_time() - cpu_started
    finally:
        reader.close()
    csv_path = Path(output) / 'inclination.csv' if csv_path is None else Path(csv_path)
    write_csv(csv_path, rows, truth_theta if truth else None)
    return summary(processor, rows, truth_theta if truth else None, elapsed, csv_path)


def write_csv(path, rows, truth_theta):
    """Write one row per inclination (see the module docstring)."""
    origin = rows[0].stamp if rows else 0
    with open(path, 'w', newline='') as stream:
        table = csv.writer(stream)
        table.writerow(['stamp', 't', 'status', 'status_message', *VALUE_FIELDS]
                       + (['truth_theta'] if truth_theta is not None else []))
        for row in rows:
            cells = [row.stamp, f'{(row.stamp - origin) * 1e-9:.9f}', row.status, row.message,
                     *map(repr, row.values)]
            if truth_theta is not None:
                theta = truth_theta.get(row.stamp)
                cells.append('' if theta is None else repr(theta))
            table.writerow(cells)


def summary(processor, rows, truth_theta, elapsed, csv_path):
    """Return the figures of a reprocessing run."""
    statuses = [row.status for row in rows]
    result = {
        'sets': len(rows), 'elapsed': elapsed[0], 'cpu': elapsed[1],
        'span': (rows[-1].stamp - rows[0].stamp) * 1e-9 if len(rows) > 1 else 0.0,
        'status': {name: statuses.count(code) for code, name in STATUS_NAMES.items()},
        'dropped': {source: {reason: n for reason, n in reasons.items() if n}
                    for source, reasons in processor.synchronizer.drops.items()},
        'rejected': {source: {reason: n for reason, n in reasons.items() if n}
                     for source, reasons in processor.rejected.items()},
        'flagged': processor.flagged, 'restarts': processor.restart.restarts,
        'mounting_failed': {check: n for check, n in processor.mounting_failed.items() if n},
        'csv': str(csv_path)}
    if truth_theta is not None:
        theta = VALUE_FIELDS.index('theta')
        errors = np.array([row.values[theta] - truth_theta[row.stamp] for row in rows
                           if row.stamp in truth_theta and row.status != STATUS_INVALID])
        result['theta_rms_error'] = float(np.sqrt(np.mean(errors ** 2))) if len(errors) else \
            float('nan')
        result['compared'] = len(errors)
    return result


def summary_lines(result):
    """Return the summary as lines of text."""
    def speed(seconds):
        return result['span'] / seconds if seconds > 0 else float('inf')
    lines = [f"reprocess: {result['sets']} inclinations over {result['span']:.2f} s of samples "
             f"in {result['elapsed']:.3f} s ({speed(result['elapsed']):.0f}x real time; CPU "
             f"{result['cpu']:.3f} s, {speed(result['cpu']):.0f}x); "
             + ', '.join(f'{name} {count}' for name, count in result['status'].items())]
    for kind in ('dropped', 'rejected', 'flagged'):
        counts = [f'{source} {reason} {n}' for source, reasons in result[kind].items()
                  for reason, n in reasons.items() if n]
        if counts:
            lines.append(f'  {kind}: ' + ', '.join(counts))
    if result['mounting_failed']:
        lines.append('  mounting failed (sets): ' + ', '.join(
            f'{check} {n}' for check, n in result['mounting_failed'].items()))
    if result['restarts']:
        lines.append(f"  restarts (time jumped back): {result['restarts']}")
    if 'theta_rms_error' in result:
        lines.append(f"  theta - truth: RMS {np.degrees(result['theta_rms_error']):.4f} deg over "
                     f"{result['compared']} sets that are not INVALID")
    lines.append(f"  CSV: {result['csv']}")
    return lines


def parameter_override(text):
    """Return (name, value) of 'NAME:=VALUE', the value read as YAML."""
    name, separator, value = text.partition(':=')
    if not name or not separator:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME:=VALUE")
    return name, yaml.safe_load(value)


def parse_arguments(argv):
    """Return the options of the command line."""
    parser = argparse.ArgumentParser(
        prog='reprocess', description="Run the estimator's pure modules over a bag's sensor "
        'topics as the node would, and write the new inclination to a bag and a CSV.')
    parser.add_argument('bag', type=Path, metavar='BAG', help='input bag directory')
    parser.add_argument('-o', '--output', type=Path, required=True, metavar='OUT',
                        help='output bag directory (must not exist)')
    parser.add_argument('--mode', choices=ESTIMATOR_SCHEMA.by_name['mode'].choices,
                        help='estimator mode (default: from the parameters, '
                        f"{ESTIMATOR_SCHEMA.by_name['mode'].default})")
    parser.add_argument('-p', '--parameter', dest='overrides', action='append', default=[],
                        type=parameter_override, metavar='NAME:=VALUE',
                        help='estimator parameter, after the files (repeatable)')
    parser.add_argument('--params-file', dest='params_files', action='append', default=[],
                        type=Path, metavar='FILE',
                        help='ROS 2 parameter file, applied as to the node (repeatable, in order)')
    parser.add_argument('--namespace', default='/vdi', metavar='NS',
                        help='namespace of the sensor topics and of the node (default /vdi)')
    parser.add_argument('--csv', type=Path, metavar='FILE',
                        help='CSV summary (default: OUT/inclination.csv)')
    options = parser.parse_args(argv)
    if options.output.exists():
        parser.error(f'{options.output} exists already: give a new bag directory')
    return options


def resolve_parameters(options):
    """Return the estimator's resolved values (ParameterError where the node would refuse)."""
    overrides = dict(options.overrides)
    if options.mode is not None:
        overrides['mode'] = options.mode
    node = f"/{options.namespace.strip('/')}/vdi_estimator".replace('//', '/')
    return ESTIMATOR_SCHEMA.resolve(node_parameters(options.params_files, node, overrides))


def main(argv=None):
    """Reprocess a bag; return the exit code (2 for bad parameters or an unusable bag)."""
    options = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        values = resolve_parameters(options)
    except (ParameterError, OSError, yaml.YAMLError) as error:
        print(f'reprocess: {error}', file=sys.stderr)
        return 2
    try:
        result = reprocess(options.bag, options.output, values, options.namespace, options.csv)
    except BagInputError as error:
        print(f'reprocess: {error}', file=sys.stderr)
        return 2
    print(f"reprocess: {options.bag} -> {options.output}, mode {values['mode']}")
    print('\n'.join(summary_lines(result)))
    return 0
