"""pgbox_sim: real-time simulation of planetary automatic transmissions for controller testing over ROS 2."""
from . import _moved

_moved.install()   # the import paths of the release before, for one release (docs/moved.md)

#: The Python API (docs/python.md), imported when first asked for: ``import pgbox_sim`` stays
#: light for the nodes, which import the package too.
_API = {"load_plant": ("api.plant", "load_plant"), "Plant": ("api.plant", "Plant"),
        "simulate": ("api.simulate", "simulate"), "Run": ("api.simulate", "Run"),
        "run_suite": ("api.suites", "run_suite"), "SuiteRun": ("api.suites", "SuiteRun"),
        "falsify": ("api.searches", "falsify"), "FalsifyRun": ("api.searches", "FalsifyRun")}
__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        import importlib
        module, attr = _API[name]
        value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pgbox_sim' has no attribute {name!r}")
