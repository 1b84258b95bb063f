"""PDE potential fields on a workspace grid: harmonic (eq. 36), diffusion (eq. 38), wave (eq. 3).

All three share :class:`~pursuit_env.fields.base.PotentialField`: ``reset(targets, start=...)``,
``step(dt, targets)``, ``potential``, ``u``, ``value``, ``gradient``, ``time_derivative``
and ``reachable``.
"""

from .base import PotentialField
from .diffusion import DiffusionField
from .harmonic import HarmonicField, operator_cache_info
from .reference import harmonic_direct
from .wave import WaveField

__all__ = [
    "DiffusionField",
    "HarmonicField",
    "PotentialField",
    "WaveField",
    "harmonic_direct",
    "operator_cache_info",
]
