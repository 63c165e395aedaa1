"""Gas-turbine fuel governor: holds a gas-generator speed or a power by acting on A_DIZ.

Modes: ``off`` (fuel cut, A_DIZ = 0), ``angle`` (A_DIZ held), ``n_t`` (gas-generator
speed, physical rpm) and ``power`` (available power, physical kW, turned into an n_T
setpoint through the engine's own f3). The governor carries a copy of the engine's static
characteristics: the feedforward is the static inverse f1^-1(f2^-1(n_T*)), and the PI gain
is scheduled on the local slope dn_T/dA_DI so the loop keeps its crossover frequency over
the whole range.

Limiters, as on a real unit's fuel control (Saravanamuttoo, Rogers & Cohen, Gas Turbine
Theory, on the control of free-turbine engines; Walsh & Fletcher, Gas Turbine Performance,
2nd ed., ch. 4 on corrected parameters and ch. 7/8 on control limits), combined by a
min/max select:

* n_T maxima. The speed/power demand is capped by the **physical** gas-generator speed
  (``n_t_physical_max_rpm``, the rotor's mechanical limit: it does not move with the
  ambient) and by the **corrected** speed (``n_t_max_rpm`` x sqrt(T_amb/288.15 K), the
  compressor's aerodynamic limit). A cold day reaches the corrected cap at a low physical
  speed, a hot day the physical one at a low corrected speed.
* Exhaust-gas temperature (T4). A PI loop on the plant's ``egt_c`` produces an n_T demand
  that is min-selected with the capped, rate-limited demand (a cascade onto the speed
  reference: in the steady state the same as min-selecting the fuel demands). Its
  integral tracks the selected reference while it is not in control (no windup), so it
  takes over bumplessly. At a given corrected speed T4 rises with the ambient
  (T4/theta is a function of the corrected speed, see
  :meth:`hilgw.plant.gas_turbine.GasGenerator.egt_c`), so a hot day reaches the limit at a
  lower corrected speed and loses available power.
* Acceleration and deceleration schedules. The n_T reference is rate limited (corrected
  rpm/s, ``n_t_rate_rpm_s``); the fuel is kept between ``decel_fuel_ratio`` and
  ``accel_fuel_ratio`` times the steady fuel at the measured speed. The floor keeps the
  flame above the lean blow-out ratio (the engine's flame goes out below 0.3 of the
  steady fuel, :class:`hilgw.plant.gas_turbine_params.LargeSignalParams`), the ceiling keeps a
  fast acceleration off surge and over-temperature. Both are max/min selects on A_DIZ;
  the PI integral is then re-preset to the selected output (tracking anti-windup).

:attr:`Governor.limiter` names what holds the engine (``none`` when the demand does);
:data:`LIMITER_CODES` gives it the number the plant snapshot reports
(``governor_limiter``).
"""

from __future__ import annotations

from typing import Literal

from hilgw.control.governor_params import GovernorParams
from hilgw.control.pi import PiController, RateLimiter
from hilgw.plant.gas_turbine import GasGenerator, inverse_table

GovernorMode = Literal["off", "angle", "n_t", "power"]
Limiter = Literal["none", "n_t_physical", "n_t_corrected", "egt", "acceleration", "deceleration"]
#: the number each limiter is reported as (quantity ``governor_limiter``)
LIMITER_CODES: dict[str, float] = {
    "none": 0.0,
    "n_t_physical": 1.0,
    "n_t_corrected": 2.0,
    "egt": 3.0,
    "acceleration": 4.0,
    "deceleration": 5.0,
}
#: an EGT-limited reference re-schedules the gain/feedforward only past this step
RESCHEDULE_RPM = 2.0
#: the fuel schedules' angles are re-evaluated when the measured n_T moves this far
SCHEDULE_RPM = 5.0


