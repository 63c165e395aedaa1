"""Parts the electric loading devices share: the thyristor exciter, the field, the reducer.

Exciter (paper eq. 4): U_GE = K_TE * U_EC, realised with a small lag T_TE.
Field: the flux follows the magnetisation curve of U_GE with the field's time constant,
to which the eddy-current time constant adds for large machines (paper §2.1.1).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pydantic import Field

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import DeviceParams, LoadingDevice, coulomb_friction_nm
from hilgw.plant.params import RisingTableParams
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop, TorqueLoopParams

DEFAULT_MAGNETISATION = RisingTableParams(x=[0.0, 0.5, 1.0, 1.5, 2.0], y=[0.0, 0.55, 1.0, 1.2, 1.3])


class ExcitationParams(StrictModel):
    """Thyristor exciter and field winding."""

    exciter_gain: PositiveFloat = Field(22.0, description="K_TE, exciter volts per control volt")
    exciter_time_constant_s: PositiveFloat = Field(0.02, description="T_TE")
    rated_field_voltage_v: PositiveFloat = Field(220.0, description="U_GE giving rated flux")
    field_time_constant_s: PositiveFloat = 0.8
    eddy_time_constant_s: NonNegativeFloat = 0.2
    control_max_v: PositiveFloat = Field(10.0, description="range of the control input U_EC")
    magnetisation: RisingTableParams = Field(
        DEFAULT_MAGNETISATION, description="U_GE/rated -> flux/rated"
    )


class ReducerParams(StrictModel):
    """Speed reducer between the free turbine and the generator."""

    ratio: PositiveFloat = Field(description="n_FR / n_G")
    efficiency: float = Field(0.98, gt=0.0, le=1.0)


class Excitation:
    """States ``exciter_v, flux_rel`` at ``x[i:i+2]``."""

    state_names = ("exciter_v", "flux_rel")

    def __init__(self, params: ExcitationParams) -> None:
        self.params = params
        self.magnetisation = params.magnetisation.build("magnetisation")

    @property
    def min_time_constant_s(self) -> float:
        return self.params.exciter_time_constant_s

    def evaluate(self, x: list[float], i: int, control_v: float, dx: list[float]) -> None:
        """Write the exciter and flux rates."""
        p = self.params
        u_ec = min(max(control_v, 0.0), p.control_max_v)
        dx[i] = (p.exciter_gain * u_ec - x[i]) / p.exciter_time_constant_s
        target = self.magnetisation(x[i] / p.rated_field_voltage_v)
        dx[i + 1] = (target - x[i + 1]) / (p.field_time_constant_s + p.eddy_time_constant_s)

    def clamp(self, x: list[float], i: int) -> None:
        x[i] = max(x[i], 0.0)
        x[i + 1] = max(x[i + 1], 0.0)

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


class ElectricMachineParams(DeviceParams):
    """What every generator load has: reducer, rotor, EMF constant, friction, excitation."""

    reducer: ReducerParams
    generator_inertia_kg_m2: PositiveFloat
    emf_v_per_rpm: PositiveFloat = Field(description="EMF per generator rpm at rated flux")
    friction_nm: NonNegativeFloat = 60.0
    friction_smoothing_rpm: PositiveFloat = 5.0
    excitation: ExcitationParams = ExcitationParams()


@dataclass(slots=True)
class ExcitationCommands:
    """The control voltage U_EC the loading-system controller sets."""

    excitation_control_v: float = 0.0


class ElectricMachine(LoadingDevice):
    """A generator load: states ``exciter_v, flux_rel``; torque from flux and speed.

    Subclasses give the electromagnetic torque at unit flux scaling through
    :meth:`electromagnetic_torque_nm`; torque is proportional to flux^2 at a fixed speed
    and load, which the shared static mode uses.
    """

    state_names = Excitation.state_names
    params: ElectricMachineParams
    commands: ExcitationCommands

    def __init__(self, params: ElectricMachineParams) -> None:
        self.params = params
        self.excitation = Excitation(params.excitation)

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.generator_inertia_kg_m2 / self.params.reducer.ratio**2

    @property
    def min_time_constant_s(self) -> float:
        return self.excitation.min_time_constant_s

    def initial_state(self) -> list[float]:
        return [0.0, 0.0]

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

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        return self.shaft_torque_nm(x[i + 1], n_fr_rpm)

    def clamp(self, x: list[float], i: int) -> None:
        self.excitation.clamp(x, i)

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the torque loops import the devices
        from hilgw.control.torque_loops import ExcitationTorqueLoop

        return ExcitationTorqueLoop(params, self)

    def prepare_steady_load(self) -> None:
        """Make sure a load is connected before the static mode solves for the flux."""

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
        return [exciter_v, flux]
