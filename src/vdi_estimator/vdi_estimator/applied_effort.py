"""
The effort a controller commanded, as the estimator needs it: the one held before each sample.

The fused estimator models the effort's steps (`FusedEstimator(actuation=...)`), so at the set
stamped t_k it takes the effort held over the interval that ends at t_k: the newest command
stamped before t_k (a controller stamps its command with the sample it answers, and the plant
holds it until the next one), and zero before the first command, as a plant idles (vdi_sim holds
zero until then, and so does the pure harness). `EffortHistory` keeps the recent commands of one
actuation and answers that question; `answered` tells whether the command answering a given
sample has come, which is what a node waits for to give a lockstep loop's estimator the same
efforts as the pure harness, whatever the order in which the effort and the next sample arrive.
With no command yet and no controller to send one, the effort is unknown rather than zero: the
node then passes none, and the fused estimator treats the steps it cannot be told of as noise.
"""

from collections import deque
import math

from vdi_common.actuation import mode_code

REJECT_MODE, REJECT_NON_FINITE = 'mode', 'non_finite'
HISTORY = 16   # commands kept: efforts arrive in order, a few samples' worth is plenty


class EffortHistory:
    """The recent effort commands of one actuation ('torque' or 'acceleration'), by stamp."""

    def __init__(self, actuation):
        """Keep commands of this actuation; ValueError for an unknown one."""
        self.actuation = actuation
        self.mode = mode_code(actuation)
        self.reset()

    def reset(self):
        """Forget every command (a restart of the sample stream)."""
        self._commands = deque(maxlen=HISTORY)   # (stamp ns, effort), stamps increasing

    def offer(self, mode, effort, stamp_ns):
        """Take a command; return '' if taken, else the REJECT_* reason."""
        if mode != self.mode:
            return REJECT_MODE
        if not math.isfinite(effort):
            return REJECT_NON_FINITE
        # A command stamped no later than the newest replaces the commands from its stamp on
        # (a controller that answered the same sample twice, or restarted).
        while self._commands and self._commands[-1][0] >= stamp_ns:
            self._commands.pop()
        self._commands.append((stamp_ns, float(effort)))
        return ''

    def held_before(self, stamp_ns):
        """Return the effort of the newest command stamped before stamp_ns, 0 if none."""
        for stamp, effort in reversed(self._commands):
            if stamp < stamp_ns:
                return effort
        return 0.0

    @property
    def commanded(self):
        """Return True once a command has been taken (since the last reset)."""
        return bool(self._commands)

    def answered(self, stamp_ns):
        """Return True once a command stamped at or after stamp_ns has been taken."""
        return bool(self._commands) and self._commands[-1][0] >= stamp_ns
