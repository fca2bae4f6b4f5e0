"""Bring-up from YAML, bag recording, topic echo, figures and the demo of vdi."""
