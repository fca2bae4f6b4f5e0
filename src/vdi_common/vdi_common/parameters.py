"""
A node's parameters declared from its `vdi_common.schema.Schema`, and kept valid at run time.

`ParameterTable.declare` declares every row with its description and range (so `ros2 param
describe` shows them), rejects a bad start-up value with a message naming the parameter, and
keeps rejecting bad values at run time through a parameter callback: a rejected set changes
nothing and tells the caller why.
"""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from vdi_common.schema import ParameterError


def descriptor(row):
    """Return the ParameterDescriptor of a schema row."""
    constraints = []
    if row.choices:
        constraints.append('one of: ' + ', '.join(row.choices))
    if row.length is not None:
        constraints.append(f'{row.length} elements')
    result = ParameterDescriptor(
        name=row.name, description=row.description, read_only=row.read_only,
        additional_constraints='; '.join(constraints))
    # ROS ranges are for scalars only; list elements are checked by Parameter.validate().
    if row.low is None or isinstance(row.default, (bool, list, tuple)):
        return result
    if isinstance(row.default, int):
        result.integer_range = [IntegerRange(from_value=int(row.low), to_value=int(row.high),
                                             step=1)]
    else:
        result.floating_point_range = [
            FloatingPointRange(from_value=float(row.low), to_value=float(row.high))]
    return result


class ParameterTable:
    """The parameters of one node, declared from a schema and kept valid."""

    def __init__(self, schema, check=None):
        """
        Take the node's schema; `values` holds the accepted values once declared.

        check: a further check of the whole set that needs ROS (a reason or None), run after
        the schema's own.
        """
        self.schema = schema
        self._check = check
        self.values = {}

    def declare(self, node):
        """Declare every parameter on node; raise ParameterError on a bad start-up value."""
        for row in self.schema.rows:
            try:
                value = node.declare_parameter(
                    row.name, row.start_default(self.values), descriptor(row)).value
            except ParameterException as error:
                raise ParameterError(f"parameter '{row.name}': {error}") from error
            reason = row.validate(value)
            if reason:
                raise ParameterError(reason)
            self.values[row.name] = _plain(value)
        reason = self._reason(self.values)
        if reason:
            raise ParameterError(reason)
        node.add_on_set_parameters_callback(self._on_set)
        return self.values

    def _on_set(self, parameters):
        proposed = dict(self.values)
        for parameter in parameters:
            row = self.schema.by_name.get(parameter.name)
            if row is None:
                continue
            reason = row.validate(parameter.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[parameter.name] = _plain(parameter.value)
        reason = self._reason(proposed)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.values = proposed
        return SetParametersResult(successful=True)

    def _reason(self, values):
        return self.schema.check(values) or (self._check(values) if self._check else None)


def _plain(value):
    # rclpy returns array.array for numeric lists.
    return [float(v) for v in value] if hasattr(value, 'typecode') else value
