"""One rooted exception hierarchy for hilgw.

Every error the package raises derives from :class:`HilgwError` and also from the
matching stdlib type, so callers may catch either (the pattern of python-can's
``can/exceptions.py``). Protocol errors become Modbus exception codes or rejected-frame
counters only at an endpoint's edge; inside the package they are exceptions.
"""

from __future__ import annotations


class HilgwError(Exception):
    """Base class of every hilgw error."""


class ConfigError(HilgwError, ValueError):
    """A profile, scenario or settings file is invalid.

    ``source`` names the file (or ``<embedded>``/``<settings>``) and ``field`` the
    dotted path of the offending field, so the message points the user at the fix.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str = "",
        field: str = "",
        problems: list[tuple[str, str]] | None = None,
    ) -> None:
        self.source = source
        self.field = field
        self.reason = message
        #: every (field, reason) found, when validation reports more than one
        self.problems = problems or [(field, message)]
        where = ": ".join(part for part in (source, field) if part)
        text = f"{where}: {message}" if where else message
        if problems and len(problems) > 1:
            lines = [
                f"{source}: {len(problems)} problems" if source else f"{len(problems)} problems"
            ]
            lines += [f"  {f or '<root>'}: {m}" for f, m in problems]
            text = "\n".join(lines)
        super().__init__(text)


class SimulationSettingsError(ConfigError):
    """Solver step, save step and simulation time violate step <= save <= time."""


class ScenarioError(ConfigError):
    """A scenario (test program) file is invalid."""


class PlantError(HilgwError, ArithmeticError):
    """The plant reached a non-physical state (NaN, infinity) that must never happen."""


class OperatingPointError(HilgwError, ValueError):
    """A requested steady operating point lies outside what the bench can reach."""


class CommandRejectedError(HilgwError, ValueError):
    """A received command failed a check; ``reason`` names the counter it is counted under.

    Raised by codecs, caught at the endpoint's edge, where it becomes a rejected-frame
    counter (CAN, Zenoh) or a Modbus exception response.
    """

    def __init__(self, reason: str, detail: str, peer: str = "") -> None:
        self.reason = reason
        self.detail = detail
        #: where the refused command came from, for the audit log ("" unknown)
        self.peer = peer
        super().__init__(f"{reason}: {detail}")


class EndpointError(HilgwError, OSError):
    """An endpoint could not start: a port in use, a server process that did not come up."""
