"""A plant loaded for the Python API: a powertrain (or a bare gearbox) by bundled name or
path, with the name the test bench and the node know it by."""
from pathlib import Path

from ..model.gearbox_file import gearbox_path
from ..model.powertrain import load_powertrain


class Plant:
    """A powertrain or gearbox file as loaded (:func:`load_plant`): ``powertrain`` (the model's
    :class:`~pgbox_sim.model.powertrain.Powertrain`), ``gearbox``, ``source`` (the file), and
    every attribute of the powertrain (``plant.vehicle``, ``plant.engine``...)."""

    def __init__(self, powertrain, source):
        self.powertrain = powertrain
        self.source = str(source)

    @property
    def gearbox(self):
        """The plant's gearbox (its elements, gears and ratios)."""
        return self.powertrain.gearbox

    @property
    def name(self):
        """The gearbox's name."""
        return self.powertrain.gearbox.name

    def __getattr__(self, name):
        if name == "powertrain":   # (not set yet: a copy being made)
            raise AttributeError(name)
        return getattr(self.powertrain, name)

    def __repr__(self):
        parts = [p for p in ("engine", "converter", "vehicle", "driveline", "thermal")
                 if getattr(self.powertrain, p, None) is not None]
        return (f"Plant({self.name!r}: {', '.join(self.gearbox.clutch_names)}"
                f"{'; ' + ', '.join(parts) if parts else ''}; {self.source})")


def load_plant(plant):
    """Load a plant: a bundled name (``"zf_8hp70_car"``, ``"six_speed"``) or the path of a
    powertrain or gearbox file.

    Parameters
    ----------
    plant : str or Path or Plant
        A name, a path, or a plant already loaded (returned as it is).

    Returns
    -------
    Plant

    Raises
    ------
    pgbox_sim.model.validate.ConfigError
        If there is no such plant, or its file is bad (naming the field and the value).
    """
    if isinstance(plant, Plant):
        return plant
    source = gearbox_path(str(plant))
    return Plant(load_powertrain(str(plant)), Path(source).resolve())
