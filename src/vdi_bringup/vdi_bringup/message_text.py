"""
Text of ROS messages for `echo`: YAML like `ros2 topic echo`, CSV rows, dotted field paths.

Generic over every generated Python message class, from its own introspection
(`get_fields_and_field_types()`, in field order): the small part of rosidl_runtime_py that `echo`
needs, which is not available as a wheel. No rclpy import.

Paths name a field from the message down: ``header.stamp.sec``, ``theta``; elements of arrays and
sequences by index, ``theta_hat[1]`` or ``theta_hat.1``. CSV columns are the paths of the scalar
leaves, arrays expanded element by element (``linear_acceleration_covariance[0]`` ...).
"""

import importlib
import math
import re
import sys

import yaml

_INDEX = re.compile(r'\[(\d+)\]')
# 'sequence<double>', 'sequence<pkg/Name, 5>', 'double[9]', 'string<=10'.
_SEQUENCE = re.compile(r'^sequence<([^,>]+)(?:, *\d+)?>$')
_ARRAY = re.compile(r'^(.+)\[\d+\]$')


def message_class(type_name):
    """Return the Python class of 'pkg/msg/Name' (or 'pkg/Name'); raise ValueError if unknown."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts.insert(1, 'msg')
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"'{type_name}' is not a message type name (pkg/msg/Name)")
    package, kind, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
    except ImportError:
        raise ValueError(f"type '{type_name}': no Python module {package}.{kind} (is the "
                         'package built and install/setup.bash sourced?)') from None
    cls = getattr(module, name, None)
    if cls is None or not hasattr(cls, 'get_fields_and_field_types'):
        raise ValueError(f"type '{type_name}': {package}.{kind} has no message {name}")
    return cls


def is_message(value):
    """Return True for an instance of a generated message class."""
    return hasattr(value, 'get_fields_and_field_types') and hasattr(value, '__slots__')


def to_plain(value):
    """Return value as nested dicts (in field order), lists and Python scalars."""
    if is_message(value):
        return {name: to_plain(getattr(value, name))
                for name in value.get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        # byte fields are bytes of length 1 in rclpy; show them as numbers.
        return value[0] if len(value) == 1 else list(value)
    if hasattr(value, 'tolist'):
        # numpy arrays (fixed-size numeric fields) and array.array (numeric sequences).
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [to_plain(item) for item in value]
    return value


def to_yaml(value):
    """Return the YAML text of a message or field value (a block, ending with a newline)."""
    plain = to_plain(value)
    if not isinstance(plain, (dict, list)):
        return scalar_text(plain) + '\n'
    return yaml.safe_dump(plain, sort_keys=False, default_flow_style=False,
                          allow_unicode=True, width=sys.maxsize)


def scalar_text(value):
    """Return one scalar as YAML writes it (0.1, .nan, true, 'quoted' where needed)."""
    text = yaml.safe_dump(value, allow_unicode=True, width=sys.maxsize)
    return text.removesuffix('\n...\n').strip()


def split_path(path):
    """Return the parts of a field path: 'a.b[2].c' -> ['a', 'b', 2, 'c']."""
    parts = []
    for part in _INDEX.sub(r'.\1', path).split('.'):
        if not part:
            raise ValueError(f"field path '{path}' has an empty part")
        parts.append(int(part) if part.isdigit() else part)
    return parts


def get_field(message, path):
    """Return the value at a field path of message; raise ValueError naming what is missing."""
    value = message
    parts = split_path(path)
    for depth, part in enumerate(parts):
        where = '.'.join(str(p) for p in parts[:depth]) or 'the message'
        if isinstance(part, int):
            if is_message(value) or isinstance(value, (str, bytes)) or \
                    not hasattr(value, '__len__'):
                raise ValueError(f"field path '{path}': {where} is not an array")
            if part >= len(value):
                raise ValueError(f"field path '{path}': {where} has {len(value)} elements")
            value = value[part]
        elif is_message(value) and part in value.get_fields_and_field_types():
            value = getattr(value, part)
        else:
            raise ValueError(f"field path '{path}': {where} has no field '{part}'"
                             + _known_fields(value))
    return value


def check_path(message_type, path):
    """Raise ValueError unless path names a field of message_type (indices are not checked)."""
    current = message_type
    for part in split_path(path):
        if isinstance(part, int):
            if current is None or not _is_sequence_type(current):
                raise ValueError(f"field path '{path}': '{part}' indexes a field that is not an "
                                 'array')
            current = _element_type(current)
            continue
        if not isinstance(current, type):
            current = _nested_class(current)
        if current is None:
            raise ValueError(f"field path '{path}': '{part}' is below a field without fields")
        fields = current.get_fields_and_field_types()
        if part not in fields:
            raise ValueError(f"field path '{path}': {current.__name__} has no field '{part}'"
                             + _known_fields(current))
        current = fields[part]


def _known_fields(value):
    if not hasattr(value, 'get_fields_and_field_types'):
        return ''
    return ' (fields: ' + ', '.join(value.get_fields_and_field_types()) + ')'


def _is_sequence_type(type_text):
    return isinstance(type_text, str) and bool(
        _SEQUENCE.match(type_text) or _ARRAY.match(type_text))


def _element_type(type_text):
    match = _SEQUENCE.match(type_text) or _ARRAY.match(type_text)
    return match.group(1).strip()


def _nested_class(type_text):
    if _is_sequence_type(type_text) or '/' not in type_text:
        return None
    return message_class(type_text)


def flatten(value, prefix=''):
    """Return [(path, scalar)] of every leaf of a message or field value, in field order."""
    plain = to_plain(value)
    rows = []
    _flatten(plain, prefix, rows)
    return rows


def _flatten(plain, prefix, rows):
    if isinstance(plain, dict):
        for name, item in plain.items():
            _flatten(item, f'{prefix}.{name}' if prefix else name, rows)
    elif isinstance(plain, list):
        for index, item in enumerate(plain):
            _flatten(item, f'{prefix}[{index}]', rows)
    else:
        rows.append((prefix, plain))


def csv_cell(value):
    """Return one CSV cell: numbers round-trip (repr), booleans true/false, strings quoted."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        if value == '' or any(c in value for c in ',"\n\r') or value != value.strip():
            return '"' + value.replace('"', '""') + '"'
        return value
    return str(value)
