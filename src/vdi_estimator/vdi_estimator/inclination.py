"""
Estimate <-> vdi_msgs/Inclination, TwoAxisEstimate <-> vdi_msgs/TwoAxisInclination (no rclpy).

Field by field: the one conversion of each pair.
"""

from vdi_common.messages import FieldMap
from vdi_estimator.estimate import Estimate
from vdi_estimator.two_axis import TwoAxisEstimate

# Every Estimate field has the Inclination field of the same name, but for the status text.
INCLINATION_FIELDS = FieldMap(Estimate, renames={'message': 'status_message'})
# The same for the two-axis pair, but for dea: a geometry_msgs/Vector3 that the node fills from
# the (x, y, z) tuple (and from_message takes back as dea=(v.x, v.y, v.z)).
TWO_AXIS_INCLINATION_FIELDS = FieldMap(TwoAxisEstimate, renames={'message': 'status_message'},
                                       skip=('dea',))
