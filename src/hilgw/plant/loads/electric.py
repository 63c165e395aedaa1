"""Parts the electric loading devices share: the thyristor exciter, the field, the reducer.

Exciter (paper eq. 4): U_GE = K_TE * U_EC, realised with a small lag T_TE.
Field: the flux follows the magnetisation curve of U_GE with the field's time constant,
to which the eddy-current time constant adds for large machines (paper §2.1.1).
Field current: the paper gives no field circuit, so the field current is read off the
magnetisation curve: the current that makes the present flux, I_f = m^-1(flux) * I_f,rated
(m the curve, U_GE/rated -> flux/rated, taken as the curve of I_f/rated as well: a field
winding's resistance is constant, so its steady current is U_GE/R_f). In a transient it
lags U_GE/R_f with the field's time constant, as a real field current does.
Speed reducer (paper §2.1.1, Fig. 1): its losses (1 - eta) * P_shaft heat the gearbox oil,
a lumped thermal node cooled by the oil cooler; the bearing and seal friction heats a
bearing node (the bench's bearing RTD). Both are
:class:`~hilgw.plant.loads.thermal_params.ThermalNodeParams` nodes, so an oil-cooler failure or a
long run at full load shows up on the reducer's temperature channels with the oil's lag
of minutes, as on a real bench.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING, ClassVar, Generic, TypeVar

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import (
    RPM_TO_RAD_S,
    FaultsT,
    LoadingDevice,
    coulomb_friction_nm,
)
from hilgw.plant.loads.electric_params import (
    ElectricMachineParams,
    ExcitationCommands,
    ExcitationParams,
)

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams


class Excitation:
    """States ``exciter_v, flux_rel`` at ``x[i:i+2]``."""

    state_names: ClassVar[tuple[str, ...]] = ("exciter_v", "flux_rel")

    def __init__(self, params: ExcitationParams) -> None:
        self.params = params
        self.magnetisation = params.magnetisation.build("magnetisation")
        # evaluate() runs on every solver step: the parameters it reads, folded into
        # plain attributes (the parameters are frozen)
        self._control_max_v = params.control_max_v
        self._exciter_gain = params.exciter_gain
        self._exciter_time_constant_s = params.exciter_time_constant_s
        self._rated_field_voltage_v = params.rated_field_voltage_v
        self._flux_time_constant_s = params.field_time_constant_s + params.eddy_time_constant_s

    @property
    def min_time_constant_s(self) -> float:
        return self.params.exciter_time_constant_s

    def evaluate(self, x: list[float], i: int, control_v: float, dx: list[float]) -> None:
        """Write the exciter and flux rates."""
        # min(max(control_v, 0.0), control_max_v) written out with the builtins' exact
        # results (max keeps its first argument unless the second is larger, min unless
        # it is smaller): this runs on every solver step
        u_ec = 0.0 if control_v < 0.0 else control_v
        limit = self._control_max_v
        if limit < u_ec:
            u_ec = limit
        exciter_v = x[i]
        dx[i] = (self._exciter_gain * u_ec - exciter_v) / self._exciter_time_constant_s
        target = self.magnetisation.value(exciter_v / self._rated_field_voltage_v)
        dx[i + 1] = (target - x[i + 1]) / self._flux_time_constant_s

    def clamp(self, x: list[float], i: int) -> None:
        # x[k] = max(x[k], 0.0), written out (every solver step)
        if x[i] < 0.0:
            x[i] = 0.0
        if x[i + 1] < 0.0:
            x[i + 1] = 0.0

    def field_current_a(self, flux_rel: float) -> float:
        """The field current that makes ``flux_rel`` (the magnetisation curve inverted)."""
        return self.magnetisation.inverse(flux_rel) * self.params.rated_field_current_a

    def steady_for_flux(self, flux_rel: float) -> tuple[float, float, float]:
        """(U_EC, exciter_v, flux_rel) that hold ``flux_rel`` steadily."""
        p = self.params
        if flux_rel > self.magnetisation.ys[-1]:
            raise OperatingPointError(
                f"needs {flux_rel:.2f} of rated flux, above the field's saturation"
            )
        exciter_v = self.magnetisation.inverse(flux_rel) * p.rated_field_voltage_v
        control_v = exciter_v / p.exciter_gain
        if control_v > p.control_max_v:
            raise OperatingPointError(
                f"needs {control_v:.2f} V excitation control, above {p.control_max_v} V"
            )
        return control_v, exciter_v, flux_rel


#: the states every electric machine has, first in its slice; a subclass appends its own
#: (at ``x[i + MACHINE_STATE_COUNT:]``)
MACHINE_STATE_NAMES: tuple[str, ...] = (
    *Excitation.state_names,
    "reducer_oil_c",
    "reducer_bearing_c",
)
MACHINE_STATE_COUNT = len(MACHINE_STATE_NAMES)


#: a machine's parameters and commands, as its subclass has them (see CommandsT in base)
MachineParamsT = TypeVar("MachineParamsT", bound=ElectricMachineParams)
ExcitationCommandsT = TypeVar("ExcitationCommandsT", bound=ExcitationCommands)


class ElectricMachine(
    LoadingDevice[ExcitationCommandsT, FaultsT],
    Generic[MachineParamsT, ExcitationCommandsT, FaultsT],
):
    """A generator load: states ``exciter_v, flux_rel, reducer_oil_c, reducer_bearing_c``.

    Subclasses give the electromagnetic torque at unit flux scaling through
    :meth:`electromagnetic_torque_nm`; torque is proportional to flux^2 at a fixed speed
    and load, which the shared static mode uses. A subclass with states of its own
    appends them to :data:`MACHINE_STATE_NAMES` and extends :meth:`initial_state`,
    :meth:`steady_state` and :meth:`evaluate`; its measurements add to
    :meth:`machine_measurements`.
    """

    state_names: ClassVar[tuple[str, ...]] = MACHINE_STATE_NAMES
    #: loading mode ``valves``: an external controller drives the exciter itself
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("excitation_control_cmd_v", "excitation_control_v"),
    )
    params: MachineParamsT

    def __init__(self, params: MachineParamsT) -> None:
        self.params = params
        self.excitation = Excitation(params.excitation)
        reducer = params.reducer
        self.oil = reducer.oil
        self.bearing = reducer.bearing
        # evaluate() runs on every solver step: its constants, folded once
        self._loss_share = 1.0 - reducer.efficiency
        self._oil_node = reducer.oil.node()
        self._bearing_node = reducer.bearing.node()
        self._friction_nm = params.friction_nm
        self._friction_smoothing_rpm = params.friction_smoothing_rpm

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.generator_inertia_kg_m2 / self.params.reducer.ratio**2

    @property
    def min_time_constant_s(self) -> float:
        return self.excitation.min_time_constant_s

    def initial_state(self) -> list[float]:
        return [0.0, 0.0, self.oil.coolant_c, self.bearing.coolant_c]

    def generator_speed_rpm(self, n_fr_rpm: float) -> float:
        return n_fr_rpm / self.params.reducer.ratio

    def friction_nm(self, n_fr_rpm: float) -> float:
        p = self.params
        return coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)

    @abstractmethod
    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        """Electromagnetic torque referred to the free-turbine shaft (reducer losses in)."""

    def shaft_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        """All the torque the machine puts on the free turbine."""
        return self.electromagnetic_torque_nm(flux_rel, n_fr_rpm) + self.friction_nm(n_fr_rpm)

    def reducer_loss_w(self, electromagnetic_nm: float, n_fr_rpm: float) -> float:
        """(1 - eta) * P_shaft: the power the gearing turns into oil heat."""
        power_w = electromagnetic_nm * n_fr_rpm * RPM_TO_RAD_S
        return self._loss_share * power_w if power_w > 0.0 else 0.0

    def reducer_rates(
        self,
        x: list[float],
        i: int,
        electromagnetic_nm: float,
        n_fr_rpm: float,
        dx: list[float],
        oil_cooling: float = 1.0,
    ) -> float:
        """Write the oil and bearing temperature rates (states ``x[i+2]``, ``x[i+3]``) and
        return the friction torque (which heats the bearing). ``oil_cooling`` scales the
        oil cooler's conductance (below 1: a failed cooler, for a device's fault switch)."""
        omega = n_fr_rpm * RPM_TO_RAD_S
        # friction_nm() (coulomb_friction_nm), written out: this runs on every solver step
        smoothing = self._friction_smoothing_rpm
        if n_fr_rpm >= smoothing:
            friction = self._friction_nm
        else:
            friction = self._friction_nm * n_fr_rpm / smoothing if n_fr_rpm > 0.0 else 0.0
        power_w = electromagnetic_nm * omega
        oil_w = self._loss_share * power_w if power_w > 0.0 else 0.0
        dx[i + 2] = self._oil_node.rate_cooled_c_per_s(x[i + 2], oil_w, oil_cooling)
        dx[i + 3] = self._bearing_node.rate_c_per_s(x[i + 3], friction * omega)
        return friction

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        electromagnetic = self.electromagnetic_torque_nm(x[i + 1], n_fr_rpm)
        return electromagnetic + self.reducer_rates(x, i, electromagnetic, n_fr_rpm, dx)

    def clamp(self, x: list[float], i: int) -> None:
        self.excitation.clamp(x, i)

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the torque loops import the devices
        from hilgw.control.torque_loops import ExcitationTorqueLoop

        return ExcitationTorqueLoop(params, self)

    def machine_measurements(
        self, x: list[float], i: int, n_fr_rpm: float, electromagnetic_nm: float | None = None
    ) -> dict[str, float]:
        """What every generator bench measures: speed behind the reducer, the exciter (its
        command fed back, its voltage), the field (flux, current), the reducer's oil and
        bearing temperatures and the losses that heat them. A subclass adds its armature
        or stator quantities (and passes its electromagnetic torque if it is not a
        function of flux and speed alone)."""
        control_max = self.params.excitation.control_max_v
        control_v = min(max(self.commands.excitation_control_v, 0.0), control_max)
        if electromagnetic_nm is None:
            electromagnetic_nm = self.electromagnetic_torque_nm(x[i + 1], n_fr_rpm)
        friction_w = self.friction_nm(n_fr_rpm) * n_fr_rpm * RPM_TO_RAD_S
        return {
            "reducer_loss_kw": self.reducer_loss_w(electromagnetic_nm, n_fr_rpm) / 1000.0,
            "friction_loss_kw": friction_w / 1000.0,
            "generator_speed_rpm": self.generator_speed_rpm(n_fr_rpm),
            "excitation_control_v": control_v,
            "excitation_voltage_v": x[i],
            "flux_rel": x[i + 1],
            "field_current_a": self.excitation.field_current_a(x[i + 1]),
            "reducer_oil_c": x[i + 2],
            "reducer_bearing_c": x[i + 3],
        }

    def load_connected(self) -> bool:
        """Whether the armature or stator has a load to feed (a subclass with a breaker
        or switched stages says when it has none: the torque loop then de-excites)."""
        return True

    def prepare_steady_load(self) -> None:
        """Make sure a load is connected before the static mode solves for the flux."""

    def steady_thermal(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        """The reducer's oil and bearing temperatures at a steady ``torque_nm``."""
        friction = self.friction_nm(n_fr_rpm)
        loss_w = self.reducer_loss_w(torque_nm - friction, n_fr_rpm)
        bearing_w = friction * n_fr_rpm * RPM_TO_RAD_S
        return [self.oil.steady_c(loss_w), self.bearing.steady_c(bearing_w)]

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("a generator absorbs no torque at standstill")
            self.commands.excitation_control_v = 0.0
            return self.initial_state()
        self.prepare_steady_load()
        friction = self.friction_nm(n_fr_rpm)
        if torque_nm < friction:
            raise OperatingPointError("torque below the generator's friction")
        unit = self.electromagnetic_torque_nm(1.0, n_fr_rpm)
        flux = (torque_nm - friction) / unit if unit > 0.0 else float("inf")
        control_v, exciter_v, flux = self.excitation.steady_for_flux(flux**0.5)
        self.commands.excitation_control_v = control_v
        return [exciter_v, flux, *self.steady_thermal(n_fr_rpm, torque_nm)]
