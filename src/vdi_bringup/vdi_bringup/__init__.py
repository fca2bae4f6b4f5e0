"""Start scripts and tools of the VDI suite: bring-up from YAML, bag recording, topic echo, figures, the demo."""
