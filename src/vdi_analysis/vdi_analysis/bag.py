"""
Rosbag2 bags in MCAP (metadata version 9, what Jazzy's `ros2 bag` reads) with rosbags (no rclpy).

Writing takes CDR bytes as they arrive from a raw subscription: nothing is deserialized. Types
outside the Jazzy type store (vdi_msgs) are registered from their .msg files in the ament index,
dependencies included, so the bag stores the full definition and the RIHS01 hash `ros2 bag`
checks. Reading registers unknown types from the definitions stored in the bag itself, so a bag
can be read where its packages are not installed.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from rosbags.interfaces import Nodetype
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

STORAGE = 'mcap'
METADATA_VERSION = 9


class UnknownTypeError(LookupError):
    """A message type whose definition is neither in the type store nor installed."""


def full_type_name(name):
    """Return 'pkg/msg/Name' for 'pkg/msg/Name' or 'pkg/Name'."""
    parts = name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3 and all(parts):
        return name
    raise UnknownTypeError(f"'{name}' is not a message type name (pkg/msg/Name)")


def make_typestore():
    """Return the type store of ROS 2 Jazzy (standard messages); add others with register_type."""
    return get_typestore(Stores.ROS2_JAZZY)


def installed_definition(msgtype):
    """Return the .msg text of msgtype from its package's share directory."""
    package, kind, name = full_type_name(msgtype).split('/')
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise UnknownTypeError(f"type '{msgtype}': package '{package}' is not installed") from None
    path = share / kind / f'{name}.msg'
    if not path.is_file():
        raise UnknownTypeError(f"type '{msgtype}': no {path}")
    return path.read_text()


def register_type(typestore, msgtype, definition=installed_definition):
    """Make msgtype and the types it uses known to typestore; definition(type) gives .msg text."""
    pending = [full_type_name(msgtype)]
    while pending:
        name = pending.pop()
        if name in typestore.types:
            continue
        types = get_types_from_msg(definition(name), name)
        typestore.register(types)
        pending.extend(_nested_types(types[name][1]))


def _nested_types(fields):
    for _, descriptor in fields:
        # Sequences and arrays nest their element descriptor: (kind, (element, size)).
        while descriptor[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            descriptor = descriptor[1][0]
        if descriptor[0] == Nodetype.NAME:
            yield descriptor[1]


class BagWriter:
    """A new MCAP bag at path; add_topic, then write raw CDR messages; close (or use `with`)."""

    def __init__(self, path, typestore=None):
        """Create the bag directory (it must not exist yet)."""
        self.path = Path(path)
        self.typestore = make_typestore() if typestore is None else typestore
        self.counts = {}
        self.types = {}
        self._connections = {}
        self._writer = Writer(self.path, version=METADATA_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        self._writer.open()

    def add_topic(self, topic, msgtype, offered_qos=()):
        """Add a topic of msgtype; offered_qos: rosbags Qos of its publishers (for playback)."""
        msgtype = full_type_name(msgtype)
        register_type(self.typestore, msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0
        self.types[topic] = msgtype

    def write(self, topic, timestamp, data):
        """Append the CDR bytes data of one message on topic, received at timestamp (ns)."""
        self._writer.write(self._connections[topic], timestamp, data)
        self.counts[topic] += 1

    def close(self):
        """Write the index and metadata.yaml; the bag is readable from then on."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        """Return the writer."""
        return self

    def __exit__(self, *exc_info):
        """Close the bag."""
        self.close()


def bag_topics(path):
    """Return {topic: (type, message count)} of the bag at path."""
    with Reader(path) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}


def read_messages(path, topics=None):
    """Yield (topic, type, timestamp ns, message) of the bag in time order, deserialized."""
    typestore = make_typestore()
    with Reader(path) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection in connections:
            if connection.msgtype not in typestore.types:
                types = get_types_from_msg(connection.msgdef.data, connection.msgtype)
                typestore.register({name: definition for name, definition in types.items()
                                    if name not in typestore.types})
        for connection, timestamp, data in reader.messages(connections=connections):
            yield (connection.topic, connection.msgtype, timestamp,
                   typestore.deserialize_cdr(data, connection.msgtype))
