"""
ROS 2 parameter files read the way rcl applies them to one node, without ROS.

`node_parameters` gives the values files give a node: later files and more specific keys win,
and within a file a wildcard entry ('/**', '/**/NAME', '/*/NAME') applies before the node's own;
nested mappings become dotted names (`flatten_parameters`). The harness twin of a ROS run and
the offline tools resolve the result against the node's schema.
"""

import fnmatch

import yaml


def flatten_parameters(mapping, prefix=''):
    """Return a ros__parameters mapping with nested mappings as dotted names."""
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(flatten_parameters(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _matches(pattern, node):
    # rcl: '/**' is any namespace depth, '/*' one token; a bare name is in the root namespace.
    pattern = pattern if pattern.startswith('/') else '/' + pattern
    if pattern.startswith('/**/'):
        return pattern == '/**/' + node.rsplit('/', 1)[-1] or fnmatch.fnmatchcase(node, pattern)
    return pattern == '/**' or fnmatch.fnmatchcase(node, pattern)


def node_parameters(files, node, overrides=None):
    """Return the parameters files give the node (fully qualified, e.g. /vdi/vdi_sim)."""
    values = {}
    for path in files:
        with open(path) as stream:
            document = yaml.safe_load(stream) or {}
        # Within a file a wildcard entry applies before the node's own entry.
        for pattern in sorted(document, key=lambda p: '*' not in p):
            if _matches(pattern, node):
                values.update(flatten_parameters(document[pattern].get('ros__parameters', {})))
    values.update(overrides or {})
    return values
