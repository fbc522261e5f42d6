"""The commands a case's plant refused, for the verdict every case has built in,
``{never: command_rejected}``: a controller wired wrongly (an element gearbox_sim does not
know, a count of pressures that does not match, a pressure below 0) fails its case naming the
refusal, rather than looking like a bad calibration."""
import math
import re
from dataclasses import dataclass

#: The built-in expectation of every case (a suite's ``allow_rejected_commands: true`` drops it).
BUILT_IN = {"never": "command_rejected"}


@dataclass
class Rejections:
    """How many commands were refused, and the first: when [s], on which topic, why."""

    count: int = 0
    first_t: float = math.nan
    topic: str = ""
    reason: str = ""

    def add(self, t, topic, reason):
        """Count one refused at state time `t` [s] on `topic`, `reason` the checks' words."""
        if not self.count:
            self.first_t, self.topic, self.reason = float(t), topic, reason
        self.count += 1

    def text(self):
        """The verdict's words."""
        return (f"{self.count} command{'s' * (self.count != 1)} refused on {self.topic}, the "
                f"first at t = {self.first_t:.3f} s: {self.reason}")


_NODE_FIRST = re.compile(r"t = (-?[\d.]+) s: (.*)", re.S)


def rejected_from_node(count, first):
    """:class:`Rejections` of gearbox_sim's count and its text of the first one (``~/step``'s
    answer, or its diagnostics: ``t = 1.234 s: clutch_pressures.name: unknown clutch 'Z'``)."""
    out = Rejections()
    if count:
        found = _NODE_FIRST.match(first or "")
        reason = found.group(2) if found else (first or "")
        out.count = int(count)
        out.first_t = float(found.group(1)) if found else math.nan
        out.topic = re.split(r"[.:\[ ]", reason, 1)[0] if reason else ""
        out.reason = reason
    return out
