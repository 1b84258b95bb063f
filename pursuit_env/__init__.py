"""pursuit-env: pursuit-evasion in cluttered 2-D workspaces with PDE potential planners.

The workspace, maps and fields stand alone (:mod:`pursuit_env.workspace`,
:mod:`pursuit_env.maps`, :mod:`pursuit_env.fields`); :mod:`pursuit_env.sim` is the
simulator, :mod:`pursuit_env.pursuit_evasion_v0` the PettingZoo env over it and
:mod:`pursuit_env.batch` ``B`` copies of it stepped together. Importing the package
registers ``pursuit_env/PursuitEvasion-v0`` with PettingZoo (both forms) and the
single-agent Gymnasium ids (:mod:`pursuit_env.registration`), by string entry points:
the env modules load when an env is made.

Dependencies point one way: the package :mod:`agents` (the paper's planners, and the envs
that embed them as opponents, :mod:`agents.envs`) builds on this one, and nothing here
imports it.
"""

from ._jit import install as _announce_compiles
from ._version import __version__
from .registration import PETTINGZOO_ID as PETTINGZOO_ID
from .registration import register as _register
from .workspace import Circle, Polygon, Rectangle, Workspace

__all__ = ["Circle", "Polygon", "Rectangle", "Workspace", "__version__"]

_register()
_announce_compiles()  # one line on stderr when the kernels compile (pursuit_env._jit)
