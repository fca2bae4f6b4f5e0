"""
Declared, validated ROS parameters from one table per node.

Each node lists its parameters as `Parameter` rows. `ParameterTable.declare` declares them with
descriptions and ranges (so `ros2 param describe` shows them), rejects bad start-up values with
a message naming the parameter, and keeps rejecting bad values at run time through a
parameter callback: a rejected set changes nothing and tells the caller why.
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException


class ParameterError(ValueError):
    """A parameter value that the node cannot run with."""


@dataclass(frozen=True)
class Parameter:
    """One parameter: name, default (its type is the parameter's), description and limits."""

    name: str
    default: Any
    description: str
    low: Optional[float] = None          # inclusive range, for numbers and each list element
    high: Optional[float] = None
    choices: Optional[Sequence[str]] = None
    length: Optional[int] = None         # required list length
    read_only: bool = False              # fixed at start-up (e.g. the sample rate)
    # Start-up default computed from the values of the rows declared before this one (e.g. a
    # gain that follows the selected mode); `default` is what it gives with those at theirs.
    default_from: Optional[Callable[[dict], Any]] = None

    def descriptor(self):
        constraints = []
        if self.choices:
            constraints.append('one of: ' + ', '.join(self.choices))
        if self.length is not None:
            constraints.append(f'{self.length} elements')
        descriptor = ParameterDescriptor(
            name=self.name, description=self.description, read_only=self.read_only,
            additional_constraints='; '.join(constraints))
        # ROS ranges are for scalars only; list elements are checked by validate().
        if self.low is None or isinstance(self.default, (bool, list, tuple)):
            return descriptor
        if isinstance(self.default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(self.low), to_value=float(self.high))]
        return descriptor

    def validate(self, value):
        """Return None if value is acceptable, else the reason, naming the parameter."""
        if self.choices and value not in self.choices:
            return f"parameter '{self.name}': '{value}' is not one of {', '.join(self.choices)}"
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if self.length is not None and len(values) != self.length:
            return (f"parameter '{self.name}': needs {self.length} elements, "
                    f'got {len(values)}')
        for element in values:
            if isinstance(element, float) and math.isnan(element):
                return f"parameter '{self.name}': NaN is not allowed"
            if self.low is not None and isinstance(element, (int, float)) and \
                    not isinstance(element, bool) and not self.low <= element <= self.high:
                return (f"parameter '{self.name}': {element} is outside "
                        f'[{self.low}, {self.high}]')
        return None


# What several nodes must agree on ('/**' in config/vdi.yaml): defined once, so that names,
# defaults and ranges cannot drift apart between the sim and the estimator.
SHARED_PARAMETERS = (
    Parameter('sensor_distance', 2.0, 'l, m: base O to the sensor point P along the body',
              low=1e-3, high=100.0),
    Parameter('sensor_baseline', 0.25, 'd, m: front to rear accelerometer across the body',
              low=1e-3, high=100.0),
    Parameter('gravity', 9.81, 'g, m/s^2', low=0.1, high=100.0),
)


class ParameterTable:
    """The parameters of one node, declared and kept valid."""

    def __init__(self, parameters: Sequence[Parameter],
                 check: Optional[Callable[[dict], Optional[str]]] = None):
        """Take the rows and an optional check of the whole set (returns a reason or None)."""
        self._rows = {row.name: row for row in parameters}
        self._check = check
        self.values = {}

    def declare(self, node):
        """Declare every parameter on node; raise ParameterError on a bad start-up value."""
        for row in self._rows.values():
            default = row.default_from(self.values) if row.default_from else row.default
            try:
                value = node.declare_parameter(row.name, default, row.descriptor()).value
            except ParameterException as error:
                raise ParameterError(f"parameter '{row.name}': {error}") from error
            reason = row.validate(value)
            if reason:
                raise ParameterError(reason)
            self.values[row.name] = _plain(value)
        reason = self._check(self.values) if self._check else None
        if reason:
            raise ParameterError(reason)
        node.add_on_set_parameters_callback(self._on_set)
        return self.values

    def _on_set(self, parameters):
        proposed = dict(self.values)
        for parameter in parameters:
            row = self._rows.get(parameter.name)
            if row is None:
                continue
            reason = row.validate(parameter.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[parameter.name] = _plain(parameter.value)
        reason = self._check(proposed) if self._check else None
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.values = proposed
        return SetParametersResult(successful=True)


def _plain(value):
    # rclpy returns array.array for numeric lists.
    return [float(v) for v in value] if hasattr(value, 'typecode') else value
