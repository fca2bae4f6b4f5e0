"""Bags: MCAP, metadata version 9, custom types with ROS' own hashes, readable by rosbags."""

import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, WriterError
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu
from vdi_analysis.bag import (BagWriter, full_type_name, make_typestore, read_messages,
                              register_type, UnknownTypeError)
from vdi_msgs.msg import Inclination
import yaml


def sample(index):
    """Return the index-th Inclination: distinct, recognisable fields."""
    message = Inclination(status=Inclination.STATUS_DEGRADED, status_message='gyro stale',
                          theta=index / 1000.0, g_tilde=9.81)
    message.header.stamp.sec = index
    message.header.stamp.nanosec = 500
    message.header.frame_id = 'vdi_body'
    return message


def installed_hash(msgtype):
    """Return the RIHS01 hash rosidl generated for msgtype (its .json in the ament index)."""
    package, kind, name = msgtype.split('/')
    path = Path(get_package_share_directory(package), kind, f'{name}.json')
    hashes = json.loads(path.read_text())['type_hashes']
    return next(h['hash_string'] for h in hashes if h['type_name'] == msgtype)


def write_bag(path, count):
    with BagWriter(path) as bag:
        bag.add_topic('/vdi/inclination', 'vdi_msgs/msg/Inclination')
        bag.add_topic('/vdi/imu/front', 'sensor_msgs/Imu')
        for index in range(count):
            bag.write('/vdi/inclination', 1000 + index, serialize_message(sample(index)))
            imu = Imu()
            imu.linear_acceleration.z = float(index)
            bag.write('/vdi/imu/front', 1000 + index, serialize_message(imu))
        assert bag.counts == {'/vdi/inclination': count, '/vdi/imu/front': count}


def test_bag_read_back_with_rosbags(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, 25)
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9
    assert metadata['storage_identifier'] == 'mcap'
    assert all(name.endswith('.mcap') for name in metadata['relative_file_paths'])
    topics = {t['topic_metadata']['name']: t for t in metadata['topics_with_message_count']}
    assert topics['/vdi/inclination']['message_count'] == 25
    for topic, msgtype in (('/vdi/inclination', 'vdi_msgs/msg/Inclination'),
                           ('/vdi/imu/front', 'sensor_msgs/msg/Imu')):
        assert topics[topic]['topic_metadata']['type'] == msgtype
        # The hash `ros2 bag` compares with the type it plays into.
        assert topics[topic]['topic_metadata']['type_description_hash'] == installed_hash(msgtype)
    # rosbags' reader with its own Jazzy store: the custom type comes from the bag's definition.
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert {c.topic: (c.msgtype, c.msgcount) for c in reader.connections} == {
            '/vdi/inclination': ('vdi_msgs/msg/Inclination', 25),
            '/vdi/imu/front': ('sensor_msgs/msg/Imu', 25)}
        inclination = next(c for c in reader.connections if c.topic == '/vdi/inclination')
        assert 'uint8 STATUS_DEGRADED=1' in inclination.msgdef.data
        assert 'MSG: std_msgs/Header' in inclination.msgdef.data
        imu_stamps = [t for c, t, _ in reader.messages() if c.topic == '/vdi/imu/front']
        assert imu_stamps == list(range(1000, 1025))
        raw = next(d for c, _, d in reader.messages() if c.msgtype == 'sensor_msgs/msg/Imu')
        assert typestore.deserialize_cdr(raw, 'sensor_msgs/msg/Imu').linear_acceleration.z == 0.0


def test_read_messages_deserializes_custom_types(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, 5)
    rows = list(read_messages(path, ['/vdi/inclination']))
    assert [(topic, msgtype, stamp) for topic, msgtype, stamp, _ in rows] == \
        [('/vdi/inclination', 'vdi_msgs/msg/Inclination', 1000 + i) for i in range(5)]
    message = rows[3][3]
    assert message.theta == 0.003 and message.status_message == 'gyro stale'
    assert message.header.stamp.sec == 3 and message.header.frame_id == 'vdi_body'
    assert len(list(read_messages(path))) == 10


def test_register_type_follows_dependencies():
    definitions = {
        'a_msgs/msg/Outer': 'a_msgs/Inner[] inner\nstd_msgs/Header header\nb_msgs/Leaf[2] leaf',
        'a_msgs/msg/Inner': 'b_msgs/Leaf leaf\nfloat64 x',
        'b_msgs/msg/Leaf': 'int32 y',
    }
    typestore = make_typestore()
    register_type(typestore, 'a_msgs/Outer', definitions.__getitem__)
    assert set(definitions) <= set(typestore.types)
    assert typestore.hash_rihs01('a_msgs/msg/Outer').startswith('RIHS01_')


def test_unknown_types_are_reported():
    with pytest.raises(UnknownTypeError, match="package 'nope_msgs' is not installed"):
        register_type(make_typestore(), 'nope_msgs/msg/X')
    with pytest.raises(UnknownTypeError, match='no .*Nope.msg'):
        register_type(make_typestore(), 'vdi_msgs/msg/Nope')
    with pytest.raises(UnknownTypeError, match='not a message type name'):
        full_type_name('Inclination')
    assert full_type_name('vdi_msgs/Inclination') == 'vdi_msgs/msg/Inclination'


def test_writer_refuses_an_existing_bag(tmp_path):
    with pytest.raises(WriterError, match='exists already'):
        BagWriter(tmp_path)
