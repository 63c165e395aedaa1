"""An independent small simulator of the field gas pumping unit: the paper's eq. 8.

Written from the paper (Petrochenkov et al., Sustainability 2021, §4.2.2, eq. 8), not from
hilgw's code: it imports nothing from ``hilgw``. The gas generator is eq. 7's; the free
turbine drives the pipeline compressor, whose load is folded into a static characteristic::

    dA_DI/dt = (A_DIZ - A_DI)/T_DI;  G_FS = f1(A_DI);  dG_F/dt = (G_FS - G_F)/T_GF
    n_TS = f2(G_F);  dn_T/dt = (n_TS - n_T)/T_NT;   N_E = f3(n_T)
    n_FRZ = f4(N_E);  dn_FR/dt = (n_FRZ - n_FR)/(T_NFR' * n_FR)

Its characteristics are its own: analytic curves (:class:`Curves`), evaluated as they are,
not tabulated, so an identified table (PCHIP through steady points) can only meet them
where the records put steady points, and its T_NFR' is its own number. f2, f3 and f4 are
corrected (ISO) characteristics, applied through the similarity relations
n_c = n/sqrt(theta), G_c = G/(delta*sqrt(theta)), N_c = N/(delta*sqrt(theta)) at the
ambient the unit runs in (theta = T/288.15 K, delta = p/101.325 kPa); f1, the metering
valve, does not see the ambient. n_FR in the division is floored at ``n_floor_rpm``
(never reached in the tests).

The integrator is classic fourth-order Runge-Kutta (:meth:`FieldSim.run`). What it leaves
out: start-up, combustion limits, the governor (A_DIZ is an input), faults.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

#: the noise of a field unit's instruments (sigma), as the identification tests add it
NOISE = {"n_t_rpm": 5.0, "n_fr_rpm": 3.0, "g_f_kg_s": 0.002, "n_e_kw": 10.0, "a_di_deg": 0.02}


@dataclass(frozen=True)
class Curves:
    """The static characteristics, corrected (ISO) except f1: analytic, rising."""

    f1_linear: float = 0.0085  # G_FS = f1_linear*A + f1_square*A^2 [kg/s], A in deg
    f1_square: float = 0.00011
    f2_max_rpm: float = 11400.0  # n_TS = f2_max*(1 - exp(-G/f2_scale))
    f2_scale_kg_s: float = 0.21
    f3_zero_rpm: float = 6500.0  # N_E = f3_nominal*((n - f3_zero)/(f3_ref - f3_zero))^f3_power
    f3_ref_rpm: float = 10650.0
    f3_nominal_kw: float = 12500.0
    f3_power: float = 2.4
    f4_static_rpm: float = 2000.0  # n_FRZ = f4_static + f4_span*(N/f4_ref)^f4_power
    f4_span_rpm: float = 4200.0
    f4_ref_kw: float = 12000.0
    f4_power: float = 0.6

    def f1(self, a_deg: float) -> float:
        a = max(a_deg, 0.0)
        return self.f1_linear * a + self.f1_square * a * a

    def f1_inverse(self, g_kg_s: float) -> float:
        b, c = self.f1_linear, self.f1_square
        return (-b + math.sqrt(b * b + 4.0 * c * g_kg_s)) / (2.0 * c)

    def f2(self, g_kg_s: float) -> float:
        return self.f2_max_rpm * (1.0 - math.exp(-max(g_kg_s, 0.0) / self.f2_scale_kg_s))

    def f2_inverse(self, n_rpm: float) -> float:
        return -self.f2_scale_kg_s * math.log(1.0 - n_rpm / self.f2_max_rpm)

    def f3(self, n_rpm: float) -> float:
        share = (n_rpm - self.f3_zero_rpm) / (self.f3_ref_rpm - self.f3_zero_rpm)
        return self.f3_nominal_kw * share**self.f3_power if share > 0.0 else 0.0

    def f4(self, n_e_kw: float) -> float:
        share = max(n_e_kw, 0.0) / self.f4_ref_kw
        return self.f4_static_rpm + self.f4_span_rpm * share**self.f4_power


@dataclass(frozen=True)
class FieldParams:
    """Every number the simulator uses (units as named)."""

    curves: Curves = field(default_factory=Curves)
    t_di_s: float = 0.25
    t_gf_s: float = 0.12
    t_nt_s: float = 1.8
    t_nfr_s_per_rpm: float = 0.0011
    n_floor_rpm: float = 300.0
    ambient_c: float = 15.0
    ambient_kpa: float = 101.325

    @property
    def speed_factor(self) -> float:
        """Physical per corrected speed, sqrt(theta)."""
        return math.sqrt((self.ambient_c + 273.15) / 288.15)

    @property
    def flow_factor(self) -> float:
        """Physical per corrected fuel flow and power, delta*sqrt(theta)."""
        return self.ambient_kpa / 101.325 * self.speed_factor

    def power_kw(self, n_t_rpm: float) -> float:
        """N_E = f3(n_T), physical."""
        return self.curves.f3(n_t_rpm / self.speed_factor) * self.flow_factor

    def speed_target_rpm(self, n_e_kw: float) -> float:
        """n_FRZ = f4(N_E), physical."""
        return self.curves.f4(n_e_kw / self.flow_factor) * self.speed_factor

    def steady(self, a_di_deg: float) -> list[float]:
        """The state (A_DI, G_F, n_T, n_FR) at rest at a held angle."""
        g_f = self.curves.f1(a_di_deg)
        n_t = self.curves.f2(g_f / self.flow_factor) * self.speed_factor
        return [a_di_deg, g_f, n_t, self.speed_target_rpm(self.power_kw(n_t))]

    def angle_for_power(self, n_e_kw: float) -> float:
        """The held A_DIZ at which the unit delivers ``n_e_kw`` (physical) at rest."""
        sf, ff = self.speed_factor, self.flow_factor
        c = self.curves
        n_t = brentq(lambda n: c.f3(n) - n_e_kw / ff, c.f3_zero_rpm, c.f2_max_rpm - 1.0) * sf
        return c.f1_inverse(c.f2_inverse(n_t / sf) * ff)


class FieldSim:
    """Set :attr:`a_diz_deg`, then :meth:`run`; starts at rest at ``a_di_deg``."""

    def __init__(self, p: FieldParams, a_di_deg: float) -> None:
        self.p = p
        self.state = p.steady(a_di_deg)
        self.a_diz_deg = a_di_deg
        self.time_s = 0.0

    def rates(self, x: Sequence[float]) -> list[float]:
        p = self.p
        c = p.curves
        sf, ff = p.speed_factor, p.flow_factor
        a_di, g_f, n_t, n_fr = x
        n_ts = c.f2(g_f / ff) * sf
        target = p.speed_target_rpm(p.power_kw(n_t))
        return [
            (self.a_diz_deg - a_di) / p.t_di_s,
            (c.f1(a_di) - g_f) / p.t_gf_s,
            (n_ts - n_t) / p.t_nt_s,
            (target - n_fr) / (p.t_nfr_s_per_rpm * max(n_fr, p.n_floor_rpm)),
        ]

    def _rk4(self, dt: float) -> None:
        x = self.state
        k1 = self.rates(x)
        k2 = self.rates([v + 0.5 * dt * d for v, d in zip(x, k1, strict=True)])
        k3 = self.rates([v + 0.5 * dt * d for v, d in zip(x, k2, strict=True)])
        k4 = self.rates([v + dt * d for v, d in zip(x, k3, strict=True)])
        self.state = [
            v + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
            for v, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
        ]

    def sample(self) -> dict[str, float]:
        a_di, g_f, n_t, n_fr = self.state
        return {
            "time_s": self.time_s,
            "a_diz_deg": self.a_diz_deg,
            "a_di_deg": a_di,
            "g_f_kg_s": g_f,
            "n_t_rpm": n_t,
            "n_e_kw": self.p.power_kw(n_t),
            "n_fr_rpm": n_fr,
        }

    def run(self, duration_s: float, dt_s: float = 5e-3, every: int = 20) -> list[dict[str, float]]:
        """Integrate ``duration_s``; a sample every ``every`` steps, the first at the start."""
        samples = [self.sample()]
        start = self.time_s
        for k in range(1, round(duration_s / dt_s) + 1):
            self._rk4(dt_s)
            self.time_s = start + k * dt_s
            if k % every == 0:
                samples.append(self.sample())
        return samples


def program_record(
    p: FieldParams, angles_deg: Sequence[float], hold_s: float, sample_s: float = 0.1
) -> dict[str, np.ndarray]:
    """A program of held angles from rest at the first, sampled every ``sample_s``.

    Row k's A_DIZ is the command in effect from t_k on (the convention of hilgw's
    ``run.csv``): each level's last sample is the next level's first row.
    """
    dt_s = 5e-3
    every = round(sample_s / dt_s)
    sim = FieldSim(p, angles_deg[0])
    rows: list[dict[str, float]] = []
    for angle in angles_deg:
        sim.a_diz_deg = angle
        samples = sim.run(hold_s, dt_s, every)
        rows += samples[:-1]
    rows.append(sim.sample())
    return {name: np.array([row[name] for row in rows]) for name in rows[0]}


def noisy(
    record: dict[str, np.ndarray], seed: int, noise: dict[str, float] | None = None
) -> dict[str, np.ndarray]:
    """``record`` with white measurement noise on the measured columns (time, A_DIZ exact)."""
    rng = np.random.default_rng(seed)
    out = dict(record)
    for name, sigma in (NOISE if noise is None else noise).items():
        if name in out:
            out[name] = out[name] + rng.normal(0.0, sigma, out[name].size)
    return out
