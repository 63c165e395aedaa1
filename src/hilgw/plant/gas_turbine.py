"""The two-shaft gas turbine of the paper, eq. 7 (bench) and eq. 8 (field unit).

Gas generator (both models)::

    dA_DI/dt = (A_DIZ - A_DI)/T_DI           A_DIZ: commanded gas-regulator angle
    G_FS = f1(A_DI);   dG_F/dt = (G_FS - G_F)/T_GF
    n_TS = f2(G_F);    dn_T/dt = (n_TS - n_T)/T_NT
    N_E  = f3(n_T)                           available free-turbine power

f2 and f3 are corrected (ISO) characteristics, applied through the similarity relations of
:mod:`hilgw.plant.ambient`; f1 is the fuel metering valve, which does not see the ambient.

Large-signal behaviour (start-up, run-down, fuel cut). The paper's model is a small-signal
model around operating points (its Table 1 and Table 2 modes, identified from step
tests): f2 passes through (0, 0), so fuel at standstill would spin the rotor up along
T_NT, and N_E = f3(n_T) follows the rotor, so a fuel cut would leave the free turbine its
power for seconds. :class:`LargeSignalParams` adds what a real engine does outside that
range, each term vanishing where eq. 7 was identified, so eq. 7 is unchanged there:

* Combustion. A flame exists only once lit (igniter on, fuel at least the light-off fuel,
  n_T inside the light-off window) and goes out below the lean blow-out fuel ratio, below
  the minimum flame speed, or on a ``flame_out`` fault; it never relights by itself. The
  free turbine's power is N_E = f3(n_T)*phi with a combustion factor phi of the fuel
  ratio rho = G_F/G_ss(n_T), G_ss the fuel the gas generator needs to run steadily at its
  speed (f2 inverted): phi = 1 for rho >= ``combustion_full_ratio`` (steady states and
  every governed transient and identification step, rho > 0.77 on the synthetic step
  tests), falling linearly to 0 at ``combustion_zero_ratio``. Reading: the free turbine
  gets what the gas-generator turbine leaves of the combustion's heat; with less fuel than
  the speed needs, the gas temperature and with it the free turbine's share drop first
  (Saravanamuttoo, Rogers & Cohen, Gas Turbine Theory, on the off-design matching of
  free-turbine engines: the gas-generator turbine's work is fixed by its compressor).
  phi follows G_F, which follows the shut-off valve within T_GF, so a fuel cut takes the
  power away in about 0.1 s, not with the rotor lag.
* Run-down. Unfired, the spool decelerates by compressor (windmilling) drag and friction:
  dn_T/dt = -D with D = delta*c2*n_c^2 + c0 (drag power ~ n^3, so J*w*dw/dt ~ n^3: a
  deceleration ~ n^2, scaled by the inlet density through delta; c0 the bearing and
  accessory-gearbox friction, which ends the run-down in finite time). With
  ``drag_decel_rpm_s`` 2,000 rpm/s at 10,650 rpm and 60 rpm/s friction the gas
  generator falls to half speed in about 5 s and stops in about 45 s, the pattern of
  aero-derivative gas generators (a fast initial spool-down, then a coast of tens of
  seconds; Walsh & Fletcher, Gas Turbine Performance, 2nd ed., on shutdown and
  windmilling). The numbers are plausible values for a ~12 MW gas generator, not data of
  a particular engine (the defaults of :class:`LargeSignalParams`; a profile overrides
  them under ``large_signal``). Fired, the rate never falls below -D: cutting the fuel at
  most removes the turbine's contribution.
* Start-up. Below idle the components are far off design and the gas-generator turbine
  cannot carry the compressor: the fired rate is eta*(n_TS - n_T)/T_NT - (1 - eta)*D with a
  component-efficiency weight eta = s^2, s rising linearly from 0 at
  ``efficiency_zero_rpm`` to 1 at ``idle_rpm`` (the turbine's net work goes with the
  product of the component efficiencies, which fall steeply away from design; eq. 7 is
  unchanged from idle up). On the start's acceleration schedule (1.3 times the steady
  fuel) a lit engine therefore decelerates without help at light-off speed and sustains
  itself only from about 4,150 rpm (39 %). The starter adds S = s0*(1 - n_T/n_s,max)
  while engaged (an air-turbine starter's falling torque-speed line; s0 = 300 rpm/s
  cranks the unlit spool to about 2,500 rpm). This is the torque-balance start model of
  Agrawal & Yunis (ASME J. Eng. Power 104, 1982, "A generalized mathematical model to
  estimate gas turbine starting characteristics") in eq. 7's variables.
* Exhaust gas temperature (:meth:`GasGenerator.egt_c`), a pure function of the states and
  the ambient: T4 = T_amb + theta*rho_T*(dT_ss(n_c) + dT_start*(1 - eta)) while lit (rho_T
  the fuel ratio, capped; theta = T_amb/288.15 K), the ambient when unlit. At a steady
  point rho = eta = 1 and, at ISO, it is the profile's table; at light-off the heat the
  off-design turbine cannot extract leaves with the exhaust, which is why a rich start is
  a hot start. The factor theta is the corrected-temperature similarity T4/theta =
  f(n_c) (Walsh & Fletcher, Gas Turbine Performance, ch. 4): at a given corrected speed
  every cycle temperature scales with the inlet's, so a hot day runs hotter at the same
  corrected speed, reaches the governor's T4 limit at a lower corrected speed and loses
  available power; a cold day runs cooler.

Free turbine, eq. 7 (bench; the load N_G comes from the loading device)::

    dn_FR/dt = (N_E - N_G)/(T_NFR*n_FR) + dN_C

Readings of the printed equation that we adopt:

* It is the rotor energy balance J*w*dw/dt = N_E - N_G. With n in rpm and N in W,
  T_NFR = J*(pi/30)^2, where J is the free turbine's inertia plus the loading device's.
* The 1/n_FR singularity at standstill is handled in torque form: the load term is
  N_G/(T_NFR*n_FR) = M_G*(pi/30)/T_NFR exactly, and the turbine term uses
  max(n_FR, n_floor), i.e. the free turbine's torque at stall is N_E/w_floor (finite).
* The dN_C line as printed subtracts a power from a power rate. We read it as the
  derivative of the power imbalance lagged by T_N:
  dN_C = K_N/n_FR * s/(T_N*s + 1) * (N_E - N_G), realised without numerical
  differentiation by a lag state z: dz/dt = (P - z)/T_N, dN_C = K_N*(P - z)/(T_N*n_FR).
  (The lag is applied before the division by n_FR, which equals the printed order while
  n_FR changes little over T_N.) K_N = 0 switches the term off.

Free turbine, eq. 8 (field gas pumping unit; the compressor load folded into a static
characteristic)::

    n_FRZ = f4(N_E);   dn_FR/dt = (n_FRZ - n_FR)/(T_NFR' * n_FR)

Here T_NFR' is a different constant (s/rpm) from eq. 7's; n_FR is floored the same way.
The load power implied by eq. 8 is reported as N_G = N_E - J*w*dw/dt.

Plant faults (:mod:`hilgw.plant.faults`) act on the gas generator: a stuck regulator
(dA_DI/dt = 0), a flame-out (the flame goes out: N_E = 0, the spool runs down unfired),
compressor fouling (N_E and n_TS scaled down) and the start faults (an igniter that does
not light, a weak starter, an over-delivering fuel metering valve). The fuel shut-off
valve, which the protection system trips, cuts the fuel flow at the regulator's outlet
(G_FS = 0) without the regulator's lag T_DI, as the fast-acting stop valve of a real fuel
system does.

Speeds never go negative: a falling speed at zero is held at zero. Far above its design
speed a free turbine's power falls off (incidence losses) until it delivers none at its
runaway speed; the printed model keeps N_E independent of n_FR, which would let an
unloaded rotor accelerate without bound, so eq. 7 scales N_E down linearly from
``power_knee_rpm`` to ``runaway_rpm``. Below the knee (the whole test range) eq. 7 is as
printed.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import ClassVar

from hilgw.plant.ambient import Ambient
from hilgw.plant.characteristic import Characteristic
from hilgw.plant.faults import PlantFaults
from hilgw.plant.gas_turbine_params import (
    FieldUnitParams,
    FreeTurbineParams,
    GasGeneratorParams,
)

RPM_TO_RAD_S = math.pi / 30.0


class GasGenerator:
    """States ``a_di_deg, g_f_kg_s, n_t_rpm`` at ``x[i:i+3]``; output N_E in W.

    Besides its states it holds the engine's discrete inputs and its one discrete state:
    the fuel shut-off valve, the starter and the igniter (the bench's control system and
    protection set them) and whether a flame burns (:meth:`update_flame` after each step).
    A new gas generator counts as lit, the state the paper's model is written for; at
    standstill, without fuel or air, the first :meth:`update_flame` puts it out.
    """

    state_names: ClassVar[tuple[str, ...]] = ("a_di_deg", "g_f_kg_s", "n_t_rpm")

    def __init__(self, params: GasGeneratorParams, ambient: Ambient) -> None:
        self.params = params
        self.faults = PlantFaults()
        #: the fuel shut-off (stop) valve: False cuts the fuel whatever A_DI is
        self.fuel_shutoff_open = True
        #: the starter is engaged (cranks the spool) / the igniter sparks
        self.starter_on = False
        self.igniter_on = False
        #: combustion is established (a discrete state: lit only by the igniter)
        self.flame_on = True
        self.f1 = params.f1_fuel_flow.build("f1_fuel_flow", "deg", "kg/s")
        self.f2 = params.f2_gas_generator_speed.build("f2_gas_generator_speed", "kg/s", "rpm")
        self.f3 = params.f3_available_power.build("f3_available_power", "rpm", "kW")
        self.large = params.large_signal
        self._f2_inverse = inverse_table(self.f2, "f2_inverse")
        self._g_ss_kg_s = math.nan  # G_ss of the last evaluate while lit (NaN: none)
        self._egt_rise = self.large.egt_rise_c.build("egt_rise_c", "rpm", "K")
        self._c2 = self.large.drag_decel_rpm_s / self.large.drag_reference_rpm**2
        # what evaluate() and update_flame() read on every solver step, folded into plain
        # attributes (the parameters are frozen; a pydantic field costs a few plain reads)
        self._t_di_s = params.t_di_s
        self._t_gf_s = params.t_gf_s
        self._t_nt_s = params.t_nt_s
        ls = self.large
        self._friction_decel_rpm_s = ls.friction_decel_rpm_s
        self._idle_rpm = ls.idle_rpm
        self._min_steady_fuel_kg_s = ls.min_steady_fuel_kg_s
        self._combustion_full_ratio = ls.combustion_full_ratio
        self._flame_min_rpm = ls.flame_min_rpm
        self._lean_blowout_ratio = ls.lean_blowout_ratio
        self.set_ambient(ambient)

    def set_ambient(self, ambient: Ambient) -> None:
        """Change the inlet conditions (a scenario may do so between runs)."""
        self.ambient = ambient
        self._speed_factor = ambient.speed_factor
        self._flow_factor = ambient.flow_factor
        self._delta = ambient.delta
        self._theta = ambient.theta
        self._drag_coef = self._delta * self._c2  # D = drag_coef*n_c^2 + friction

    @property
    def speed_factor(self) -> float:
        """Physical per corrected speed at the current ambient."""
        return self._speed_factor

    @property
    def flow_factor(self) -> float:
        """Physical per corrected fuel flow and power at the current ambient."""
        return self._flow_factor

    @property
    def burning(self) -> bool:
        """A flame burns: lit, and no flame-out fault (which acts at once, before the next
        :meth:`update_flame` puts the flame out for good)."""
        return self.flame_on and not self.faults.flame_out

    def available_power_w(self, n_t_rpm: float) -> float:
        """N_E = f3(n_T) at the current ambient (and fouling), in W (a lit engine at its
        steady fuel, phi = 1)."""
        sf = self._speed_factor
        power = 1000.0 * self.f3(n_t_rpm / sf) * self._flow_factor
        return power * (1.0 - self.faults.fouling_power_loss)

    def steady_fuel_kg_s(self, n_t_rpm: float) -> float:
        """G_ss: the physical fuel flow that holds ``n_t_rpm`` steadily (f2 inverted,
        floored near standstill where f2 says nothing), the reference of the fuel ratio."""
        g_corr = self._f2_inverse.value(n_t_rpm / self._speed_factor)
        floor = self._min_steady_fuel_kg_s
        return (g_corr if g_corr > floor else floor) * self._flow_factor

    def drag_decel_rpm_s(self, n_t_rpm: float) -> float:
        """D: the unfired deceleration of the spool (compressor drag and friction)."""
        if n_t_rpm <= 0.0:
            return 0.0
        n_c = n_t_rpm / self._speed_factor
        return self._drag_coef * n_c * n_c + self.large.friction_decel_rpm_s

    def efficiency_weight(self, n_t_rpm: float) -> float:
        """eta: 0 at ``efficiency_zero_rpm``, 1 from ``idle_rpm`` up (corrected speeds)."""
        ls = self.large
        n_c = n_t_rpm / self._speed_factor
        if n_c >= ls.idle_rpm:
            return 1.0
        if n_c <= ls.efficiency_zero_rpm:
            return 0.0
        share = (n_c - ls.efficiency_zero_rpm) / (ls.idle_rpm - ls.efficiency_zero_rpm)
        return share * share

    def combustion_factor(self, g_f_kg_s: float, n_t_rpm: float) -> float:
        """phi: the share of f3's power the free turbine gets at this fuel ratio (0 unlit)."""
        if not self.burning:
            return 0.0
        ls = self.large
        rho = g_f_kg_s / self.steady_fuel_kg_s(n_t_rpm)
        if rho >= ls.combustion_full_ratio:
            return 1.0
        if rho <= ls.combustion_zero_ratio:
            return 0.0
        return (rho - ls.combustion_zero_ratio) / (
            ls.combustion_full_ratio - ls.combustion_zero_ratio
        )

    def flame_intensity(self, g_f_kg_s: float, n_t_rpm: float) -> float:
        """What a UV flame scanner reads, 0..1: the fuel ratio of a burning flame (capped
        at 1), 0 without a flame whatever fuel flows."""
        if not self.burning:
            return 0.0
        rho = g_f_kg_s / self.steady_fuel_kg_s(n_t_rpm)
        return rho if rho < 1.0 else 1.0

    def egt_c(self, g_f_kg_s: float, n_t_rpm: float) -> float:
        """Exhaust-gas temperature T4 in °C, a pure function of the states and the ambient:
        the ambient plus theta times the fuel ratio times the steady rise and the start-up
        loss (T4/theta depends on the corrected speed only, see the module docstring)."""
        t_amb = self.ambient.temperature_c
        if not self.flame_on or self.faults.flame_out:  # not burning
            return t_amb
        ls = self.large
        rho = g_f_kg_s / self.steady_fuel_kg_s(n_t_rpm)
        rho = rho if rho < ls.egt_ratio_max else ls.egt_ratio_max
        n_c = n_t_rpm / self._speed_factor
        eta = 1.0 if n_c >= self._idle_rpm else self.efficiency_weight(n_t_rpm)
        rise = self._egt_rise.value(n_c) + ls.egt_start_rise_c * (1.0 - eta)
        return t_amb + self._theta * rho * rise

    def evaluate(self, x: list[float], i: int, a_diz_deg: float, dx: list[float]) -> float:
        """Write the three state rates into ``dx[i:i+3]`` and return N_E in W.

        On every solver step: the parameters it reads are folded into attributes once,
        and the large-signal terms are computed only where they act (below idle, lean,
        with the starter engaged).
        """
        a_di = x[i]
        g_f = x[i + 1]
        n_t = x[i + 2]
        sf = self._speed_factor
        ff = self._flow_factor
        faults = self.faults
        dx[i] = 0.0 if faults.fuel_valve_stuck else (a_diz_deg - a_di) / self._t_di_s
        if self.fuel_shutoff_open:
            g_fs = self.f1.value(a_di)
            if faults.fuel_metering_excess:
                g_fs *= 1.0 + faults.fuel_metering_excess
        else:
            g_fs = 0.0
        dx[i + 1] = (g_fs - g_f) / self._t_gf_s
        n_c = n_t / sf
        drag = self._drag_coef * n_c * n_c + self._friction_decel_rpm_s if n_t > 0.0 else 0.0
        n_e_w = 0.0
        if self.flame_on and not faults.flame_out:
            n_ts = self.f2.value(g_f / ff) * sf
            n_e_w = 1000.0 * self.f3.value(n_c) * ff
            if faults.fouling_power_loss or faults.fouling_speed_loss:
                n_ts *= 1.0 - faults.fouling_speed_loss
                n_e_w *= 1.0 - faults.fouling_power_loss
            rate = (n_ts - n_t) / self._t_nt_s  # eq. 7
            if n_c < self._idle_rpm:  # off-design start-up range
                eta = self.efficiency_weight(n_t)
                rate = eta * rate - (1.0 - eta) * drag
            g_ss = self._f2_inverse.value(n_c)
            floor = self._min_steady_fuel_kg_s
            g_ss = (g_ss if g_ss > floor else floor) * ff
            self._g_ss_kg_s = g_ss  # the blow-out check after the step reuses it
            if g_f < self._combustion_full_ratio * g_ss:  # lean: the power follows the fuel
                phi = self.combustion_factor(g_f, n_t)
                rate = phi * rate - (1.0 - phi) * drag
                n_e_w *= phi
            if rate < -drag:  # a fuel cut at most removes the turbine's contribution
                rate = -drag
        else:
            rate = -drag
        if self.starter_on and n_t < self.large.starter_max_rpm:
            ls = self.large
            rate += (
                ls.starter_accel_rpm_s
                * (1.0 - n_t / ls.starter_max_rpm)
                * (1.0 - faults.starter_torque_loss)
            )
        dx[i + 2] = 0.0 if (n_t <= 0.0 and rate < 0.0) else rate
        return n_e_w

    def update_flame(self, x: list[float], i: int) -> None:
        """The flame's discrete state after a step: it goes out without air (below the
        minimum flame speed), below the lean blow-out fuel ratio or on a flame-out fault,
        and is lit only by the igniter, inside the light-off window, with enough fuel."""
        g_f = x[i + 1]
        n_t = x[i + 2]
        n_c = n_t / self._speed_factor
        faults = self.faults
        if self.flame_on:
            # G_ss at the step's start (its evaluate): 10 ms older than n_T, which moves
            # by a few rpm in that time; one f2 inversion per step fewer
            g_ss = self._g_ss_kg_s
            if g_ss != g_ss:
                g_ss = self.steady_fuel_kg_s(n_t)
            self._g_ss_kg_s = math.nan
            if (
                faults.flame_out
                or n_c < self._flame_min_rpm
                or g_f < self._lean_blowout_ratio * g_ss
            ):
                self.flame_on = False
            return
        ls = self.large
        if (
            self.igniter_on
            and not faults.no_light_off
            and not faults.flame_out
            and ls.light_off_min_rpm <= n_c <= ls.light_off_max_rpm
            and g_f >= ls.light_off_fuel_kg_s * self._flow_factor
            and g_f >= ls.lean_blowout_ratio * self.steady_fuel_kg_s(n_t)
        ):
            self.flame_on = True

    def steady_state(self, n_e_w: float) -> tuple[float, float, float]:
        """(A_DI, G_F, n_T) at which the gas generator delivers ``n_e_w`` steadily
        (with the fouling of :attr:`faults`)."""
        sf = self._speed_factor
        ff = self._flow_factor
        faults = self.faults
        n_t_corr = self.f3.inverse(n_e_w / 1000.0 / ff / (1.0 - faults.fouling_power_loss))
        g_f = self.f2.inverse(n_t_corr / (1.0 - faults.fouling_speed_loss)) * ff
        a_di = self.f1.inverse(g_f)
        return a_di, g_f, n_t_corr * sf

    def steady_from_angle(self, a_di_deg: float) -> tuple[float, float, float]:
        """(A_DI, G_F, n_T) in steady state at a held gas-regulator angle."""
        g_f = self.f1(a_di_deg)
        n_t = self.f2(g_f / self._flow_factor) * self._speed_factor
        return a_di_deg, g_f, n_t * (1.0 - self.faults.fouling_speed_loss)


