"""
Inclination relative to the dynamic equilibrium axis from two accelerometers and a gyro.

Pure modules (numpy only): `estimate` (the Estimate output and shared validity and φ/β pieces),
`closed_form` (the paper's closed form), `fused` (the fused estimate), `sync` (stamp pairing).
The node is `estimator_node`.
"""

ESTIMATOR_MODES = ('closed_form', 'fused')


def make_estimator(mode='closed_form', **kwargs):
    """Return the estimator of the given mode, built with kwargs (see ClosedFormEstimator)."""
    if mode == 'closed_form':
        from vdi_estimator.closed_form import ClosedFormEstimator
        return ClosedFormEstimator(**kwargs)
    if mode == 'fused':
        from vdi_estimator.fused import FusedEstimator
        return FusedEstimator(**kwargs)
    raise ValueError(f'mode must be one of {ESTIMATOR_MODES}, got {mode!r}')
