"""
The two actuation modes, by name and by their vdi_msgs code (no rclpy).

The index of a name in ACTUATIONS is its EffortCommand.MODE_* value (tested against vdi_msgs):
every package converts between the two here, never by its own tuple order.
"""

ACTUATIONS = ('torque', 'acceleration')
MODE_TORQUE = 0         # EffortCommand.MODE_TORQUE: torque at the base on the body, N m
MODE_ACCELERATION = 1   # EffortCommand.MODE_ACCELERATION: horizontal force on the base, N
EFFORT_UNITS = {MODE_TORQUE: 'N m', MODE_ACCELERATION: 'N'}


def mode_code(actuation):
    """Return the EffortCommand mode code of an actuation name; ValueError if none."""
    try:
        return ACTUATIONS.index(actuation)
    except ValueError:
        raise ValueError(f'actuation must be one of {ACTUATIONS}, got {actuation!r}') from None


def actuation_name(code):
    """Return the actuation name of an EffortCommand mode code; ValueError if none."""
    if code not in (MODE_TORQUE, MODE_ACCELERATION):
        raise ValueError(f'mode code must be {MODE_TORQUE} or {MODE_ACCELERATION}, got {code!r}')
    return ACTUATIONS[code]
