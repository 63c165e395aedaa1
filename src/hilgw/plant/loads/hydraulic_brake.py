"""Hydraulic brake (water dynamometer) with its hydroaccumulator, after the paper's Fig. 6.

Model (one lumped water ring, gauge pressures in kPa):

* Inlet and outlet electro-hydraulic valves: first-order lag with a rate limit, so the
  fill cannot change quickly (the paper's "inertia of control", §2.2.2).
* Water balance of the working chamber: d(fill)/dt = (Q_in - Q_out)/V with
  Q_in = Q_in,max * u_in * sqrt(p_inlet/p_nominal) and the rotor pumping the water out
  through the outlet valve, Q_out = Q_out,max * u_out * sqrt(fill) * n/n_ref (centrifugal
  head ~ fill * n^2). sqrt(fill) is made linear below fill = 0.01 so the equation stays
  well conditioned when the brake is nearly empty.
  In steady state the inlet valve sets the throughflow and the valve ratio the fill.
* Torque (Froude's law): M = k * n^2 * (e + (1 - e) * fill * c), with e the empty-brake
  windage share and c the cavitation factor, which falls linearly from 1 at the onset
  pressure to 0 at the collapse pressure; clipped by the envelope (max torque, max power);
  plus bearing and seal friction.
* Heat: the outlet water tends to T_in + P/(m_dot * c_p) with a thermal lag (about
  30 °C rise by design; the outlet limit is a protection matter). Boiling is not
  modelled: the outlet temperature saturates at 100 °C.
* Hydroaccumulator: an air cushion above the water (a hydropneumatic tank). Isothermal
  air, Boyle-Mariotte p*V_air = const for a given air mass: p_abs = p_set,abs * m *
  V_set/V_air with m the air mass relative to the mass that gives p_set at V_set. A
  make-up pump regulates the cushion volume (proportional level control), an air
  regulator the pressure: integral action on the air mass, but limited by its
  compressed-air supply (``air_supply_max_per_s``, about 1.5 m^3/min of free air for
  the 5 m^3 cushion at 400 kPa), which tops up what the water dissolves and leaks and
  cannot refill a cushion that the draining water expands. So when the supply pump
  stops (loss of the water supply) the brake's throughflow drains the tank and the
  cushion expands at nearly constant air mass: the pressure falls as 1/V_air (400 kPa
  at 5.2 m^3 to about 170 kPa when the tank is nearly empty, the 250 kPa alarm on the
  way). The tank's outlet has a float valve (the usual guard against blowing the
  cushion into the line): over the last ``float_valve_travel_m3`` of water it throttles
  the outlet, lumped as a line pressure that falls linearly with the water left, from
  the cushion's pressure to what the supply head gives (``supply_head_kpa``, gauge 0:
  an open tank at the brake's level); once dry it is shut and the brake is fed by the
  supply head alone. Below the cavitation onset pressure the brake cavitates (the
  cavitation factor above falls linearly to the collapse pressure) and its torque
  falls with it (a water brake needs a positive inlet head, paper §2.1): the low inlet
  pressure trip (150 kPa, the onset) comes seconds before the torque is lost, not
  after a runaway.
* Torque arm with a load cell: F = M/L. The bench measures torque as M = F*L and power as
  N = M*w from it, so :meth:`HydraulicBrake.measurements` reports ``torque_knm`` and
  ``n_g_kw`` from the load cell (equal to the true values while it is healthy).
* Faults (:class:`~hilgw.plant.faults.BrakeFaults`, ``brake.faults``): loss of the water
  supply, stuck inlet or outlet valve, cavitation (air ingress), an air leak of the
  accumulator and load-cell drift; see :mod:`hilgw.plant.faults` for their physics.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

from hilgw.errors import OperatingPointError
from hilgw.plant.faults import BrakeFaults
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice, coulomb_friction_nm
from hilgw.plant.loads.hydraulic_brake_params import (
    BrakeCommands,
    HydraulicBrakeParams,
)

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams

ATMOSPHERE_KPA = 101.325
WATER_DENSITY_KG_M3 = 998.0
WATER_CP_J_KG_K = 4186.0
LINEAR_FILL_BELOW = 0.01
SQRT_LINEAR_FILL_BELOW = math.sqrt(LINEAR_FILL_BELOW)
MIN_THROUGHFLOW_M3_S = 1e-3
BOILING_C = 100.0  # steam formation is not modelled: the outlet water never exceeds this


def sqrt_fill(fill: float) -> float:
    if fill >= LINEAR_FILL_BELOW:
        return math.sqrt(fill)
    return fill / SQRT_LINEAR_FILL_BELOW if fill > 0.0 else 0.0


class HydraulicBrake(LoadingDevice[BrakeCommands, BrakeFaults]):
    """States: valve positions, fill, outlet temperature, air volume and relative air mass."""

    state_names: ClassVar[tuple[str, ...]] = (
        "inlet_valve",
        "outlet_valve",
        "fill",
        "outlet_water_c",
        "air_volume_m3",
        "air_mass_rel",
    )
    command_names: ClassVar[tuple[str, ...]] = ("inlet_valve", "outlet_valve", "water_supply_on")
    #: loading mode ``valves``: the controller positions both valves itself
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("brake_inlet_valve_cmd", "inlet_valve"),
        ("brake_outlet_valve_cmd", "outlet_valve"),
    )

    def __init__(self, params: HydraulicBrakeParams) -> None:
        self.params = params
        self.commands = BrakeCommands()
        self.faults = BrakeFaults()
        acc = params.accumulator
        self._p_set_abs = acc.pressure_set_kpa + ATMOSPHERE_KPA
        self._max_torque_nm = params.max_torque_knm * 1000.0
        self._max_power_w = params.max_power_kw * 1000.0
        # constants of the hot path, folded once
        self._inlet_coef = params.inlet_flow_max_m3_s / math.sqrt(params.nominal_inlet_pressure_kpa)
        self._outlet_coef = params.outlet_flow_max_m3_s / params.reference_speed_rpm
        self._air_coef = self._p_set_abs * acc.air_volume_set_m3
        self._heat_coef = 1.0 / (WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K)
        self._acc_volume_m3 = acc.volume_m3
        self._float_travel_m3 = acc.float_valve_travel_m3
        self._supply_head_kpa = acc.supply_head_kpa
        self._air_supply_max_per_s = acc.air_supply_max_per_s
        self._cav_zero_kpa = params.cavitation_collapse_kpa
        self._cav_per_kpa = 1.0 / (params.cavitation_onset_kpa - params.cavitation_collapse_kpa)
        self._k = params.torque_coefficient_nm_per_rpm2
        self._empty_share = params.empty_torque_share
        self._fill_share = 1.0 - params.empty_torque_share
        # evaluate() and clamp() run on every solver step: the parameters they read,
        # folded into attributes (the parameters are frozen)
        self._valve_time_constant_s = params.valve_time_constant_s
        self._valve_rate_per_s = params.valve_rate_per_s
        self._working_volume_m3 = params.working_volume_m3
        self._thermal_time_constant_s = params.thermal_time_constant_s
        self._inlet_water_c = params.inlet_water_temperature_c
        self._friction_nm = params.friction_nm
        self._friction_smoothing_rpm = params.friction_smoothing_rpm
        self._level_gain = acc.level_gain_m3_s_per_m3
        self._air_volume_set_m3 = acc.air_volume_set_m3
        self._supply_flow_max_m3_s = acc.supply_flow_max_m3_s
        self._air_rate_divisor = self._p_set_abs * acc.air_regulator_time_constant_s
        self._min_air_volume_m3 = 0.01 * acc.volume_m3

    @property
    def inertia_kg_m2(self) -> float:
        return self.params.rotor_inertia_kg_m2

    @property
    def min_time_constant_s(self) -> float:
        p = self.params
        return min(p.valve_time_constant_s, p.thermal_time_constant_s)

    def initial_state(self) -> list[float]:
        p = self.params
        return [0.0, 0.0, 0.0, p.inlet_water_temperature_c, p.accumulator.air_volume_set_m3, 1.0]

    # -- algebraic relations shared by evaluate(), measurements() and steady_state() --

    def cushion_pressure_kpa(self, air_volume_m3: float, air_mass_rel: float) -> float:
        """Gauge pressure of the air cushion (isothermal: p*V_air = const per air mass)."""
        return air_mass_rel * self._air_coef / air_volume_m3 - ATMOSPHERE_KPA

    def line_pressure_kpa(self, cushion_kpa: float, air_volume_m3: float) -> float:
        """Gauge pressure at the brake inlet: the cushion's while the tank holds water above
        the float valve's travel, falling linearly with the water left to the supply head
        as the float valve closes, the supply head once the tank is dry."""
        water_m3 = self._acc_volume_m3 - air_volume_m3
        if water_m3 >= self._float_travel_m3:
            return cushion_kpa
        head = self._supply_head_kpa
        if water_m3 <= 0.0:
            return head
        return head + (cushion_kpa - head) * water_m3 / self._float_travel_m3

    def inlet_pressure_kpa(self, air_volume_m3: float, air_mass_rel: float) -> float:
        """Gauge pressure at the brake inlet for a cushion of this volume and air mass."""
        cushion = self.cushion_pressure_kpa(air_volume_m3, air_mass_rel)
        return self.line_pressure_kpa(cushion, air_volume_m3)

    def _algebra(
        self, x: list[float], i: int, n_rpm: float
    ) -> tuple[float, float, float, float, float, float, float]:
        """(inlet pressure kPa, Q_in, Q_out, cavitation factor, water torque N*m clipped by
        the envelope, and unclipped, cushion pressure kPa) at x[i:]: every algebraic
        relation of the brake."""
        v_air = x[i + 4]
        cushion = x[i + 5] * self._air_coef / v_air - ATMOSPHERE_KPA
        p_in = cushion
        water_m3 = self._acc_volume_m3 - v_air
        if water_m3 < self._float_travel_m3:  # the float valve throttles (rarely taken)
            p_in = self.line_pressure_kpa(cushion, v_air)
        q_in = self._inlet_coef * x[i] * math.sqrt(p_in) if p_in > 0.0 else 0.0
        fill = x[i + 2]
        q_out = self._outlet_coef * x[i + 1] * sqrt_fill(fill) * n_rpm
        share = (p_in - self.faults.cavitation_kpa - self._cav_zero_kpa) * self._cav_per_kpa
        cavitation = 1.0 if share >= 1.0 else (share if share > 0.0 else 0.0)
        e = self._empty_share
        unclipped = self._k * n_rpm * n_rpm * (e + (1.0 - e) * fill * cavitation)
        torque = unclipped if unclipped < self._max_torque_nm else self._max_torque_nm
        power = torque * n_rpm * RPM_TO_RAD_S
        if power > self._max_power_w:
            torque = self._max_power_w / (n_rpm * RPM_TO_RAD_S)
        return p_in, q_in, q_out, cavitation, torque, unclipped, cushion

    def _outlet_target_c(self, water_power_w: float, q_out: float) -> float:
        q = q_out if q_out > MIN_THROUGHFLOW_M3_S else MIN_THROUGHFLOW_M3_S
        target = self.params.inlet_water_temperature_c + water_power_w * self._heat_coef / q
        return target if target < BOILING_C else BOILING_C

    # -- LoadingDevice --

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the brake's torque loop reads this module's constants
        from hilgw.control.torque_loops import BrakeTorqueLoop

        return BrakeTorqueLoop(params, self)

    def fault_level(self, switch: str, severity: float) -> float:
        """Cavitation's severity s in 0..1 is s*(regulated pressure - collapse pressure):
        at s = 1 a brake at its regulated pressure has cavitated completely."""
        if switch == "cavitation_kpa":
            p = self.params
            return severity * (p.accumulator.pressure_set_kpa - p.cavitation_collapse_kpa)
        return severity

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """The rates and the absorbed torque.

        :meth:`_algebra`, :func:`~hilgw.plant.loads.base.first_order`,
        :meth:`_outlet_target_c`, :func:`sqrt_fill` and :func:`coulomb_friction_nm` are
        written out here, the same arithmetic in the same order: this runs on every solver
        step, where each call costs about as much as the arithmetic it wraps.
        """
        cmd = self.commands
        faults = self.faults
        # the algebra (_algebra)
        v_air = x[i + 4]
        cushion = x[i + 5] * self._air_coef / v_air - ATMOSPHERE_KPA
        p_in = cushion
        if self._acc_volume_m3 - v_air < self._float_travel_m3:  # the float valve throttles
            p_in = self.line_pressure_kpa(cushion, v_air)
        q_in = self._inlet_coef * x[i] * math.sqrt(p_in) if p_in > 0.0 else 0.0
        fill = x[i + 2]
        n = n_fr_rpm
        if fill >= LINEAR_FILL_BELOW:  # sqrt_fill
            root_fill = math.sqrt(fill)
        else:
            root_fill = fill / SQRT_LINEAR_FILL_BELOW if fill > 0.0 else 0.0
        q_out = self._outlet_coef * x[i + 1] * root_fill * n
        share = (p_in - faults.cavitation_kpa - self._cav_zero_kpa) * self._cav_per_kpa
        cavitation = 1.0 if share >= 1.0 else (share if share > 0.0 else 0.0)
        unclipped = self._k * n * n * (self._empty_share + self._fill_share * fill * cavitation)
        torque = unclipped if unclipped < self._max_torque_nm else self._max_torque_nm
        if torque * n * RPM_TO_RAD_S > self._max_power_w:
            torque = self._max_power_w / (n * RPM_TO_RAD_S)

        # valves: first-order lags with a rate limit (first_order)
        t_valve = self._valve_time_constant_s
        r_valve = self._valve_rate_per_s
        if faults.inlet_valve_stuck:
            dx[i] = 0.0
        else:
            rate = (cmd.inlet_valve - x[i]) / t_valve
            dx[i] = r_valve if rate > r_valve else (-r_valve if rate < -r_valve else rate)
        if faults.outlet_valve_stuck:
            dx[i + 1] = 0.0
        else:
            rate = (cmd.outlet_valve - x[i + 1]) / t_valve
            dx[i + 1] = r_valve if rate > r_valve else (-r_valve if rate < -r_valve else rate)
        dfill = (q_in - q_out) / self._working_volume_m3
        if (fill >= 1.0 and dfill > 0.0) or (fill <= 0.0 and dfill < 0.0):
            dfill = 0.0
        dx[i + 2] = dfill

        # outlet water temperature (_outlet_target_c)
        water_power_w = torque * n * RPM_TO_RAD_S
        q = q_out if q_out > MIN_THROUGHFLOW_M3_S else MIN_THROUGHFLOW_M3_S
        target_c = self._inlet_water_c + water_power_w * self._heat_coef / q
        if target_c > BOILING_C:
            target_c = BOILING_C
        dx[i + 3] = (target_c - x[i + 3]) / self._thermal_time_constant_s

        # hydroaccumulator: make-up pump on the cushion volume, air regulator on the mass
        supply = 0.0
        if cmd.water_supply_on and not faults.water_supply_lost:
            supply = self._level_gain * (v_air - self._air_volume_set_m3)
            if supply < 0.0:
                supply = 0.0
            if self._supply_flow_max_m3_s < supply:
                supply = self._supply_flow_max_m3_s
        # the brake draws on the tank (dry: on the supply head; clamp() holds V_air there)
        dx[i + 4] = q_in - supply
        air_rate = (self._p_set_abs - cushion - ATMOSPHERE_KPA) / self._air_rate_divisor
        limit = self._air_supply_max_per_s  # the compressed-air supply's capacity
        air_rate = air_rate if air_rate < limit else limit
        if faults.air_leak_per_s:
            air_rate -= faults.air_leak_per_s * x[i + 5]
        dx[i + 5] = air_rate

        # bearing and seal friction (coulomb_friction_nm)
        smoothing = self._friction_smoothing_rpm
        if n >= smoothing:
            return torque + self._friction_nm
        return torque + (self._friction_nm * n / smoothing if n > 0.0 else 0.0)

    def clamp(self, x: list[float], i: int) -> None:
        # valves and fill into [0, 1], the loop over the three written out (every step)
        v = x[i]
        if v < 0.0:
            x[i] = 0.0
        elif v > 1.0:
            x[i] = 1.0
        v = x[i + 1]
        if v < 0.0:
            x[i + 1] = 0.0
        elif v > 1.0:
            x[i + 1] = 1.0
        v = x[i + 2]
        if v < 0.0:
            x[i + 2] = 0.0
        elif v > 1.0:
            x[i + 2] = 1.0
        v = x[i + 4]
        if v < self._min_air_volume_m3:
            x[i + 4] = self._min_air_volume_m3
        elif v > self._acc_volume_m3:
            x[i + 4] = self._acc_volume_m3
        if x[i + 5] < 1e-6:
            x[i + 5] = 1e-6

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        p = self.params
        p_in, q_in, q_out, cav, water_torque, unclipped, cushion = self._algebra(x, i, n_fr_rpm)
        torque = water_torque + coulomb_friction_nm(
            p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm
        )
        offset_kn = self.faults.load_cell_offset_kn
        measured_nm = torque + offset_kn * 1000.0 * p.torque_arm_m  # M = F*L, F drifting
        return {
            "brake_fill": x[i + 2],
            "inlet_valve_pos": x[i],
            "outlet_valve_pos": x[i + 1],
            "inlet_pressure_kpa": p_in,
            "accumulator_pressure_kpa": cushion,
            "water_flow_kg_s": q_out * WATER_DENSITY_KG_M3,
            "inlet_flow_kg_s": q_in * WATER_DENSITY_KG_M3,
            "inlet_water_c": p.inlet_water_temperature_c,
            "outlet_water_c": x[i + 3],
            "cavitation_factor": cav,
            "accumulator_air_m3": x[i + 4],
            "load_cell_force_kn": torque / p.torque_arm_m / 1000.0 + offset_kn,
            "torque_knm": measured_nm / 1000.0,
            "n_g_kw": measured_nm * n_fr_rpm * RPM_TO_RAD_S / 1000.0,
            "envelope_exceeded": float(n_fr_rpm > p.max_speed_rpm or unclipped > water_torque),
        }

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        p = self.params
        acc = p.accumulator
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("a brake absorbs no torque at standstill")
            self.commands.inlet_valve = self.commands.outlet_valve = 0.0
            return self.initial_state()
        friction = coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)
        water_torque = torque_nm - friction
        full_n2 = p.torque_coefficient_nm_per_rpm2 * n_fr_rpm * n_fr_rpm
        e = p.empty_torque_share
        omega = n_fr_rpm * RPM_TO_RAD_S
        capacity = min(full_n2, self._max_torque_nm, self._max_power_w / omega)
        if water_torque > capacity * (1.0 + 1e-9):
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm exceeds the brake's "
                f"capacity of {(capacity + friction) / 1000:.2f} kN*m there"
            )
        if water_torque < e * full_n2:
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm is below the empty "
                f"brake's windage of {(e * full_n2 + friction) / 1000:.2f} kN*m"
            )
        fill = min((water_torque / full_n2 - e) / (1.0 - e), 1.0)
        p_in = acc.pressure_set_kpa
        pressure_root = math.sqrt(p_in / p.nominal_inlet_pressure_kpa)
        water_power_w = water_torque * omega
        q = water_power_w / (WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K * p.design_temperature_rise_c)
        u_in = min(max(q / (p.inlet_flow_max_m3_s * pressure_root), p.min_inlet_opening), 1.0)
        q = u_in * p.inlet_flow_max_m3_s * pressure_root
        u_out = q / (p.outlet_flow_max_m3_s * sqrt_fill(fill) * n_fr_rpm / p.reference_speed_rpm)
        if u_out > 1.0:
            raise OperatingPointError(
                f"the outlet valve cannot pass {q:.3f} m3/s at fill {fill:.2f} "
                f"and {n_fr_rpm:.0f} rpm"
            )
        air_volume = acc.air_volume_set_m3 + q / acc.level_gain_m3_s_per_m3
        if air_volume >= acc.volume_m3:
            raise OperatingPointError("the make-up pump cannot keep the hydroaccumulator filled")
        self.commands.inlet_valve = u_in
        self.commands.outlet_valve = u_out
        t_out = self._outlet_target_c(water_power_w, q)
        return [u_in, u_out, fill, t_out, air_volume, air_volume / acc.air_volume_set_m3]
