"""DC generator with a load resistor behind a speed reducer (paper §2.1.1, eq. 1-4, Fig. 1).

I_G = U_G/R_L (1), E_G = 2*pi*n_G*C*Phi/60 (3), U_GE = K_TE*U_EC (4). For eq. 2 we use
the generator convention U_G = E_G - R_S*I_G, so I_G = E_G/(R_L + R_S); the printed
"+ R_S*I_G" would give I_G = E_G/(R_L - R_S), which diverges as R_S approaches R_L.
E_G is parameterised as ``emf_v_per_rpm`` * flux_rel * n_G (C*Phi folded into one constant).
The torque on the free-turbine shaft is E_G*I_G/(w_FR*eta) plus friction, so the shaft
power is the resistor's I^2*R_L, the armature's I^2*R_S, the reducer's (1 - eta) share
and the friction, exactly.

The load resistor is a bank of equal stages switched in parallel (the paper's R_L is
"changed by switching"; we read it as stages a contactor puts in circuit): R_L =
R_stage/stages, and no stage in circuit is an open armature, no load but the friction.
The stages are a setting a controller or operator holds in every loading mode
(``load_resistor_stages``); the exciter is the control the torque loop (or, in loading
mode valves, the controller directly) acts on. The bank is one lumped thermal node heated
by I^2*R_L and cooled by its fans (forced air, a time constant of minutes): its
over-temperature trip comes after that lag. Losing the fans (the fault switch
``resistor_fans_lost``) leaves natural convection, a share of the forced-air conductance.
The loss of the reducer's oil cooler (``oil_cooler_lost``) leaves the gearbox casing's
own share likewise.
"""

from __future__ import annotations

from typing import ClassVar, TypeVar

from hilgw.plant.loads.base import RPM_TO_RAD_S, FaultsT
from hilgw.plant.loads.dc_generator_params import (
    DcGeneratorCommands,
    DcGeneratorFaults,
    DcGeneratorParams,
    DcMachineParams,
)
from hilgw.plant.loads.electric import (
    MACHINE_STATE_COUNT,
    MACHINE_STATE_NAMES,
    ElectricMachine,
    ExcitationCommandsT,
)

#: the resistor's state after the machine's (exciter, flux, reducer oil and bearing)
RESISTOR = MACHINE_STATE_COUNT


DcParamsT = TypeVar("DcParamsT", bound=DcMachineParams)


class DcMachine(ElectricMachine[DcParamsT, ExcitationCommandsT, FaultsT]):
    """The DC machine both benches share: the EMF and torque constants (eq. 3), folded."""

    def __init__(self, params: DcParamsT) -> None:
        super().__init__(params)
        reducer = params.reducer
        # evaluate() runs on every solver step: its constants, folded once
        self._k_emf = params.emf_v_per_rpm / reducer.ratio  # E per n_FR at unit flux
        #: free-turbine torque per armature ampere at unit flux (reducer losses in):
        #: E*I/w_G with E = k*flux*n_G, the generator torque is k*flux*I*30/pi
        self.torque_per_flux_a = params.emf_v_per_rpm / (
            RPM_TO_RAD_S * reducer.ratio * reducer.efficiency
        )
        self._r_a = params.armature_resistance_ohm
        self._natural = params.natural_cooling_share


class DcGenerator(DcMachine[DcGeneratorParams, DcGeneratorCommands, DcGeneratorFaults]):
    """States: exciter voltage, relative flux, reducer oil, bearing, load resistor degC."""

    state_names: ClassVar[tuple[str, ...]] = (*MACHINE_STATE_NAMES, "load_resistor_c")
    command_names: ClassVar[tuple[str, ...]] = ("excitation_control_v", "load_resistor_stages")
    #: every loading mode: the stages a controller (or operator) holds in circuit
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("load_resistor_stages", "load_resistor_stages"),
    )

    def __init__(self, params: DcGeneratorParams) -> None:
        super().__init__(params)
        self.commands = DcGeneratorCommands(load_resistor_stages=params.resistor_stages_at_start)
        self.faults = DcGeneratorFaults()
        self.resistor = params.resistor
        self._r_stage = params.resistor_stage_ohm
        self._stages_total = params.resistor_stages_total
        self._resistor_node = params.resistor.node()

    def load_resistance_ohm(self) -> float:
        """R_L = R_stage/stages (0.0 for an open circuit: no stage in)."""
        stages = min(max(self.commands.load_resistor_stages, 0), self._stages_total)
        return self._r_stage / stages if stages else 0.0

    def _armature(self, flux_rel: float, n_fr_rpm: float) -> tuple[float, float, float]:
        """(EMF V, armature current A, R_L ohm; 0 with the circuit open)."""
        emf = self._k_emf * flux_rel * n_fr_rpm
        r_load = self.load_resistance_ohm()
        current = emf / (r_load + self._r_a) if r_load > 0.0 else 0.0
        return emf, current, r_load

    def electromagnetic_torque_nm(self, flux_rel: float, n_fr_rpm: float) -> float:
        _, current, _ = self._armature(flux_rel, n_fr_rpm)
        return self.torque_per_flux_a * flux_rel * current

    def initial_state(self) -> list[float]:
        return [*super().initial_state(), self.resistor.coolant_c]

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """The machine's rates, the resistor's heating, the torque (written out: every
        solver step)."""
        self.excitation.evaluate(x, i, self.commands.excitation_control_v, dx)
        flux = x[i + 1]
        stages = self.commands.load_resistor_stages
        if stages > self._stages_total:
            stages = self._stages_total
        current = 0.0
        r_load = 0.0
        if stages > 0:
            r_load = self._r_stage / stages
            current = self._k_emf * flux * n_fr_rpm / (r_load + self._r_a)
        electromagnetic = self.torque_per_flux_a * flux * current
        faults = self.faults
        oil_cooling = self._natural if faults.oil_cooler_lost else 1.0
        friction = self.reducer_rates(x, i, electromagnetic, n_fr_rpm, dx, oil_cooling)
        cooling = self._natural if faults.resistor_fans_lost else 1.0
        heat_w = current * current * r_load
        dx[i + RESISTOR] = self._resistor_node.rate_cooled_c_per_s(x[i + RESISTOR], heat_w, cooling)
        return electromagnetic + friction

    def load_connected(self) -> bool:
        return self.commands.load_resistor_stages > 0

    def prepare_steady_load(self) -> None:
        if self.commands.load_resistor_stages <= 0:
            self.commands.load_resistor_stages = self.params.resistor_stages_at_start or 1

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        x = super().steady_state(n_fr_rpm, torque_nm)
        _, current, r_load = self._armature(x[1], n_fr_rpm)
        return [*x, self.resistor.steady_c(current * current * r_load)]

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        emf, current, r_load = self._armature(x[i + 1], n_fr_rpm)
        u_g = emf - self._r_a * current if r_load > 0.0 else emf  # open: the EMF
        return {
            **self.machine_measurements(x, i, n_fr_rpm),
            "armature_voltage_v": u_g,
            "armature_current_a": current,
            "electrical_power_kw": current * current * r_load / 1000.0,
            "armature_loss_kw": current * current * self._r_a / 1000.0,
            "load_resistance_ohm": r_load,
            "load_resistor_stages": float(self.commands.load_resistor_stages),
            "load_resistor_c": x[i + RESISTOR],
        }
