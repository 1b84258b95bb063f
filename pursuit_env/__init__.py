"""pursuit-env: pursuit-evasion in cluttered 2-D workspaces with PDE potential planners.

The paper's workspace and fields stand alone (:mod:`pursuit_env.workspace`,
:mod:`pursuit_env.maps`, :mod:`pursuit_env.fields`); nothing here imports PettingZoo.
"""

from ._version import __version__
from .workspace import Circle, Polygon, Rectangle, Workspace

__all__ = ["Circle", "Polygon", "Rectangle", "Workspace", "__version__"]