def inverse_table(characteristic: Characteristic, name: str) -> Characteristic:
    """x = f^-1(y) as a monotone table of f sampled four times per interval (flat parts
    dropped), cheap enough for the solver step (the exact inverse bisects); the governor's
    fuel schedules use it too."""
    xs: list[float] = []
    ys: list[float] = []
    for a, b in pairwise(characteristic.xs):
        for k in range(4):
            x = a + (b - a) * k / 4.0
            y = characteristic(x)
            if not ys or y > ys[-1] + 1e-9:
                xs.append(x)
                ys.append(y)
    x_end = characteristic.xs[-1]
    if characteristic(x_end) > ys[-1] + 1e-9:
        xs.append(x_end)
        ys.append(characteristic(x_end))
    return Characteristic(ys, xs, name=name)


class BenchFreeTurbine:
    """Eq. 7: states ``n_fr_rpm, p_imbalance_lag_w`` at ``x[i:i+2]``."""

    state_names: ClassVar[tuple[str, ...]] = ("n_fr_rpm", "p_imbalance_lag_w")

    def __init__(self, params: FreeTurbineParams, device_inertia_kg_m2: float) -> None:
        self.params = params
        self.inertia_kg_m2 = params.inertia_kg_m2 + device_inertia_kg_m2
        self.t_nfr = self.inertia_kg_m2 * RPM_TO_RAD_S**2
        # what evaluate() reads on every solver step (the parameters are frozen)
        self._n_floor_rpm = params.n_floor_rpm
        self._power_knee_rpm = params.power_knee_rpm
        self._runaway_rpm = params.runaway_rpm
        self._fall_off_rpm = params.runaway_rpm - params.power_knee_rpm
        self._t_n_s = params.t_n_s
        self._k_n = params.k_n

    def evaluate(
        self, x: list[float], i: int, n_e_w: float, load_torque_nm: float, dx: list[float]
    ) -> None:
        """Write dn_FR/dt and dz/dt into ``dx[i:i+2]``."""
        n_fr = x[i]
        n_floor = self._n_floor_rpm
        n_eff = n_fr if n_fr > n_floor else n_floor
        if n_fr > self._power_knee_rpm:
            share = (self._runaway_rpm - n_fr) / self._fall_off_rpm
            n_e_w *= share if share > 0.0 else 0.0
        imbalance_w = n_e_w - load_torque_nm * n_fr * RPM_TO_RAD_S
        lag_error = imbalance_w - x[i + 1]
        t_n_s = self._t_n_s
        dx[i + 1] = lag_error / t_n_s
        rate = (n_e_w / n_eff - load_torque_nm * RPM_TO_RAD_S) / self.t_nfr
        rate += self._k_n * lag_error / (t_n_s * n_eff)
        dx[i] = 0.0 if (n_fr <= 0.0 and rate < 0.0) else rate


