"""The plant a transmission controller drives: a gearbox with, each optional, an engine, a torque
converter with its lock-up clutch, hydraulic actuation of the friction elements, a vehicle and
speed sensors (docs/model.md section 8).

A powertrain file names a gearbox file (``gearbox: zf_8hp70``) and adds the sections; a gearbox
file may carry the same sections itself. Without any section the powertrain is the gearbox
alone and runs exactly as it (tested to the last bit).

The parts enter the one fixed-size model as data, so the exact lock framework covers them:

* the engine (with the converter's pump) is one more inertia, ``engine``, on which the input
  torque acts; without a converter its inertia joins the gearbox input member;
* the converter's pump and turbine torques are two more external torques; the lock-up clutch
  ``TCC`` is one more friction element between engine and turbine (the gearbox input);
* the vehicle's translating mass joins the output member (m r^2 / i^2), its road load is the
  load torque, computed from its speed every step, and the service brake is one more friction
  element ``BRAKE`` from the output member to the housing; with a driveline (driveline.py) the
  mass is a member of its own behind shafts and tyres, the load acts on it and the brake on
  the wheels;
* hydraulics sit between the commanded setpoints and the clamp pressures the model sees;
* temperatures (model/thermal.py) follow the elements' losses and change friction, fill, lag
  and the open elements' drag.
"""
import copy
from dataclasses import dataclass, field

from .converter import converter_from_dict
from .driveline import BODY, WHEELS, driveline_augment, driveline_from_dict
from .engine import engine_from_dict
from .config_files import config_path
from .gearbox_file import POWERTRAIN_SECTIONS, bundled_gearboxes, gearbox_from_dict, gearbox_path
from .hydraulics import actuators_from_dict
from .sensors import sensors_from_dict, temperature_sensor_from_dict
from .thermal import thermal_from_dict
from .validate import ConfigError, load_yaml_file, mapping
from .vehicle import BRAKE, vehicle_from_dict

ENGINE = "engine"   # the engine member's name
TCC = "TCC"         # the lock-up clutch's name


@dataclass(frozen=True)
class Powertrain:
    """A gearbox and the parts around it; see the module docstring."""

    name: str
    gearbox: object           # Gearbox with the parts' members and elements
    base: object              # the gearbox alone
    engine: object = None     # EngineData
    converter: object = None  # ConverterData
    actuators: dict = field(default_factory=dict)   # element name -> ActuatorData
    vehicle: object = None    # VehicleData
    sensors: dict = field(default_factory=dict)     # sensor name -> SensorData
    sensor_seed: int = 0
    thermal: object = None    # ThermalData
    atf_sensor: object = None  # TemperatureSensorData: the ATF temperature as read
    driveline: object = None  # DrivelineData
    tyre: object = None       # driveline.Tyre: the tyres as the model sees them

    @property
    def body_index(self):
        """Inertia index of the member carrying the car's mass: the body behind a driveline,
        else the gearbox output."""
        gb = self.gearbox
        return gb.inertia_names.index(BODY) if self.driveline else gb.output_index

    @property
    def wheels_index(self):
        """Inertia index of the driven wheels (the gearbox output without a driveline)."""
        gb = self.gearbox
        return gb.inertia_names.index(WHEELS) if self.driveline else gb.output_index

    @property
    def has_parts(self):
        """Whether anything beyond the gearbox is modelled."""
        return any((self.engine, self.converter, self.actuators, self.vehicle, self.sensors,
                    self.thermal, self.driveline))

    @property
    def engine_index(self):
        """Inertia index of the engine (the input member when there is no converter)."""
        gb = self.gearbox
        return gb.inertia_names.index(ENGINE) if self.converter else gb.input_index

    @property
    def turbine_index(self):
        """Inertia index of the gearbox input (the converter's turbine)."""
        return self.gearbox.input_index

    def element(self, name):
        """Index of element `name` (``TCC``, ``BRAKE``), or None if the powertrain has none."""
        names = self.gearbox.clutch_names
        return names.index(name) if name in names else None


def load_powertrain(path):
    """Read a powertrain file or a gearbox file (by path or bundled name).

    Raises
    ------
    ConfigError
        On any invalid field; the message names the file, the field and the value.
    """
    path = gearbox_path(path)
    return load_yaml_file(path, "powertrain file",
                          lambda data: powertrain_from_dict(data, base_dir=path.parent))


def powertrain_from_dict(data, base_dir="."):
    """Build a :class:`Powertrain` from a loaded powertrain or gearbox mapping."""
    if isinstance(data, dict) and isinstance(data.get("gearbox"), str):
        mapping(data, "powertrain", required=("gearbox",), optional=("name", *POWERTRAIN_SECTIONS))
        box_file = gearbox_path(data["gearbox"], base_dir=base_dir)
        box = load_yaml_file(box_file, "gearbox file", lambda d: d)
        if not isinstance(box, dict):
            raise ConfigError(f"gearbox: {data['gearbox']!r} is not a gearbox file")
        sections = {k: data[k] for k in POWERTRAIN_SECTIONS if k in data}
        name = str(data.get("name", box.get("name", "powertrain")))
        seen = {str(box_file.resolve())}
        while isinstance(box.get("gearbox"), str):
            # a powertrain built on another: its sections, ours in place of the same ones
            sections = {**{k: box[k] for k in POWERTRAIN_SECTIONS if k in box}, **sections}
            box_file = gearbox_path(box["gearbox"], base_dir=box_file.parent)
            if str(box_file.resolve()) in seen:
                raise ConfigError(f"gearbox: {data['gearbox']!r} names itself through "
                                  f"{box['gearbox']!r}")
            seen.add(str(box_file.resolve()))
            box = load_yaml_file(box_file, "gearbox file", lambda d: d)
            if not isinstance(box, dict):
                raise ConfigError(f"gearbox: {data['gearbox']!r} is not a gearbox file")
    else:
        box = data
        sections = {k: data[k] for k in POWERTRAIN_SECTIONS if isinstance(data, dict) and k in data}
        name = str(data.get("name", "gearbox")) if isinstance(data, dict) else "gearbox"
    base = gearbox_from_dict({k: v for k, v in box.items() if k not in POWERTRAIN_SECTIONS}
                             if isinstance(box, dict) else box)
    if not sections:
        return Powertrain(name=name, gearbox=base, base=base)
    return _with_parts(name, box, base, sections)


