"""A controller class of the user's, named ``module:Class``, found and built for an offline run
(a sweep's case, a test-bench suite's ``python:`` controller).

The example controller (:class:`~pgbox_sim.control.shift_control.ShiftController` or a
subclass) takes its parameters as :class:`~pgbox_sim.control.shift_plan.ShiftParams`; any other
class is built as ``Class(gearbox, params)`` with the parameters as a plain mapping.
"""
import importlib
import sys
from dataclasses import fields
from pathlib import Path

from .shift_plan import ShiftParams


class ControllerClassError(RuntimeError):
    """A controller class that cannot be imported or built; the message names the field."""


def controller_class(spec, field="case.controller", search=()):
    """The class named ``module:Class`` by `spec`, its module found on ``sys.path`` or in the
    folders `search` (the suite file's folder and the working directory, as pytest's rootdir
    finds a test's modules: they are put on ``sys.path``, behind what is there).

    Raises
    ------
    ControllerClassError
        If the module cannot be imported or has no such class (naming `field` and `spec`).
    """
    module, _, cls = spec.partition(":")
    for folder in search:
        folder = str(Path(folder).resolve())
        if folder not in sys.path:
            sys.path.append(folder)
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise ControllerClassError(f"{field}: {spec!r} cannot be imported ({exc})") from None


def make_controller(spec, gearbox, params, field="case.controller", search=()):
    """The controller named by `spec` for `gearbox`, built with `params` (a mapping).

    Raises
    ------
    ControllerClassError
        If the class cannot be found, or the example controller is given a parameter it does
        not have (naming it and the known ones).
    """
    cls = controller_class(spec, field, search)
    from .shift_control import ShiftController
    if cls is ShiftController or issubclass(cls, ShiftController):
        known = {f.name for f in fields(ShiftParams)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ControllerClassError(f"controller.{unknown[0]}: not a parameter of the example "
                                       f"controller ({', '.join(sorted(known))})")
        return cls(gearbox, ShiftParams(**{k: float(v) for k, v in params.items()}))
    return cls(gearbox, dict(params))
