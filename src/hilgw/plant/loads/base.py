"""The interface every loading device implements.

Shaft speed and the device's commands go in; the absorbed torque and the device's own
measurable quantities come out. A device owns a contiguous slice of the plant's state
vector, ``x[i:i+len(state_names)]``, and writes the rates of those states.

Everything the runtime needs to know about a device it asks the device, so a new device is
one subclass (and its parameters one
:class:`~hilgw.plant.loads.base_params.DeviceParams` subclass), not a branch in the plant,
the bench or the scenario layer: its inner torque loop (:meth:`LoadingDevice.torque_loop`),
the commands an external controller may set directly in loading mode ``valves``
(:attr:`LoadingDevice.direct_commands`) and its fault switches (:attr:`LoadingDevice.faults`,
which a scenario's device faults look up by name).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar, Generic, TypeVar

from mypy_extensions import mypyc_attr

if TYPE_CHECKING:  # the torque loops import the devices; only their types are needed here
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams
    from hilgw.plant.faults import FaultSwitches

#: a device's commands (a dataclass) and fault switches (None: it has none). Type
#: parameters rather than narrower redeclarations in each subclass, which mypyc refuses
CommandsT = TypeVar("CommandsT")
FaultsT = TypeVar("FaultsT", bound="FaultSwitches | None")

RPM_TO_RAD_S = math.pi / 30.0


def coulomb_friction_nm(friction_nm: float, n_rpm: float, smoothing_rpm: float) -> float:
    """Bearing and seal friction, linear below ``smoothing_rpm`` so it vanishes at rest."""
    if n_rpm >= smoothing_rpm:
        return friction_nm
    return friction_nm * n_rpm / smoothing_rpm if n_rpm > 0.0 else 0.0


def first_order(target: float, value: float, time_constant_s: float, rate_limit: float) -> float:
    """Rate of a first-order actuator lag with a rate limit (units per second)."""
    rate = (target - value) / time_constant_s
    if rate > rate_limit:
        return rate_limit
    if rate < -rate_limit:
        return -rate_limit
    return rate


@mypyc_attr(allow_interpreted_subclasses=True)  # a bench's own device, in the compiled build
class LoadingDevice(ABC, Generic[CommandsT, FaultsT]):
    """A loading device on the free-turbine shaft."""

    #: names of the device's states, in the order of its slice of the state vector
    state_names: ClassVar[tuple[str, ...]] = ()
    #: names of the commands the device accepts (attributes of ``self.commands``)
    command_names: ClassVar[tuple[str, ...]] = ()
    #: loading mode ``valves`` (direct drive): (command channel, command attribute) pairs
    #: an external controller sets itself, bypassing the torque loop; empty: the device
    #: has no direct drive and the mode leaves it to its torque loop
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = ()
    #: settings an external controller (or operator) holds in every loading mode, as
    #: (command channel, command attribute) pairs: a breaker, the resistor stages, the
    #: pumps in service. They are not part of any torque loop: the loop works with what
    #: the settings leave it. A channel's profile default is the value until a controller
    #: sends one, so a bench run by its internal controllers keeps the device's own.
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = ()
    #: the device's commands (a dataclass whose fields are :attr:`command_names`)
    commands: CommandsT
    #: the device's fault switches (None: it has none); plant faults that only this kind of
    #: device has (a brake's water supply, say) are switches here, found by name
    faults: FaultsT

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        """The inner loop that turns a torque demand into this device's commands (a bench
        needs one; a device driven only by its caller, as a replay's prescribed load, may
        leave this out)."""
        raise TypeError(f"no torque loop for {type(self).__name__}")

    def drive_direct(self, values: Mapping[str, float]) -> None:
        """Loading mode ``valves``: copy the :attr:`direct_commands` from a controller's
        command values (0 for one it has not sent) into the device's commands."""
        commands = self.commands
        for channel, attribute in self.direct_commands:
            setattr(commands, attribute, values.get(channel, 0.0))

    def drive_settings(self, values: Mapping[str, float]) -> None:
        """Every loading mode: copy the :attr:`setting_commands` the controller's command
        values hold (a channel it lacks leaves the device's setting alone)."""
        commands = self.commands
        for channel, attribute in self.setting_commands:
            value = values.get(channel)
            if value is not None:
                setattr(commands, attribute, type(getattr(commands, attribute))(value))

    def fault_level(self, switch: str, severity: float) -> float:
        """The value of fault switch ``switch`` for a scenario's ``severity`` (by default
        the severity itself; a device maps it where the switch has a physical unit)."""
        return severity

    @property
    @abstractmethod
    def inertia_kg_m2(self) -> float:
        """Inertia the device adds to the free-turbine shaft, referred to that shaft."""

    @property
    @abstractmethod
    def min_time_constant_s(self) -> float:
        """Smallest time constant of the device's dynamics (bounds the solver step)."""

    @abstractmethod
    def initial_state(self) -> list[float]:
        """The device's states at standstill, empty and unexcited."""

    @abstractmethod
    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """Write the device's state rates into ``dx`` and return the absorbed torque in N*m.

        The torque is referred to the free-turbine shaft and includes the device's
        friction, so the shaft's energy balance is N_E = N_G exactly in steady state.
        """

    @abstractmethod
    def clamp(self, x: list[float], i: int) -> None:
        """Keep the device's states inside their physical range after a solver step."""

    @abstractmethod
    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        """The device's measurable quantities, keyed with units (e.g. ``fill``, ``..._kpa``)."""

    @abstractmethod
    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        """States (and, as a side effect, commands) that absorb ``torque_nm`` at ``n_fr_rpm``.

        Raises :class:`~hilgw.errors.OperatingPointError` when the device cannot.
        """
