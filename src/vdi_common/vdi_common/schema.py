"""
The parameters of a node as data, without ROS: one row per parameter, checked and resolved.

A package lists its node's parameters once, as a `Schema` of `Parameter` rows (name, default,
description, range) with a check of the whole set. The node declares them from it
(`vdi_common.parameters.ParameterTable`); the ROS-free harness and the analysis tools resolve a
parameter file's values against the same schema (`Schema.resolve`), so that both start from the
same defaults and reject the same values.
"""

from dataclasses import dataclass
import math
from typing import Any, Callable, Optional, Sequence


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

    def validate(self, value):
        """Return None if value is acceptable, else the reason, naming the parameter."""
        reason = self._type_reason(value)
        if reason:
            return reason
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

    def _type_reason(self, value):
        """Return why value is not of the parameter's type (ROS types are strict), or None."""
        if isinstance(self.default, list):
            if not (isinstance(value, (list, tuple)) or hasattr(value, 'typecode')):
                return f"parameter '{self.name}': {value!r} is not a list"
            kind = type(self.default[0]) if self.default else None
            wrong = [v for v in value if kind is not None and not _is_a(v, kind)]
            if wrong:
                return (f"parameter '{self.name}': element {wrong[0]!r} is not a "
                        f'{kind.__name__}')
            return None
        if not _is_a(value, type(self.default)):
            return (f"parameter '{self.name}': {value!r} is not a "
                    f'{type(self.default).__name__}')
        return None

    def start_default(self, values):
        """Return the start-up default given the values of the rows before this one."""
        return self.default_from(values) if self.default_from else self.default


def _is_a(value, kind):
    # bool is an int to Python, not to ROS; an integer is not a double to ROS either.
    if kind is bool or isinstance(value, bool):
        return kind is bool and isinstance(value, bool)
    return isinstance(value, kind)


class Schema:
    """The rows of one node's parameters and the check of the whole set."""

    def __init__(self, rows: Sequence[Parameter],
                 check: Optional[Callable[[dict], Optional[str]]] = None):
        """Take the rows (declaration order) and a check of the whole set (a reason or None)."""
        self.rows = tuple(rows)
        self.by_name = {row.name: row for row in self.rows}
        if len(self.by_name) != len(self.rows):
            raise ValueError('a parameter name is listed twice')
        self._check = check

    @property
    def names(self):
        """Return the parameter names in declaration order."""
        return tuple(self.by_name)

    def check(self, values):
        """Return why the complete set values cannot run together, or None."""
        return self._check(values) if self._check else None

    def defaults(self):
        """Return the start-up values of every parameter when none is given."""
        return self.resolve({})

    def resolve(self, given):
        """
        Return every parameter's value: given where it names a row, else the start-up default.

        Names that are no row of this schema are ignored, as a ROS node ignores a parameter file
        entry it does not declare (the '/**' entries serve several nodes). Raise ParameterError
        with the reason when a value or the whole set is not acceptable.
        """
        values = {}
        for row in self.rows:
            value = given[row.name] if row.name in given else row.start_default(values)
            reason = row.validate(value)
            if reason:
                raise ParameterError(reason)
            values[row.name] = list(value) if isinstance(value, tuple) else value
        reason = self.check(values)
        if reason:
            raise ParameterError(reason)
        return values


# What several nodes must agree on ('/**' in config/vdi.yaml): defined once, so that names,
# defaults and ranges cannot drift apart between the sim and the estimator.
SHARED_PARAMETERS = (
    Parameter('sensor_distance', 2.0, 'l, m: base O to the sensor point P along the body',
              low=1e-3, high=100.0),
    Parameter('sensor_baseline', 0.25, 'd, m: front to rear accelerometer across the body',
              low=1e-3, high=100.0),
    Parameter('gravity', 9.81, 'g, m/s^2', low=0.1, high=100.0),
    Parameter('left_offset', 0.25, 'w, m: P to the LEFT accelerometer along y_b (two axes)',
              low=1e-3, high=100.0),
)
