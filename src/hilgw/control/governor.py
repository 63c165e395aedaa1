"""Gas-turbine fuel governor: holds a gas-generator speed or a power by acting on A_DIZ.

Modes: ``off`` (fuel cut, A_DIZ = 0), ``angle`` (A_DIZ held), ``n_t`` (gas-generator
speed, physical rpm) and ``power`` (available power, physical kW, turned into an n_T
setpoint through the engine's own f3). The governor carries a copy of the engine's static
characteristics: the feedforward is the static inverse f1^-1(f2^-1(n_T*)), and the PI gain
is scheduled on the local slope dn_T/dA_DI so the loop keeps its crossover frequency over
the whole range. The n_T setpoint is rate limited (acceleration/deceleration schedule).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hilgw.control.pi import PiController, RateLimiter
from hilgw.plant.gas_turbine import GasGenerator
from hilgw.plant.params import PositiveFloat, StrictModel

GovernorMode = Literal["off", "angle", "n_t", "power"]


class GovernorParams(StrictModel):
    """Tuning of the fuel governor."""

    crossover_rad_s: PositiveFloat = Field(1.0, description="n_T loop crossover frequency")
    ti_s: PositiveFloat = Field(1.5, description="integral time (about T_NT)")
    n_t_rate_rpm_s: PositiveFloat = Field(40.0, description="corrected n_T setpoint rate")
    n_t_max_rpm: PositiveFloat = Field(10900.0, description="corrected n_T limit")
    min_slope_rpm_per_deg: PositiveFloat = 5.0


class Governor:
    """The fuel governor; ``update`` returns the A_DIZ command in degrees."""

    def __init__(self, params: GovernorParams, engine_model: GasGenerator) -> None:
        self.params = params
        self.engine = engine_model
        self.mode: GovernorMode = "off"
        self.setpoint = 0.0
        a_max = engine_model.params.a_di_max_deg
        self.pi = PiController(1.0, params.ti_s, 0.0, a_max)
        self.n_t_ref = RateLimiter(params.n_t_rate_rpm_s, 0.0)
        self.n_t_rate_rpm_s = params.n_t_rate_rpm_s
        self.a_diz_deg = 0.0
        self._scheduled_at = -1.0
        self._a_ff = 0.0
        self._target_n_t_rpm = 0.0

    def _schedule(self, n_t_ref_rpm: float) -> None:
        """Feedforward angle and scheduled gain at a reference (cached: costly inverses)."""
        engine = self.engine
        sf = engine.speed_factor
        ff = engine.flow_factor
        g_f = engine.f2.inverse(n_t_ref_rpm / sf) * ff
        self._a_ff = engine.f1.inverse(g_f)
        slope = engine.f1.slope(self._a_ff) * engine.f2.slope(g_f / ff) * sf / ff
        slope = max(slope, self.params.min_slope_rpm_per_deg)
        self.pi.kp = self.params.crossover_rad_s * self.params.ti_s / slope
        self._scheduled_at = n_t_ref_rpm

    def preset(self, n_t_rpm: float, a_diz_deg: float) -> None:
        """Start holding ``n_t_rpm`` with the regulator at ``a_diz_deg`` (bumpless)."""
        self.n_t_ref.value = n_t_rpm
        self._schedule(n_t_rpm)
        self.pi.preset(a_diz_deg, self._a_ff)
        self.a_diz_deg = a_diz_deg

    def set_mode(
        self, mode: GovernorMode, setpoint: float, n_t_rate_rpm_s: float | None = None
    ) -> None:
        """Select a mode; the setpoint is in the mode's unit (deg, rpm or kW, physical).

        ``n_t_rate_rpm_s`` overrides the corrected n_T ramp for this mode (start-up).
        """
        self.n_t_rate_rpm_s = n_t_rate_rpm_s or self.params.n_t_rate_rpm_s
        self.mode = mode
        self.setpoint = setpoint
        self._target_n_t_rpm = self._compute_target()

    def _compute_target(self) -> float:
        """The physical n_T the current mode asks for, before the rate limit."""
        sf = self.engine.speed_factor
        if self.mode == "n_t":
            target = self.setpoint
        elif self.mode == "power":
            target = self.engine.steady_state(self.setpoint * 1000.0)[2]
        else:
            return 0.0
        return min(target, self.params.n_t_max_rpm * sf)

    def update(self, dt_s: float, n_t_rpm: float) -> float:
        """One governor step from the measured gas-generator speed."""
        engine = self.engine
        sf = engine.speed_factor
        self.n_t_ref.rate_per_s = self.n_t_rate_rpm_s * sf
        if self.mode == "off":
            self.n_t_ref.value = n_t_rpm
            self.pi.integral = 0.0
            self.a_diz_deg = 0.0
            return 0.0
        if self.mode == "angle":
            self.n_t_ref.value = n_t_rpm
            self.pi.integral = 0.0
            self.a_diz_deg = min(max(self.setpoint, 0.0), engine.params.a_di_max_deg)
            return self.a_diz_deg
        n_ref = self.n_t_ref.update(self._target_n_t_rpm, dt_s)
        if n_ref != self._scheduled_at:
            self._schedule(n_ref)
        self.a_diz_deg = self.pi.update(n_ref - n_t_rpm, dt_s, self._a_ff)
        return self.a_diz_deg