class FieldFreeTurbine:
    """Eq. 8: state ``n_fr_rpm`` at ``x[i]``."""

    state_names: ClassVar[tuple[str, ...]] = ("n_fr_rpm",)

    def __init__(self, params: FieldUnitParams, ambient: Ambient) -> None:
        self.params = params
        self.f4 = params.f4_speed.build("f4_speed", "kW", "rpm")
        self.inertia_kg_m2 = params.inertia_kg_m2
        self.t_nfr = self.inertia_kg_m2 * RPM_TO_RAD_S**2
        # what evaluate() reads on every solver step (the parameters are frozen)
        self._n_floor_rpm = params.n_floor_rpm
        self._t_nfr_s_per_rpm = params.t_nfr_s_per_rpm
        self.set_ambient(ambient)

    def set_ambient(self, ambient: Ambient) -> None:
        """Change the inlet conditions."""
        self._speed_factor = ambient.speed_factor
        self._flow_factor = ambient.flow_factor

    def speed_target_rpm(self, n_e_w: float) -> float:
        """n_FRZ = f4(N_E) at the current ambient."""
        return self.f4(n_e_w / 1000.0 / self._flow_factor) * self._speed_factor

    def evaluate(self, x: list[float], i: int, n_e_w: float, dx: list[float]) -> None:
        """Write dn_FR/dt into ``dx[i]``."""
        n_fr = x[i]
        n_floor = self._n_floor_rpm
        n_eff = n_fr if n_fr > n_floor else n_floor
        # speed_target_rpm(), written out: this runs on every solver step
        target = self.f4.value(n_e_w / 1000.0 / self._flow_factor) * self._speed_factor
        rate = (target - n_fr) / (self._t_nfr_s_per_rpm * n_eff)
        dx[i] = 0.0 if (n_fr <= 0.0 and rate < 0.0) else rate

    def implied_load_w(self, n_e_w: float, n_fr_rpm: float, dn_fr_rpm_s: float) -> float:
        """The compressor power that eq. 8 implies: N_E - J*w*dw/dt."""
        return n_e_w - self.t_nfr * n_fr_rpm * dn_fr_rpm_s
