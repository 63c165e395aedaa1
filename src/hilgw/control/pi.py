"""Small discrete building blocks: a PI controller with anti-windup and a rate limiter."""

from __future__ import annotations


class PiController:
    """u = feedforward + kp*e + integral, clamped to [out_min, out_max].

    The integral is clamped so the output never sits beyond its limits (anti-windup by
    conditional clamping), so a saturated loop recovers without overshoot from windup.
    """

    __slots__ = ("integral", "kp", "out_max", "out_min", "ti_s")

    def __init__(self, kp: float, ti_s: float, out_min: float, out_max: float) -> None:
        self.kp = kp
        self.ti_s = ti_s
        self.out_min = out_min
        self.out_max = out_max
        self.integral = 0.0

    def update(self, error: float, dt_s: float, feedforward: float = 0.0) -> float:
        """One controller step; returns the clamped output."""
        # runs several times per solver step: each attribute read once, and kp*error
        # reused (the integral's increment is (kp*error)*dt/ti, the same product first)
        proportional = self.kp * error
        integral = self.integral + proportional * dt_s / self.ti_s
        out_min = self.out_min
        out_max = self.out_max
        low = out_min - feedforward - proportional
        high = out_max - feedforward - proportional
        if integral > high:
            integral = high
        elif integral < low:
            integral = low
        self.integral = integral
        out = feedforward + proportional + integral
        return out_min if out < out_min else (out_max if out > out_max else out)

    def preset(self, output: float, feedforward: float = 0.0) -> None:
        """Initialise the integral so the output is ``output`` at zero error (bumpless)."""
        self.integral = output - feedforward


class RateLimiter:
    """Moves ``value`` toward a target at no more than ``rate_per_s``."""

    __slots__ = ("rate_per_s", "value")

    def __init__(self, rate_per_s: float, value: float = 0.0) -> None:
        self.rate_per_s = rate_per_s
        self.value = value

    def update(self, target: float, dt_s: float) -> float:
        """Advance one step toward ``target``."""
        step = self.rate_per_s * dt_s
        value = self.value
        delta = target - value
        if delta > step:
            value += step
        elif delta < -step:
            value -= step
        else:
            value = target
        self.value = value
        return value
