"""pursuit-env: pursuit-evasion in cluttered 2-D workspaces with PDE potential planners.

The workspace, maps and fields stand alone (:mod:`pursuit_env.workspace`,
:mod:`pursuit_env.maps`, :mod:`pursuit_env.fields`); :mod:`pursuit_env.pursuit_evasion_v0`
is the PettingZoo env. Importing the package registers ``pursuit_env/PursuitEvasion-v0``
with PettingZoo (both forms) and the single-agent Gymnasium ids of
:mod:`pursuit_env.single_agent`, skipping ids already registered.
"""

from ._version import __version__
from .workspace import Circle, Polygon, Rectangle, Workspace

__all__ = ["Circle", "Polygon", "Rectangle", "Workspace", "__version__"]

PETTINGZOO_ID = "pursuit_env/PursuitEvasion-v0"


def _register() -> None:
    try:
        import pettingzoo
    except ImportError:  # pragma: no cover - pettingzoo is a core dependency
        return
    registries = {"parallel": pettingzoo.parallel_registry, "aec": pettingzoo.aec_registry}
    entry = {
        "parallel": "pursuit_env.pursuit_evasion_v0:parallel_env",
        "aec": "pursuit_env.pursuit_evasion_v0:env",
    }
    for kind, registry in registries.items():
        if PETTINGZOO_ID not in registry:
            pettingzoo.register(kind, PETTINGZOO_ID, entry_point=entry[kind])
    from .single_agent import register_gym_ids

    register_gym_ids()


_register()
