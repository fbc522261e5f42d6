"""The gearbox node's fault services, so that a test rig can break the plant from outside:
``~/inject_fault`` (``pgbox_msgs/srv/InjectFault``) and ``~/clear_faults``
(``pgbox_msgs/srv/ClearFaults``). A request is read as the model's fault catalogue reads any
fault (:func:`~pgbox_sim.model.faults.fault_from_dict`) and refused with the reason where the
kind, the target or the value does not fit; a refusal is counted in the node's diagnostics
(``rejected_inject_fault``) like a bad command.

A request's numbers take ROS's defaults (0) as "not given" where 0 means nothing: ``duration``
0 (or NaN, or +inf) lasts until cleared; ``value`` 0 (or NaN) is no value for a kind that takes
none, and the default pressure of ``tcc_stuck_closed``; ``at`` 0 (or NaN) is at once. ``at`` is
on the time of the node's state stamps.
"""
import math

from pgbox_msgs.srv import ClearFaults, InjectFault

from ..model.faults import KINDS, fault_from_dict
from ..model.validate import ConfigError


def fault_spec(request):
    """The mapping :func:`~pgbox_sim.model.faults.fault_from_dict` reads, from an
    ``InjectFault`` request (see the module docstring for its defaults)."""
    kind = KINDS.get(request.kind)
    spec = {"kind": request.kind}
    target = request.target.strip()
    if target:
        spec["target"] = ([t.strip() for t in target.split(",")]
                          if kind is not None and kind.target == "topics" else target)
    value = request.value
    takes = kind.value if kind is not None else "required"
    if not math.isnan(value) and not (takes != "required" and value == 0.0):
        spec["value"] = value
    if not math.isnan(request.at) and request.at != 0.0:
        spec["at"] = request.at
    if math.isfinite(request.duration) and request.duration > 0.0:
        spec["for"] = request.duration
    if request.seed or request.kind == "sensor_noise":
        spec["seed"] = int(request.seed)
    return spec


class FaultServices:
    """The two services on `node`, for the plant that ``plant()`` gives as ``(sim, offset)``
    (the :class:`~pgbox_sim.model.powertrain_sim.PowertrainSimulator` and the offset [s] of
    the state stamps' time against its own), injected and cleared holding `lock` (the tick's:
    between two ticks); a refusal goes to ``reject(kind, text)``."""

    def __init__(self, node, powertrain, plant, lock, reject):
        self.node, self.powertrain = node, powertrain
        self._plant, self._lock, self._reject = plant, lock, reject
        self.injected = 0   # faults accepted since the start
        node.create_service(InjectFault, "~/inject_fault", self._on_inject)
        node.create_service(ClearFaults, "~/clear_faults", self._on_clear)

    def _on_inject(self, request, response):
        try:
            fault = fault_from_dict(fault_spec(request), self.powertrain, "inject_fault")
        except ConfigError as exc:
            self._reject("inject_fault", str(exc))
            response.success, response.message = False, str(exc)
            return response
        with self._lock:
            sim, offset = self._plant()
            if fault.at is not None:
                fault = type(fault)(fault.kind, fault.target, fault.value, fault.at - offset,
                                    fault.duration, fault.seed)
            sim.faults.inject(fault, sim.t)
        self.injected += 1
        self.node.get_logger().info(f"fault injected: {fault.label}" +
                               (f" from {fault.at + offset:.3f} s" if fault.at is not None else ""))
        response.success, response.message = True, fault.label
        return response

    def _on_clear(self, request, response):
        kind = request.kind.strip() or None
        if kind is not None and kind not in KINDS:
            text = f"clear_faults.kind: {kind!r} is not a fault; expected one of {', '.join(KINDS)}"
            self._reject("clear_faults", text)
            response.success, response.message = False, text
            return response
        with self._lock:
            sim, _ = self._plant()
            response.cleared = sim.faults.clear(kind, request.target.strip() or None)
        response.success = True
        response.message = f"{response.cleared} cleared"
        return response

    def diagnostics(self, faults, deliveries):
        """Diagnostic values: the faults in force, how many were injected, the commands a
        communication fault lost, by topic."""
        values = {"faults_active": ", ".join(faults.labels) or "none",
                  "faults_injected": str(self.injected)}
        values.update({f"commands_lost_to_fault_{t}": str(n)
                       for t, n in sorted(deliveries.lost.items())})
        return values