class Governor:
    """The fuel governor; ``update`` returns the A_DIZ command in degrees."""

    def __init__(self, params: GovernorParams, engine_model: GasGenerator) -> None:
        self.params = params  # also folds the limits update() reads (the params setter)
        self.engine = engine_model
        self.mode: GovernorMode = "off"
        self.setpoint = 0.0
        a_max = engine_model.params.a_di_max_deg
        self.pi = PiController(1.0, params.ti_s, 0.0, a_max)
        self.n_t_ref = RateLimiter(params.n_t_rate_rpm_s, 0.0)
        self.n_t_rate_rpm_s = params.n_t_rate_rpm_s
        self.a_diz_deg = 0.0
        #: the limiter that holds the engine now
        self.limiter: Limiter = "none"
        #: the n_T reference the speed loop follows (after the min select), rpm
        self.n_t_reference_rpm = 0.0
        self._scheduled_at = -1.0
        self._a_ff = 0.0
        self._target_n_t_rpm = 0.0
        self._target_limiter: Limiter = "none"
        self._egt_integral_rpm = 0.0
        self._f1_inverse = inverse_table(engine_model.f1, "f1_inverse")
        # fuel-schedule angles, cached at a measured speed (re-evaluated past SCHEDULE_RPM)
        self._fuel_limits_at = -1.0e9
        self._a_low = 0.0
        self._a_high = 0.0

    @property
    def params(self) -> GovernorParams:
        """The tuning and limits; replacing them re-folds what :meth:`update` reads."""
        return self._params

    @params.setter
    def params(self, params: GovernorParams) -> None:
        self._params = params
        # read on every step: plain attributes (a pydantic field costs a few plain reads)
        self._egt_max_c = params.egt_max_c
        self._egt_kp_rpm_per_k = params.egt_kp_rpm_per_k
        self._egt_ki_rpm_per_k_s = params.egt_ki_rpm_per_k_s
        self._egt_headroom_rpm = params.egt_headroom_rpm
        self._decel_fuel_ratio = params.decel_fuel_ratio
        self._accel_fuel_ratio = params.accel_fuel_ratio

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
        self.n_t_reference_rpm = n_t_rpm
        self._egt_integral_rpm = n_t_rpm + self.params.egt_headroom_rpm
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

    def n_t_caps_rpm(self) -> tuple[float, float]:
        """(physical, corrected) n_T maxima as physical speeds at the current ambient."""
        p = self.params
        return p.n_t_physical_max_rpm, p.n_t_max_rpm * self.engine.speed_factor

    def _compute_target(self) -> float:
        """The physical n_T the current mode asks for after the n_T maxima (min select),
        before the rate limit; notes which cap, if any, cut it."""
        self._target_limiter = "none"
        if self.mode == "n_t":
            target = self.setpoint
        elif self.mode == "power":
            engine = self.engine
            corrected_kw = self.setpoint / engine.flow_factor
            top_kw = engine.f3.ys[-1]
            if corrected_kw >= top_kw:  # beyond the table: ask for its top speed
                target = engine.f3.xs[-1] * engine.speed_factor
            else:
                target = engine.steady_state(self.setpoint * 1000.0)[2]
        else:
            return 0.0
        physical, corrected = self.n_t_caps_rpm()
        if physical <= corrected and target > physical:
            self._target_limiter = "n_t_physical"
            return physical
        if corrected < physical and target > corrected:
            self._target_limiter = "n_t_corrected"
            return corrected
        return target

    def update(self, dt_s: float, n_t_rpm: float, egt_c: float | None = None) -> float:
        """One governor step from the measured gas-generator speed and exhaust-gas
        temperature (``None``: no T4 measurement, the T4 limiter stays out).

        It runs on every solver step while the engine runs: the reference's rate limit
        (:class:`~hilgw.control.pi.RateLimiter`) is written out here, the same arithmetic.
        """
        engine = self.engine
        sf = engine.speed_factor
        ramp = self.n_t_ref
        rate_rpm_s = ramp.rate_per_s = self.n_t_rate_rpm_s * sf
        mode = self.mode
        if mode == "off" or mode == "angle":
            ramp.value = n_t_rpm
            self.n_t_reference_rpm = n_t_rpm
            self._egt_integral_rpm = n_t_rpm + self._egt_headroom_rpm
            self.pi.integral = 0.0
            self.limiter = "none"
            if mode == "off":
                self.a_diz_deg = 0.0
            else:
                self.a_diz_deg = min(max(self.setpoint, 0.0), engine.params.a_di_max_deg)
            return self.a_diz_deg
        target = self._target_n_t_rpm
        # the rate-limited reference (RateLimiter.update)
        previous = ramp.value
        step = rate_rpm_s * dt_s
        delta = target - previous
        if delta > step:
            n_ref = previous + step
        elif delta < -step:
            n_ref = previous - step
        else:
            n_ref = target
        ramp.value = n_ref
        if n_ref == target:
            limiter: Limiter = self._target_limiter
        else:
            limiter = "acceleration" if n_ref > previous else "deceleration"
        # T4 loop: an n_T demand, min-selected with the speed/power demand
        if egt_c is not None:
            error_k = self._egt_max_c - egt_c
            headroom = self._egt_headroom_rpm
            # the proportional part is capped at the headroom, so however fast a cool
            # engine's large margin shrinks, the demand reaches the reference only as
            # T4 reaches the limit (no selection while below it)
            proportional = self._egt_kp_rpm_per_k * error_k
            if proportional > headroom:
                proportional = headroom
            integral = self._egt_integral_rpm + self._egt_ki_rpm_per_k_s * error_k * dt_s
            ceiling = n_ref + headroom - proportional
            if integral > ceiling:
                integral = ceiling
            self._egt_integral_rpm = integral
            egt_demand = integral + proportional
            if egt_demand < n_ref:
                n_ref = egt_demand if egt_demand > 0.0 else 0.0
                ramp.value = n_ref  # the schedule restarts from the selected value
                limiter = "egt"
        if limiter == "egt":
            if abs(n_ref - self._scheduled_at) > RESCHEDULE_RPM:
                self._schedule(n_ref)
        elif n_ref != self._scheduled_at:
            self._schedule(n_ref)
        self.n_t_reference_rpm = n_ref
        pi = self.pi
        a_ff = self._a_ff
        a_cmd = pi.update(n_ref - n_t_rpm, dt_s, a_ff)
        # acceleration / deceleration fuel schedules: min/max select on the fuel, as the
        # angles f1^-1(ratio * G_ss(n_T)) (cached while the speed moves less than
        # SCHEDULE_RPM: the steady fuel changes by well under 0.1 % over it)
        moved = n_t_rpm - self._fuel_limits_at
        if moved > SCHEDULE_RPM or moved < -SCHEDULE_RPM:
            g_ss = engine.steady_fuel_kg_s(n_t_rpm)
            self._a_low = self._f1_inverse.value(self._decel_fuel_ratio * g_ss)
            self._a_high = self._f1_inverse.value(self._accel_fuel_ratio * g_ss)
            self._fuel_limits_at = n_t_rpm
        if a_cmd < self._a_low:
            a_sel = self._a_low
            limiter = "deceleration"
        elif a_cmd > self._a_high:
            a_sel = self._a_high
            limiter = "acceleration"
        else:
            a_sel = a_cmd
        if a_sel != a_cmd:
            a_max = engine.params.a_di_max_deg
            a_sel = 0.0 if a_sel < 0.0 else (a_max if a_sel > a_max else a_sel)
            pi.integral = a_sel - a_ff - pi.kp * (n_ref - n_t_rpm)
        self.limiter = limiter
        self.a_diz_deg = a_sel
        return a_sel
