"""Minimal controllers for the test bench's tests: one that holds the starting gear's
elements at a fixed pressure and refuses every request, one that cannot be built."""


class HoldGear:
    """Holds the elements of the gear it finds at start; every request is ignored."""

    def __init__(self, gearbox, params):
        self.gearbox, self.pressures = gearbox, None

    def request(self, gear):
        pass

    def on_state(self, t, gear, input_speed, output_speed, slips, locked, **plant):
        if self.pressures is None:
            self.pressures = [2.0e6 if on else 0.0 for on in locked]
        return self.pressures


class NeverStarts:
    """A controller whose construction fails (the bench reports an error, not a failure)."""

    def __init__(self, gearbox, params):
        raise RuntimeError("calibration file not found")
