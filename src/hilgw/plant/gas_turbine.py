"""The two-shaft gas turbine of the paper, eq. 7 (bench) and eq. 8 (field unit).

Gas generator (both models)::

    dA_DI/dt = (A_DIZ - A_DI)/T_DI           A_DIZ: commanded gas-regulator angle
    G_FS = f1(A_DI);   dG_F/dt = (G_FS - G_F)/T_GF
    n_TS = f2(G_F);    dn_T/dt = (n_TS - n_T)/T_NT
    N_E  = f3(n_T)                           available free-turbine power

f2 and f3 are corrected (ISO) characteristics, applied through the similarity relations of
:mod:`hilgw.plant.ambient`; f1 is the fuel metering valve, which does not see the ambient.
f2 passes through (0, 0): the starter and light-off are not modelled, fuel at standstill
spins the gas generator up along T_NT.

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
(dA_DI/dt = 0), a flame-out (N_E = 0, n_TS = 0) and compressor fouling (N_E and n_TS
scaled down). The fuel shut-off valve, which the protection system trips, cuts the fuel
flow at the regulator's outlet (G_FS = 0) without the regulator's lag T_DI, as the
fast-acting stop valve of a real fuel system does.

Speeds never go negative: a falling speed at zero is held at zero. Far above its design
speed a free turbine's power falls off (incidence losses) until it delivers none at its
runaway speed; the printed model keeps N_E independent of n_FR, which would let an
unloaded rotor accelerate without bound, so eq. 7 scales N_E down linearly from
``power_knee_rpm`` to ``runaway_rpm``. Below the knee (the whole test range) eq. 7 is as
printed.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from hilgw.plant.ambient import Ambient
from hilgw.plant.faults import PlantFaults
from hilgw.plant.params import (
    NonNegativeFloat,
    PositiveFloat,
    RisingTableParams,
    StrictModel,
)

RPM_TO_RAD_S = math.pi / 30.0


class GasGeneratorParams(StrictModel):
    """Gas regulator, fuel line and gas-generator rotor, with their static characteristics."""

    t_di_s: PositiveFloat = Field(description="gas regulator time constant T_DI")
    t_gf_s: PositiveFloat = Field(description="fuel flow time constant T_GF")
    t_nt_s: PositiveFloat = Field(description="gas-generator rotor time constant T_NT")
    a_di_max_deg: PositiveFloat = Field(description="full stroke of the gas regulator")
    f1_fuel_flow: RisingTableParams = Field(description="f1: A_DI [deg] -> G_FS [kg/s]")
    f2_gas_generator_speed: RisingTableParams = Field(
        description="f2: corrected G_F [kg/s] -> corrected n_TS [rpm]"
    )
    f3_available_power: RisingTableParams = Field(
        description="f3: corrected n_T [rpm] -> corrected N_E [kW]"
    )


class FreeTurbineParams(StrictModel):
    """Free power turbine rotor of eq. 7."""

    inertia_kg_m2: PositiveFloat = Field(description="free turbine rotor inertia (own part)")
    k_n: NonNegativeFloat = Field(0.0, description="K_N, gain of the imbalance-rate term")
    t_n_s: PositiveFloat = Field(0.5, description="T_N, lag of the imbalance-rate term")
    n_floor_rpm: PositiveFloat = Field(
        300.0, description="speed below which the turbine torque stops growing (stall)"
    )
    power_knee_rpm: PositiveFloat = Field(
        7500.0, description="above this speed the turbine's power starts to fall off"
    )
    runaway_rpm: PositiveFloat = Field(13000.0, description="speed at which it delivers none")

    @model_validator(mode="after")
    def _check_overspeed(self) -> FreeTurbineParams:
        if self.runaway_rpm <= self.power_knee_rpm:
            raise ValueError("runaway_rpm must be above power_knee_rpm")
        return self


class FieldUnitParams(StrictModel):
    """Free turbine of eq. 8: compressor load folded into n_FRZ = f4(N_E)."""

    f4_speed: RisingTableParams = Field(description="f4: corrected N_E [kW] -> n_FRZ [rpm]")
    t_nfr_s_per_rpm: PositiveFloat = Field(description="T_NFR of eq. 8 (time constant/rpm)")
    inertia_kg_m2: PositiveFloat = Field(description="rotor inertia, to report implied load")
    n_floor_rpm: PositiveFloat = 300.0


class GasTurbineParams(StrictModel):
    """The engine: ``model: bench`` uses eq. 7, ``model: field`` uses eq. 8."""

    model: Literal["bench", "field"] = "bench"
    gas_generator: GasGeneratorParams
    free_turbine: FreeTurbineParams | None = None
    field_unit: FieldUnitParams | None = None


class GasGenerator:
    """States ``a_di_deg, g_f_kg_s, n_t_rpm`` at ``x[i:i+3]``; output N_E in W."""

    state_names = ("a_di_deg", "g_f_kg_s", "n_t_rpm")

    def __init__(self, params: GasGeneratorParams, ambient: Ambient) -> None:
        self.params = params
        self.faults = PlantFaults()
        #: the fuel shut-off (stop) valve: False cuts the fuel whatever A_DI is
        self.fuel_shutoff_open = True
        self.f1 = params.f1_fuel_flow.build("f1_fuel_flow", "deg", "kg/s")
        self.f2 = params.f2_gas_generator_speed.build("f2_gas_generator_speed", "kg/s", "rpm")
        self.f3 = params.f3_available_power.build("f3_available_power", "rpm", "kW")
        self.set_ambient(ambient)

    def set_ambient(self, ambient: Ambient) -> None:
        """Change the inlet conditions (a scenario may do so between runs)."""
        self.ambient = ambient
        self._speed_factor = ambient.speed_factor
        self._flow_factor = ambient.flow_factor

    @property
    def speed_factor(self) -> float:
        """Physical per corrected speed at the current ambient."""
        return self._speed_factor

    @property
    def flow_factor(self) -> float:
        """Physical per corrected fuel flow and power at the current ambient."""
        return self._flow_factor

    def available_power_w(self, n_t_rpm: float) -> float:
        """N_E = f3(n_T) at the current ambient (and fouling), in W."""
        sf = self._speed_factor
        power = 1000.0 * self.f3(n_t_rpm / sf) * self._flow_factor
        return power * (1.0 - self.faults.fouling_power_loss)

    def evaluate(self, x: list[float], i: int, a_diz_deg: float, dx: list[float]) -> float:
        """Write the three state rates into ``dx[i:i+3]`` and return N_E in W."""
        p = self.params
        a_di = x[i]
        g_f = x[i + 1]
        n_t = x[i + 2]
        sf = self._speed_factor
        ff = self._flow_factor
        faults = self.faults
        dx[i] = 0.0 if faults.fuel_valve_stuck else (a_diz_deg - a_di) / p.t_di_s
        g_fs = self.f1(a_di) if self.fuel_shutoff_open else 0.0
        dx[i + 1] = (g_fs - g_f) / p.t_gf_s
        if faults.flame_out:  # no combustion: no power, the gas generator runs down
            dx[i + 2] = -n_t / p.t_nt_s
            return 0.0
        n_ts = self.f2(g_f / ff) * sf
        n_e_w = 1000.0 * self.f3(n_t / sf) * ff
        if faults.fouling_power_loss or faults.fouling_speed_loss:
            n_ts *= 1.0 - faults.fouling_speed_loss
            n_e_w *= 1.0 - faults.fouling_power_loss
        dx[i + 2] = (n_ts - n_t) / p.t_nt_s
        return n_e_w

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


class BenchFreeTurbine:
    """Eq. 7: states ``n_fr_rpm, p_imbalance_lag_w`` at ``x[i:i+2]``."""

    state_names = ("n_fr_rpm", "p_imbalance_lag_w")

    def __init__(self, params: FreeTurbineParams, device_inertia_kg_m2: float) -> None:
        self.params = params
        self.inertia_kg_m2 = params.inertia_kg_m2 + device_inertia_kg_m2
        self.t_nfr = self.inertia_kg_m2 * RPM_TO_RAD_S**2

    def evaluate(
        self, x: list[float], i: int, n_e_w: float, load_torque_nm: float, dx: list[float]
    ) -> None:
        """Write dn_FR/dt and dz/dt into ``dx[i:i+2]``."""
        p = self.params
        n_fr = x[i]
        n_eff = n_fr if n_fr > p.n_floor_rpm else p.n_floor_rpm
        if n_fr > p.power_knee_rpm:
            share = (p.runaway_rpm - n_fr) / (p.runaway_rpm - p.power_knee_rpm)
            n_e_w *= share if share > 0.0 else 0.0
        imbalance_w = n_e_w - load_torque_nm * n_fr * RPM_TO_RAD_S
        lag_error = imbalance_w - x[i + 1]
        dx[i + 1] = lag_error / p.t_n_s
        rate = (n_e_w / n_eff - load_torque_nm * RPM_TO_RAD_S) / self.t_nfr
        rate += p.k_n * lag_error / (p.t_n_s * n_eff)
        dx[i] = 0.0 if (n_fr <= 0.0 and rate < 0.0) else rate


class FieldFreeTurbine:
    """Eq. 8: state ``n_fr_rpm`` at ``x[i]``."""

    state_names = ("n_fr_rpm",)

    def __init__(self, params: FieldUnitParams, ambient: Ambient) -> None:
        self.params = params
        self.f4 = params.f4_speed.build("f4_speed", "kW", "rpm")
        self.inertia_kg_m2 = params.inertia_kg_m2
        self.t_nfr = self.inertia_kg_m2 * RPM_TO_RAD_S**2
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
        p = self.params
        n_fr = x[i]
        n_eff = n_fr if n_fr > p.n_floor_rpm else p.n_floor_rpm
        rate = (self.speed_target_rpm(n_e_w) - n_fr) / (p.t_nfr_s_per_rpm * n_eff)
        dx[i] = 0.0 if (n_fr <= 0.0 and rate < 0.0) else rate

    def implied_load_w(self, n_e_w: float, n_fr_rpm: float, dn_fr_rpm_s: float) -> float:
        """The compressor power that eq. 8 implies: N_E - J*w*dw/dt."""
        return n_e_w - self.t_nfr * n_fr_rpm * dn_fr_rpm_s
