"""Water pumps in parallel behind a speed reducer, throttled by a control valve, on a
recycled water supply: the paper's pump scheme (§2.2.1, Fig. 5).

The paper gives the scheme, not its equations: "a water pump or a set of them with
parallel connection", "parallel connection increases the flow rate", "a control valve is
used as a control device, for example, with control from an electric drive"; with
several pumps "it is possible to vary either their connection, or to adjust the
characteristics of the pipeline" with the valve; and a recycled water supply system,
"it takes some time to cool the water that has absorbed heat when overcoming the
hydraulic resistance of the line". The relations below are the standard ones
of centrifugal pumps (e.g. Gülich, *Centrifugal Pumps*, ch. 3-6; Karassik, *Pump
Handbook*, §2), with the readings the paper leaves open stated where they are chosen.

* Speed reducer: n_pump = n_FR/i, the shaft torque referred to the free turbine is
  M = N_p * M_pump/(i * eta_red) + friction (bearings, seals, gear churning).
* Pump curve with the affinity laws (Q ~ n, H ~ n^2, P ~ n^3): one pump gives
  H = c * (H0 * r^2 - k * Q_pump^2), r = n_pump/n0, with c the cavitation factor below.
  N_p pumps in parallel share the header's flow, Q_pump = Q/N_p, so the set's curve is
  H = c * (H0 * r^2 - k * (Q/N_p)^2): switching a pump in raises the flow the system
  curve lets through (the paper's "parallel connection increases the flow rate").
* Efficiency: the parabola through the origin with its maximum eta_max at the best
  efficiency point, eta = eta_max * q * (2 - q), q = Q_pump/(Q_bep * r) (the best point
  moves with the affinity law). The hydraulic power is rho*g*Q_pump*H, so the shaft
  torque of one pump, M_pump = rho*g*Q_pump*H/(eta*w_pump), is
  M_pump = rho*g*Q_bep*H/(eta_max*(2 - q)*w0): finite at shut-off (about 60 % of the
  best point's power there, as radial pumps of low specific speed have) and, with
  H0 > 4*k*Q_bep^2 (checked), rising with the flow, so opening the valve raises the
  torque up to the curve's end. Beyond the runout flow (q = 1.5 by default) the
  parabola is no pump's: the efficiency is held at its runout value there, the torque
  falls with the head, and the static mode refuses such points.
* System curve: the header discharges over the cooling tower, a static head H_st above
  the basin, through the pipe (K_pipe*Q^2) and the control valve in parallel with a
  fixed minimum-flow bypass (the recirculation line that keeps a pump above its
  minimum continuous flow, API 610 §6.1.15): H_sys = H_st + (K_pipe + 1/C^2)*Q^2 with
  C = C_valve(u) + C_bypass the two branches' conductances (Q = C*sqrt(dH)). The valve
  is equal-percentage (the usual characteristic of a throttling valve in a pumped loop:
  the installed gain stays even over the travel), in the tight-closing form
  C_valve = C_open*(R^u - 1)/(R - 1), rangeability R, 0 at u = 0, C_open at u = 1.
* The water column: the line (length L, bore area A) is rigid and the water
  incompressible, so its inertia gives the flow its own dynamics,
  (L/(g*A)) * dQ/dt = H_pump(Q) - H_sys(Q), a lag of 0.02-0.3 s; non-return valves at
  the pump discharges keep Q >= 0.
* Valve actuator: electric, a first-order lag with the stroke rate limit of its motor.
* Cavitation: NPSH_required = NPSH_bep*(s*r^2 + (1 - s)*(Q_pump/Q_bep)^2) (~ n^2 by
  the affinity law, rising with the flow; s its shut-off share), the margin is
  NPSH_available - NPSH_required (:mod:`hilgw.plant.loads.recycled_water`). Below a zero
  margin the head breaks down (NPSH3 is the 3 % head-drop point: a pump with no margin
  left is already losing head); c falls linearly from 1 at zero margin to 0 at
  ``cavitation_collapse_m`` below it, and the torque with the head.
* Heat: all of the pumps' shaft power goes into the water (the head the valve throttles
  and the pumps' own losses); the reducer's losses go to its oil, not the water.
  The basin's heat balance, the tower and the suction head are the recycled water
  supply's (:mod:`hilgw.plant.loads.recycled_water`).
* Faults (:class:`PumpFaults`): the cooling tower lost (G = 0: the basin heats at P/C
  without limit), a low basin level (the suction head falls by ``basin_level_loss_m``,
  the margin with it: cavitation) and the valve actuator stuck.

Which pumps are in service is a setting (the paper's varied connection): a pump switched
out is isolated and uncoupled from the reducer, so it neither pumps nor loads the shaft;
its rotor's inertia is still counted (the shaft's inertia is one number). A changeover
goes through the pump's discharge valve, which strokes over ``changeover_time_s``: the
set's engaged count N_p moves continuously at 1/changeover_time_s toward the setting (a
pump half isolated counts as half a pump in Q/N_p: a lumped reading of a throttled
parallel branch), so switching a pump under load is a ramp of the load, not a step the
control valve could not catch. Between none and one pump it is the coupling's, at once
(N_p is 0 or in [1, pump_count]). The torque loop works with the valve only.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar, NamedTuple

from hilgw.errors import OperatingPointError
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice, coulomb_friction_nm
from hilgw.plant.loads.recycled_water import (
    ANTOINE_A,
    ANTOINE_B_C,
    ANTOINE_C_C,
    BOILING_C,
    GRAVITY_M_S2,
    PA_PER_M,
    PA_PER_MMHG,
    WATER_CP_J_KG_K,
    WATER_DENSITY_KG_M3,
    vapour_pressure_pa,
)
from hilgw.plant.loads.water_pump_params import (
    PumpCommands,
    PumpFaults,
    WaterPumpParams,
)

if TYPE_CHECKING:
    from hilgw.control.torque_loops import TorqueLoop
    from hilgw.control.torque_loops_params import TorqueLoopParams

MIN_SPEED_REL = 1e-3  # below it the pumps stand: no best point to refer the flow to
MIN_RETURN_FLOW_M3_S = 1e-3
M_PER_MMHG = PA_PER_MMHG / PA_PER_M  # Antoine in metres of water (the hot path's)


class PumpPoint(NamedTuple):
    """Every algebraic quantity of the scheme at one state (measurements, static mode)."""

    pumps: float  # engaged
    speed_rel: float
    flow_per_pump_m3_s: float
    npsh_available_m: float
    npsh_required_m: float
    cavitation: float
    head_m: float
    pump_torque_nm: float  # one pump, on its own shaft
    shaft_power_w: float  # all pumps: the heat into the water
    system_head_m: float


class WaterPumpSet(LoadingDevice[PumpCommands, PumpFaults]):
    """States: valve position, the header's flow (m^3/s), the basin's temperature (°C) and
    the pumps engaged (0, or 1 to pump_count: a pump changing over counts in part)."""

    state_names: ClassVar[tuple[str, ...]] = (
        "pump_valve",
        "pump_flow_m3_s",
        "basin_water_c",
        "pumps_engaged",
    )
    command_names: ClassVar[tuple[str, ...]] = ("valve", "pumps_in_service")
    #: loading mode ``valves``: the controller positions the control valve itself
    direct_commands: ClassVar[tuple[tuple[str, str], ...]] = (("pump_valve_cmd", "valve"),)
    #: every loading mode: the pumps switched into the parallel set
    setting_commands: ClassVar[tuple[tuple[str, str], ...]] = (
        ("pumps_in_service_cmd", "pumps_in_service"),
    )

    def __init__(self, params: WaterPumpParams) -> None:
        self.params = params
        self.commands = PumpCommands(pumps_in_service=params.pumps_in_service)
        self.faults = PumpFaults()
        pump, valve, line, water = params.pump, params.valve, params.line, params.water
        # constants of the hot path, folded once (the parameters are frozen)
        self._count = params.pump_count
        self._r_per_rpm = 1.0 / (params.reducer.ratio * pump.rated_speed_rpm)
        self._h0 = pump.shutoff_head_m
        self._k = pump.head_coefficient_s2_per_m5
        self._q_bep = pump.bep_flow_m3_s
        self._omega0 = pump.rated_speed_rpm * RPM_TO_RAD_S
        #: one pump's torque per metre of head at (2 - q) = 1
        self._torque_per_m = PA_PER_M * pump.bep_flow_m3_s / (pump.best_efficiency * self._omega0)
        self._min_lever = 2.0 - pump.runout_flow_share  # (2 - q) at the runout flow
        self._runout = pump.runout_flow_share
        self._to_ft = 1.0 / (params.reducer.ratio * params.reducer.efficiency)
        self._npshr_speed = pump.npsh_required_bep_m * pump.npsh_required_shutoff_share
        self._npshr_flow = (
            pump.npsh_required_bep_m * (1.0 - pump.npsh_required_shutoff_share) / self._q_bep**2
        )
        self._suction_static_m = water.atmosphere_kpa * 1000.0 / PA_PER_M + water.basin_level_m
        self._k_suction = water.suction_resistance_s2_per_m5
        self._per_collapse_m = 1.0 / params.cavitation_collapse_m
        self._log_r = math.log(valve.rangeability)
        self._c_scale = valve.flow_coefficient_open / (valve.rangeability - 1.0)
        self._c_bypass = line.bypass_flow_coefficient
        self._k_pipe = line.pipe_resistance_s2_per_m5
        self._h_static = line.static_head_m
        self._inertance_s2_per_m2 = line.length_m / (GRAVITY_M_S2 * line.area_m2)
        self._valve_time_constant_s = valve.time_constant_s
        self._valve_rate_per_s = valve.rate_per_s
        basin = water.basin
        self._heat_capacity = basin.heat_capacity_j_per_k
        self._conductance = basin.conductance_w_per_k
        self._coolant_c = basin.coolant_c
        self._friction_nm = params.friction_nm
        self._friction_smoothing_rpm = params.friction_smoothing_rpm
        self._changeover_per_s = 1.0 / params.changeover_time_s
        #: the engaged count the last :meth:`evaluate` saw (the loop's feedforward reads it)
        self.engaged = float(params.pumps_in_service)

    # -- the algebra shared by evaluate(), measurements(), steady_state() and the loop --

    def pumps(self) -> int:
        """The pumps in service (the setting), held to what is installed."""
        n = self.commands.pumps_in_service
        return 0 if n < 0 else (self._count if n > self._count else n)

    def system_resistance_s2_per_m5(self, valve: float) -> float:
        """K_pipe + 1/C^2 at valve position ``valve`` (equal-percentage valve and bypass)."""
        conductance = self._c_scale * (math.exp(valve * self._log_r) - 1.0) + self._c_bypass
        return self._k_pipe + 1.0 / (conductance * conductance)

    def point(self, x: list[float], i: int, n_fr_rpm: float) -> PumpPoint:
        """The scheme's algebra at the state ``x[i:]`` (written out again in evaluate)."""
        n_p = x[i + 3]
        r = n_fr_rpm * self._r_per_rpm
        flow = x[i + 1]
        q_pump = flow / n_p if n_p > 0.0 else 0.0
        p_v_m = vapour_pressure_pa(x[i + 2]) / PA_PER_M
        npsha = (
            self._suction_static_m
            - self.faults.basin_level_loss_m
            - self._k_suction * q_pump * q_pump
            - p_v_m
        )
        npshr = self._npshr_speed * r * r + self._npshr_flow * q_pump * q_pump
        cav = 1.0 + (npsha - npshr) * self._per_collapse_m
        cav = 1.0 if cav > 1.0 else (cav if cav > 0.0 else 0.0)
        head = cav * (self._h0 * r * r - self._k * q_pump * q_pump) if n_p > 0.0 else 0.0
        torque = 0.0
        if head > 0.0 and r > MIN_SPEED_REL:
            lever = 2.0 - q_pump / (self._q_bep * r)
            lever = lever if lever > self._min_lever else self._min_lever
            torque = self._torque_per_m * head / lever
        power = n_p * torque * self._omega0 * r
        system = self._h_static + self.system_resistance_s2_per_m5(x[i]) * flow * flow
        return PumpPoint(n_p, r, q_pump, npsha, npshr, cav, head, torque, power, system)

    def flow_time_constant_s(self, pumps: int, valve: float, speed_rel: float) -> float:
        """The water column's time constant about the steady flow (no cavitation):
        (L/(g*A)) / (2*(k/N^2 + K_sys)*Q)."""
        resistance = self._k / (pumps * pumps) + self.system_resistance_s2_per_m5(valve)
        drive_m = self._h0 * speed_rel * speed_rel - self._h_static
        if drive_m <= 0.0:
            return math.inf
        flow = math.sqrt(drive_m / resistance)
        return self._inertance_s2_per_m2 / (2.0 * resistance * flow)

    def flow_for_torque(self, pump_torque_nm: float, speed_rel: float, cavitation: float) -> float:
        """q = Q_pump/(Q_bep*r) at which one pump takes ``pump_torque_nm`` (negative: less
        than its shut-off torque). Solves M = M' * c * r^2 * (H0 - a*q^2)/(2 - q) for the
        root in [0, 2): a*q^2 - K*q + 2*K - H0 = 0, K = M/(M'*c*r^2), a = k*Q_bep^2."""
        a = self._k * self._q_bep * self._q_bep
        scale = self._torque_per_m * cavitation * speed_rel * speed_rel
        if scale <= 0.0:
            return 2.0
        demand_m = pump_torque_nm / scale
        discriminant = demand_m * demand_m - 4.0 * a * (2.0 * demand_m - self._h0)
        return (demand_m - math.sqrt(discriminant)) / (2.0 * a)

    def valve_for_flow(
        self, q_rel: float, speed_rel: float, pumps: float, cavitation: float
    ) -> float:
        """The valve position (unclamped: below 0 the bypass alone passes more, above 1 the
        open valve passes less) at which the system curve passes the pumps' flow
        Q = N_p*Q_bep*r*q_rel at their head."""
        q_pump = q_rel * self._q_bep * speed_rel
        flow = pumps * q_pump
        head = cavitation * (self._h0 * speed_rel * speed_rel - self._k * q_pump * q_pump)
        if flow <= 0.0 or head <= self._h_static:
            return -1.0
        rest = (head - self._h_static) / (flow * flow) - self._k_pipe
        if rest <= 0.0:
            return 2.0
        c_valve = 1.0 / math.sqrt(rest) - self._c_bypass
        if c_valve <= 0.0:
            return -1.0
        return math.log(1.0 + c_valve / self._c_scale) / self._log_r

    def valve_for_torque(self, n_fr_rpm: float, torque_nm: float) -> float:
        """The static inverse the torque loop's feedforward uses: the valve position that
        absorbs ``torque_nm`` (with friction) at ``n_fr_rpm`` with the pumps engaged now,
        no cavitation, in [0, 1].

        :meth:`flow_for_torque` and :meth:`valve_for_flow` written out (c = 1): the loop
        runs this on every solver step."""
        n_p = self.engaged
        r = n_fr_rpm * self._r_per_rpm
        if n_p <= 0.0 or r <= MIN_SPEED_REL:
            return 0.0
        pump_torque = (torque_nm - self._friction_nm) / (self._to_ft * n_p)
        a = self._k * self._q_bep * self._q_bep
        demand_m = pump_torque / (self._torque_per_m * r * r)
        discriminant = demand_m * demand_m - 4.0 * a * (2.0 * demand_m - self._h0)
        q_rel = (demand_m - math.sqrt(discriminant)) / (2.0 * a)
        if q_rel <= 0.0:
            return 0.0
        q_pump = q_rel * self._q_bep * r
        flow = n_p * q_pump
        head = self._h0 * r * r - self._k * q_pump * q_pump
        if head <= self._h_static:
            return 0.0
        rest = (head - self._h_static) / (flow * flow) - self._k_pipe
        if rest <= 0.0:
            return 1.0
        c_valve = 1.0 / math.sqrt(rest) - self._c_bypass
        if c_valve <= 0.0:
            return 0.0
        u = math.log(1.0 + c_valve / self._c_scale) / self._log_r
        return 1.0 if u > 1.0 else u

    # -- LoadingDevice --

    def torque_loop(self, params: TorqueLoopParams) -> TorqueLoop:
        # imported here: the pump loop imports this module
        from hilgw.control.pump_loop import PumpTorqueLoop

        return PumpTorqueLoop(params, self)

    def fault_level(self, switch: str, severity: float) -> float:
        """A low basin's severity s in 0..1 is s * basin_depth_m of level lost."""
        if switch == "basin_level_loss_m":
            return severity * self.params.water.basin_depth_m
        return severity

    @property
    def inertia_kg_m2(self) -> float:
        p = self.params
        return (
            p.reducer_inertia_kg_m2 + p.pump_count * p.pump.rotor_inertia_kg_m2 / p.reducer.ratio**2
        )

    @property
    def min_time_constant_s(self) -> float:
        """The valve actuator's lag or the water column's fastest (any pumps in service,
        any opening, up to the overspeed limit), whichever is smaller."""
        p = self.params
        r_max = p.max_pump_speed_rpm / p.pump.rated_speed_rpm
        flow_s = min(
            self.flow_time_constant_s(n, u / 20.0, r_max)
            for n in range(1, p.pump_count + 1)
            for u in range(21)
        )
        return min(p.valve.time_constant_s, flow_s)

    def initial_state(self) -> list[float]:
        return [0.0, 0.0, self._coolant_c, float(self.pumps())]

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        """The rates and the absorbed torque: :meth:`point` written out (this runs on every
        solver step, where each call costs about as much as the arithmetic it wraps)."""
        cmd = self.commands
        faults = self.faults
        service = cmd.pumps_in_service
        service = 0 if service < 0 else (self._count if service > self._count else service)
        n_p = x[i + 3]  # engaged: 0, or in [1, pump_count] (clamp)
        self.engaged = n_p
        r = n_fr_rpm * self._r_per_rpm
        valve = x[i]
        flow = x[i + 1]
        basin_c = x[i + 2]
        conductance = self._c_scale * (math.exp(valve * self._log_r) - 1.0) + self._c_bypass
        system_m = self._h_static + (self._k_pipe + 1.0 / (conductance * conductance)) * flow * flow
        torque = 0.0
        head = 0.0
        if n_p > 0.0:
            q_pump = flow / n_p
            q2 = q_pump * q_pump
            p_v_m = M_PER_MMHG * 10.0 ** (ANTOINE_A - ANTOINE_B_C / (ANTOINE_C_C + basin_c))
            margin = (
                self._suction_static_m
                - faults.basin_level_loss_m
                - self._k_suction * q2
                - p_v_m
                - self._npshr_speed * r * r
                - self._npshr_flow * q2
            )
            cav = 1.0 + margin * self._per_collapse_m
            cav = 1.0 if cav > 1.0 else (cav if cav > 0.0 else 0.0)
            head = cav * (self._h0 * r * r - self._k * q2)
            if head > 0.0 and r > MIN_SPEED_REL:
                lever = 2.0 - q_pump / (self._q_bep * r)
                lever = lever if lever > self._min_lever else self._min_lever
                torque = self._torque_per_m * head / lever

        # the valve actuator: first-order lag with the motor's stroke rate
        if faults.valve_stuck:
            dx[i] = 0.0
        else:
            target = cmd.valve
            target = 0.0 if target < 0.0 else (1.0 if target > 1.0 else target)
            rate = (target - valve) / self._valve_time_constant_s
            limit = self._valve_rate_per_s
            dx[i] = limit if rate > limit else (-limit if rate < -limit else rate)
        # the changeover: the set's engaged count ramps toward the setting
        gap = service - n_p
        rate = self._changeover_per_s
        dx[i + 3] = rate if gap > rate else (-rate if gap < -rate else gap)
        # the water column (non-return valves: no reverse flow)
        dflow = (head - system_m) / self._inertance_s2_per_m2
        dx[i + 1] = 0.0 if (flow <= 0.0 and dflow < 0.0) else dflow
        # the basin: the pumps' shaft power in, the tower's heat rejection out
        power_w = n_p * torque * self._omega0 * r
        if not faults.cooling_tower_lost:
            power_w -= self._conductance * (basin_c - self._coolant_c)
        dx[i + 2] = power_w / self._heat_capacity

        # the set's torque on the free turbine plus friction (coulomb_friction_nm)
        shaft = n_p * torque * self._to_ft
        smoothing = self._friction_smoothing_rpm
        if n_fr_rpm >= smoothing:
            return shaft + self._friction_nm
        return shaft + (self._friction_nm * n_fr_rpm / smoothing if n_fr_rpm > 0.0 else 0.0)

    def clamp(self, x: list[float], i: int) -> None:
        """Also: the engaged count is 0 with no pump in service and at least one with any
        (the first and last pump's coupling is immediate), at most the setting's side."""
        target = self.pumps()
        engaged = x[i + 3]
        if target == 0:
            x[i + 3] = 0.0
        elif engaged < 1.0:
            x[i + 3] = 1.0
        elif engaged > self._count:
            x[i + 3] = float(self._count)
        v = x[i]
        x[i] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
        if x[i + 1] < 0.0:
            x[i + 1] = 0.0
        if x[i + 2] > BOILING_C:
            x[i + 2] = BOILING_C

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        p = self.params
        water = p.water
        pt = self.point(x, i, n_fr_rpm)
        flow = x[i + 1]
        basin_c = x[i + 2]
        suction_kpa = water.suction_pressure_kpa(
            pt.flow_per_pump_m3_s, self.faults.basin_level_loss_m
        )
        return_c = water.return_c(basin_c, pt.shaft_power_w, max(flow, MIN_RETURN_FLOW_M3_S))
        cooling_w = (
            0.0
            if self.faults.cooling_tower_lost
            else (self._conductance * (basin_c - self._coolant_c))
        )
        tower_out_c = return_c - cooling_w / (
            WATER_DENSITY_KG_M3 * WATER_CP_J_KG_K * max(flow, MIN_RETURN_FLOW_M3_S)
        )
        return {
            "pump_speed_rpm": pt.speed_rel * p.pump.rated_speed_rpm,
            "pump_valve_pos": x[i],
            "pump_valve_cmd": self.commands.valve,
            "pump_flow_m3_s": flow,
            "pump_flow_kg_s": flow * WATER_DENSITY_KG_M3,
            "flow_per_pump_m3_s": pt.flow_per_pump_m3_s,
            "pump_head_m": pt.head_m,
            "suction_pressure_kpa": suction_kpa,
            "discharge_pressure_kpa": suction_kpa + pt.head_m * PA_PER_M / 1000.0,
            "basin_water_c": basin_c,
            "supply_water_c": basin_c,
            "return_water_c": return_c,
            "tower_outlet_water_c": tower_out_c,
            "vapour_pressure_kpa": vapour_pressure_pa(basin_c) / 1000.0,
            "npsh_available_m": pt.npsh_available_m,
            "npsh_required_m": pt.npsh_required_m,
            "cavitation_margin_m": pt.npsh_available_m - pt.npsh_required_m,
            "cavitation_factor": pt.cavitation,
            "hydraulic_power_kw": PA_PER_M * flow * pt.head_m / 1000.0,
            "pump_shaft_power_kw": pt.shaft_power_w / 1000.0,
            "pumps_in_service": float(self.pumps()),
            "pumps_engaged": pt.pumps,
            "envelope_exceeded": float(
                pt.speed_rel * p.pump.rated_speed_rpm > p.max_pump_speed_rpm
            ),
        }

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        p = self.params
        if n_fr_rpm <= 0.0:
            if torque_nm > 0.0:
                raise OperatingPointError("pumps absorb no torque at standstill")
            self.commands.valve = 0.0
            return self.initial_state()
        n_p = self.pumps()
        if n_p == 0:
            raise OperatingPointError("no pump is in service")
        friction = coulomb_friction_nm(p.friction_nm, n_fr_rpm, p.friction_smoothing_rpm)
        pumps_ft_nm = torque_nm - friction
        power_w = pumps_ft_nm * n_fr_rpm * RPM_TO_RAD_S * p.reducer.efficiency
        if self.faults.cooling_tower_lost and power_w > 0.0:
            raise OperatingPointError("without the cooling tower the basin has no steady state")
        basin_c = p.water.basin.steady_c(power_w)
        if basin_c >= BOILING_C:
            raise OperatingPointError(f"the basin would boil at {power_w / 1e6:.1f} MW")
        r = n_fr_rpm * self._r_per_rpm
        pump_torque = pumps_ft_nm / (self._to_ft * n_p)
        cav = 1.0
        q_rel = self.flow_for_torque(pump_torque, r, cav)
        converged = False
        for _ in range(60):  # cavitation depends on the flow it sets: fixed point from c = 1
            if not 0.0 < q_rel < self._runout:
                break
            x = [0.0, q_rel * self._q_bep * r * n_p, basin_c, float(n_p)]
            new_cav = self.point(x, 0, n_fr_rpm).cavitation
            if abs(new_cav - cav) < 1e-12:
                converged = True
                break
            cav = new_cav
            q_rel = self.flow_for_torque(pump_torque, r, cav)
        if q_rel <= 0.0:
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm is below what {n_p} "
                "pumps absorb at shut-off"
            )
        if not converged or cav <= 0.0 or q_rel >= self._runout:
            raise OperatingPointError(
                f"{n_p} pumps cannot absorb {torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm "
                "(beyond their runout flow, or cavitating without a steady state)"
            )
        valve = self.valve_for_flow(q_rel, r, n_p, cav)
        if valve < 0.0:
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm is below what {n_p} "
                "pumps absorb with the valve shut (the bypass's minimum flow)"
            )
        if valve > 1.0:
            raise OperatingPointError(
                f"{torque_nm / 1000:.2f} kN*m at {n_fr_rpm:.0f} rpm needs more than the "
                f"open valve passes with {n_p} pumps"
            )
        self.commands.valve = valve
        self.engaged = float(n_p)
        return [valve, q_rel * self._q_bep * r * n_p, basin_c, float(n_p)]
