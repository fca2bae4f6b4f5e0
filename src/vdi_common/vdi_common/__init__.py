"""What every vdi node shares: validated parameter tables, /diagnostics, a clean main loop."""
