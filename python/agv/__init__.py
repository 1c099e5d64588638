"""Edge-assisted line-following AGV, the robot side: map, sim, hardware, mission, dashboard.

Its parts, bottom up; each imports only parts below it (tests/python/test_layers.py holds the
table): the C++ core `agv._core` and its typed fronts `control` and `vision`; the cell's `map`;
the simulated cell `sim`; the typed configuration `config` and the `edge_client`; `hardware`
(the interface, the `sim` and `jetank` backends) and `runtime`; the delivery `mission`; the
remote `camera` server, the end-of-run `report` and the operator's `dashboard`; on top `wiring`,
which assembles a run, and the command line `__main__`. This module loads only the C++ core
(the version), so `arm` can use the core without running any of agv's Python. A camera-server
install built without the core (`-C wheel.cmake=false`) takes the version from the metadata.
"""

try:
    from agv._core import __version__
except ModuleNotFoundError as missing:
    if missing.name != "agv._core":
        raise
    from importlib.metadata import version

    __version__ = version("agv-edge")

__all__ = ["__version__"]