def _with_parts(name, box, base, sections):
    data = copy.deepcopy({k: v for k, v in box.items() if k not in POWERTRAIN_SECTIONS})
    data["name"] = name
    inertias = {item["name"]: item for item in data["inertias"]}
    elements = {item["name"] for item in data["clutches"]}
    engine = engine_from_dict(sections["engine"]) if "engine" in sections else None
    converter = converter_from_dict(sections["converter"]) if "converter" in sections else None
    vehicle = vehicle_from_dict(sections["vehicle"]) if "vehicle" in sections else None
    augment = dict(auxiliary=[], lockup=[], extra_torques=[])
    if converter is not None and engine is None:
        raise ConfigError("converter: needs an engine section (the pump is on the engine)")
    if engine is not None:
        if converter is not None:
            for reserved, taken in ((ENGINE, ENGINE in inertias), (TCC, TCC in elements)):
                if taken:
                    raise ConfigError(f"converter: the gearbox already has a member or element "
                                      f"named {reserved!r}, which the converter adds")
            data["inertias"].append({"name": ENGINE,
                                     "inertia": engine.inertia + converter.pump_inertia})
            turbine = inertias[data["input"]]
            turbine["inertia"] = float(turbine["inertia"]) + converter.turbine_inertia
            data["clutches"].append({"name": TCC, "kind": "clutch",
                                     "inertias": [ENGINE, data["input"]],
                                     "c_F": converter.lockup_c_F})
            if data.get("generalized_speeds"):
                data["generalized_speeds"] = [*data["generalized_speeds"], ENGINE]
            augment.update(drive=ENGINE)
            augment["auxiliary"].append(TCC)
            augment["lockup"].append(TCC)
            # the pump torque opposes the engine, the turbine torque drives the gearbox input
            augment["extra_torques"] += [{ENGINE: -1.0}, {data["input"]: 1.0}]
        else:
            member = inertias[data["input"]]
            member["inertia"] = float(member["inertia"]) + engine.inertia
    driveline = tyre = None
    if "driveline" in sections:
        if vehicle is None:
            raise ConfigError("driveline: needs a vehicle section (its mass, wheel radius and "
                              "final drive)")
        driveline = driveline_from_dict(sections["driveline"])
    if vehicle is not None:
        if BRAKE in elements:
            raise ConfigError(f"vehicle: the gearbox already has an element named {BRAKE!r}, "
                              "which the vehicle's service brake takes")
        if driveline is not None:   # the body behind shafts and tyres; the brakes on the wheels
            tyre = driveline_augment(driveline, vehicle, data, inertias, augment)
            braked = WHEELS
        else:   # the car's mass on the output member, rigidly
            out = inertias[data["output"]]
            out["inertia"] = float(out["inertia"]) + vehicle.reflected_inertia
            braked = data["output"]
        data["clutches"].append({"name": BRAKE, "kind": "brake", "inertia": braked,
                                 "c_F": vehicle.brake_c_F(base.friction.mu_static)})
        augment["auxiliary"].append(BRAKE)
    gearbox = gearbox_from_dict(data, augment=augment)
    actuated = [n for i, n in enumerate(gearbox.clutch_names)
                if not gearbox.free_direction[i] and n != BRAKE]
    actuators = actuators_from_dict(sections["hydraulics"], actuated) \
        if "hydraulics" in sections else {}
    sensors, seed = sensors_from_dict(sections["sensors"]) if "sensors" in sections else ({}, 0)
    plated = [n for i, n in enumerate(gearbox.clutch_names)
              if not gearbox.free_direction[i] and n != BRAKE]
    thermal = thermal_from_dict(sections["thermal"], plated) if "thermal" in sections else None
    atf_sensor = None
    if isinstance(sections.get("sensors"), dict) and "atf_temperature" in sections["sensors"]:
        if thermal is None:
            raise ConfigError("sensors.atf_temperature: needs a thermal section (the ATF's "
                              "temperature it reads)")
        atf_sensor = temperature_sensor_from_dict(sections["sensors"]["atf_temperature"])
    return Powertrain(name=name, gearbox=gearbox, base=base, engine=engine, converter=converter,
                      actuators=actuators, vehicle=vehicle, sensors=sensors, sensor_seed=seed,
                      thermal=thermal, atf_sensor=atf_sensor, driveline=driveline, tyre=tyre)


def gearbox_of_run(clutches, n_inertias, name=None):
    """The bundled gearbox a run came from: the one named `name` (a bag's frame id), else the
    first whose elements are `clutches` (in order) and that has `n_inertias` members; None if
    no bundled box fits."""
    bundled = bundled_gearboxes() + sorted(p.stem for p in config_path("powertrains").glob("*.yaml"))
    candidates = ([name] if name in bundled else []) + bundled
    for box in candidates:
        gearbox = load_powertrain(box).gearbox
        if list(gearbox.clutch_names) == list(clutches) and \
                len(gearbox.inertia_names) == n_inertias:
            return gearbox
    return None
