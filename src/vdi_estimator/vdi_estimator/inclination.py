"""Estimate <-> vdi_msgs/Inclination, field by field (no rclpy): the one conversion of both."""

from vdi_common.messages import FieldMap
from vdi_estimator.estimate import Estimate

# Every Estimate field has the Inclination field of the same name, but for the status text.
INCLINATION_FIELDS = FieldMap(Estimate, renames={'message': 'status_message'})
