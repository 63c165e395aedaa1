"""Loading-system (dynamometer) controller: a loading mode becomes a torque demand.

Modes (paper §2.2.2): ``speed`` (n = const: PI on free-turbine speed), ``torque``
(M = const), ``power`` (N = const: M = N/w) and ``cubic`` (N = c*n^3, the gas-compressor
law, given by one reference point), plus ``off`` (no load demanded, the device unloads).
In the test modes the bench control system computes the speed to hold and hands it over
(paper §4.1); the speed setpoint is rate limited here. A device-specific torque loop
(:mod:`hilgw.control.torque_loops`) then drives the device's actuators.

Mode steps without overshoot. A Table-2 mode step changes the engine's mode and the
speed to hold together; the engine's new power arrives within a few seconds (its n_T
ramp), the speed setpoint ramps for 9-24 s. A plain PI holds the speed on its ramp by
its proportional part while the integral lags behind the torque the new mode needs, so
the speed ran on past the new setpoint when the ramp stopped (up to 133 rpm; the +45 °C
step into maximum peaked 48 rpm below the 7,250 rpm trip). The integral is therefore
moved along the load law as the setpoint ramps: in the steady states of a test program
the engine drives its gas compressor's law N ∝ n³ (Table 1's powers; Table 2's torque
bands sit on M ∝ n²), so the torque the speed loop expects at the ramped setpoint is
M·(n_ref/n_ref,old)^k, k = ``load_law_exponent`` (2; 0 holds the torque instead). The
integral then starts each mode near its new torque and the PI only trims the
difference: the speed approaches the new setpoint from its own side (every Table-2 step
at +15, -60 and +45 °C: no measurable overshoot, the bound tested is 30 rpm, see
tests/test_mode_steps.py). With the brake's faster torque loop the proportional gain
is 15 N*m/rpm (was 6); 40 rings. Below ``min_speed_for_power_rpm`` no law is applied (start-up
from and braking to standstill). The integral stays clamped to the output range
(anti-windup, :class:`~hilgw.control.pi.PiController`).
"""

from __future__ import annotations

import math
from typing import Literal

from hilgw.control.dynamometer_params import DynamometerParams
from hilgw.control.pi import PiController, RateLimiter

DynoMode = Literal["off", "speed", "torque", "power", "cubic"]
RPM_TO_RAD_S = math.pi / 30.0


class DynamometerController:
    """``update`` returns the torque demand in N*m."""

    def __init__(self, params: DynamometerParams) -> None:
        self.params = params
        self.mode: DynoMode = "off"
        self.speed_rpm = 0.0
        self.torque_nm = 0.0
        self.power_w = 0.0
        self.cubic_ref_speed_rpm = 1.0
        max_nm = params.max_torque_knm * 1000.0
        # what update() reads on every step (the parameters are frozen)
        self._max_torque_nm = max_nm
        self._min_speed_for_power_rpm = params.min_speed_for_power_rpm
        self._load_law_exponent = params.load_law_exponent
        self.speed_pi = PiController(params.speed_kp_nm_per_rpm, params.speed_ti_s, 0.0, max_nm)
        self.speed_ref = RateLimiter(params.speed_rate_rpm_s)
        self.demand = RateLimiter(params.torque_rate_knm_s * 1000.0)

    def set_mode(
        self,
        mode: DynoMode,
        *,
        speed_rpm: float = 0.0,
        torque_nm: float = 0.0,
        power_w: float = 0.0,
        speed_rate_rpm_s: float | None = None,
    ) -> None:
        """Select a mode. ``cubic`` takes ``power_w`` at ``speed_rpm`` as its reference.

        ``speed_rate_rpm_s`` overrides the speed setpoint ramp for this mode.
        """
        self.speed_ref.rate_per_s = speed_rate_rpm_s or self.params.speed_rate_rpm_s
        if mode == "speed" and self.mode != "speed":
            self.speed_pi.preset(self.demand.value)
        self.mode = mode
        self.speed_rpm = speed_rpm
        self.torque_nm = torque_nm
        self.power_w = power_w
        if mode == "cubic":
            self.cubic_ref_speed_rpm = max(speed_rpm, 1.0)

    def update(self, dt_s: float, n_fr_rpm: float) -> float:
        """One controller step from the measured free-turbine speed."""
        mode = self.mode
        if mode == "speed":
            ramp = self.speed_ref
            old_ref = ramp.value
            n_ref = ramp.update(self.speed_rpm, dt_s)
            floor = self._min_speed_for_power_rpm
            exponent = self._load_law_exponent
            if n_ref != old_ref and old_ref > floor and n_ref > floor and exponent:
                # the torque the new speed needs along the load law (module docstring)
                self.speed_pi.integral *= (n_ref / old_ref) ** exponent
            demand = self.speed_pi.update(n_fr_rpm - n_ref, dt_s)
            self.demand.value = demand  # the speed loop is not ramp limited itself
            return demand
        self.speed_ref.value = n_fr_rpm
        if mode == "torque":
            target = self.torque_nm
        elif mode == "power":
            omega = max(n_fr_rpm, self._min_speed_for_power_rpm) * RPM_TO_RAD_S
            target = self.power_w / omega
        elif mode == "cubic":
            ratio = max(n_fr_rpm, 0.0) / self.cubic_ref_speed_rpm
            omega_ref = self.cubic_ref_speed_rpm * RPM_TO_RAD_S
            target = self.power_w / omega_ref * ratio * ratio
        else:
            target = 0.0
        return self.demand.update(min(max(target, 0.0), self._max_torque_nm), dt_s)
