"""A vectorised simulation of eq. 7 on a sample grid, for fast identification.

Every stage of the gas generator is a first-order lag behind a static characteristic, so
on a fine grid (the record's step split into ``substeps``) each is simulated exactly by
the discretisation of a first-order lag, a linear recursion that ``scipy.signal.lfilter``
runs in C: no ODE solver, no Python loop per sample.

* A_DI from A_DIZ: zero-order hold (the command is held over each record step), exact.
  A record that carries only the measured position A_DI (no command) gives A_DI itself,
  linear between samples (a measured, continuous quantity), and no regulator lag.
* G_F from f1(A_DI), n_T from f2(G_F), the imbalance lag z: first-order hold (input
  linear between fine-grid points), exact up to the curvature of the input within a
  fine step.
* The free turbine of eq. 7 (our reading, see :mod:`hilgw.plant.gas_turbine`) with a
  prescribed load power N_G(t): multiplying by n_FR, ``n dn/dt = P/T_NFR + K_N dz/dt``
  with ``P = N_E - N_G`` and ``dz/dt = (P - z)/T_N``, so ``n^2`` is linear in the
  parameters: ``n^2 = n0^2 + (2/T_NFR) * integral(P) + 2 K_N (z - z0)``, integrated by
  the trapezoid rule. (The plant's speed floor and overspeed knee lie outside any test
  record and are left out here.)

The static characteristics are corrected (ISO) tables, applied through the ambient's
similarity factors as the plant does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hilgw.errors import ConfigError
from hilgw.identification.records import FloatArray
from hilgw.plant.gas_turbine_params import GasGeneratorParams
from hilgw.plant.params import RisingTableParams


@dataclass(frozen=True)
class EngineConstants:
    """The dynamic coefficients of eq. 7 that identification estimates."""

    t_di_s: float
    t_gf_s: float
    t_nt_s: float
    t_nfr_w_s_per_rpm2: float  # J_total*(pi/30)^2
    k_n: float  # rpm^2/W
    t_n_s: float

    def as_dict(self) -> dict[str, float]:
        """The constants by name (for tables and YAML)."""
        return {
            "t_di_s": self.t_di_s,
            "t_gf_s": self.t_gf_s,
            "t_nt_s": self.t_nt_s,
            "t_nfr_w_s_per_rpm2": self.t_nfr_w_s_per_rpm2,
            "k_n": self.k_n,
            "t_n_s": self.t_n_s,
        }


class StaticMaps:
    """f1, f2, f3 as vectorised PCHIP interpolants, held outside their tables."""

    def __init__(self, gas_generator: GasGeneratorParams, speed_factor: float, flow_factor: float):
        from scipy.interpolate import PchipInterpolator

        def build(x: list[float], y: list[float]) -> tuple[Any, float, float]:
            return PchipInterpolator(np.asarray(x), np.asarray(y)), x[0], x[-1]

        g = gas_generator
        self.tables = gas_generator
        self._f1 = build(g.f1_fuel_flow.x, g.f1_fuel_flow.y)
        self._f2 = build(g.f2_gas_generator_speed.x, g.f2_gas_generator_speed.y)
        self._f3 = build(g.f3_available_power.x, g.f3_available_power.y)
        self.speed_factor = speed_factor
        self.flow_factor = flow_factor
        self.a_di_max_deg = g.a_di_max_deg

    def replaced(
        self, *, f2: RisingTableParams | None = None, f3: RisingTableParams | None = None
    ) -> StaticMaps:
        """These maps with f2 and/or f3 replaced (a trial point of a fit)."""
        update = {"f2_gas_generator_speed": f2, "f3_available_power": f3}
        tables = self.tables.model_copy(update={k: v for k, v in update.items() if v})
        return StaticMaps(tables, self.speed_factor, self.flow_factor)

    @staticmethod
    def _eval(f: tuple[Any, float, float], x: FloatArray) -> FloatArray:
        interpolant, lo, hi = f
        return np.asarray(interpolant(np.clip(x, lo, hi)), dtype=np.float64)

    def g_fs(self, a_di_deg: FloatArray) -> FloatArray:
        """G_FS = f1(A_DI) in kg/s."""
        return self._eval(self._f1, a_di_deg)

    def n_ts(self, g_f_kg_s: FloatArray) -> FloatArray:
        """n_TS = f2(G_F) in rpm, physical."""
        return self._eval(self._f2, g_f_kg_s / self.flow_factor) * self.speed_factor

    def n_e_w(self, n_t_rpm: FloatArray) -> FloatArray:
        """N_E = f3(n_T) in W, physical."""
        return 1000.0 * self._eval(self._f3, n_t_rpm / self.speed_factor) * self.flow_factor


def lag_zoh(u: FloatArray, step_s: float, t_s: float, x0: float) -> FloatArray:
    """First-order lag of ``u`` held over each step: x[k+1] = x[k] + (1-e)(u[k] - x[k])."""
    from scipy.signal import lfilter

    e = math.exp(-step_s / t_s)
    out, _ = lfilter([0.0, 1.0 - e], [1.0, -e], u, zi=[x0])
    return np.asarray(out, dtype=np.float64)


def lag_foh(u: FloatArray, step_s: float, t_s: float, x0: float) -> FloatArray:
    """First-order lag of ``u`` taken linear between samples (exact for such an input)."""
    from scipy.signal import lfilter

    r = step_s / t_s
    e = math.exp(-r)
    c = 1.0 - (1.0 - e) / r if r > 1e-9 else 0.5 * r
    out, _ = lfilter([c, 1.0 - e - c], [1.0, -e], u, zi=[x0 - c * u[0]])
    return np.asarray(out, dtype=np.float64)


@dataclass
class FineGrid:
    """The record's grid split into ``substeps``; inputs on it (A_DIZ held, N_G linear)."""

    step_s: float  # fine step
    substeps: int
    a_diz_deg: FloatArray
    load_power_w: FloatArray
    #: True when ``a_diz_deg`` is the measured regulator position A_DI, not the command
    position: bool = False
    #: measured initial states (A_DI, G_F, n_T) where known; else each starts steady
    start: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_record(
        cls,
        time_s: FloatArray,
        a_diz_deg: FloatArray,
        load_power_kw: FloatArray,
        substeps: int,
        *,
        position: bool = False,
        start: dict[str, float] | None = None,
    ) -> FineGrid:
        """Build the fine grid; the record must be equally spaced (within 1 %).

        With ``position`` the angle is the measured A_DI: taken linear between samples.
        ``start``: the measured initial states (a record need not start steady).
        """
        steps = np.diff(time_s)
        step = float(np.mean(steps))
        if np.max(np.abs(steps - step)) > 0.01 * step:
            raise ConfigError(
                "identification needs equally spaced samples (resample the record)",
                field="time_s",
            )
        m = substeps
        k = np.arange((time_s.size - 1) * m + 1) / m
        samples = np.arange(time_s.size)
        if position:
            a_fine = np.interp(k, samples, a_diz_deg)
        else:
            a_fine = np.append(np.repeat(a_diz_deg[:-1], m), a_diz_deg[-1])
        load_fine = 1000.0 * np.interp(k, samples, load_power_kw)
        return cls(step / m, m, a_fine, load_fine, position, dict(start or {}))

    def sample(self, fine: FloatArray) -> FloatArray:
        """The fine series at the record's sample times."""
        return fine[:: self.substeps]


def regulator(grid: FineGrid, maps: StaticMaps, t_di_s: float) -> FloatArray:
    """A_DI on the fine grid from its measured start (else steady); A_DIZ limited to the
    stroke as the plant does.

    A measured position (``grid.position``) is A_DI already: returned as it is.
    """
    a_diz = np.clip(grid.a_diz_deg, 0.0, maps.a_di_max_deg)
    if grid.position:
        return a_diz
    return lag_zoh(a_diz, grid.step_s, t_di_s, grid.start.get("a_di_deg", float(a_diz[0])))


def fuel_flow(grid: FineGrid, maps: StaticMaps, a_di_deg: FloatArray, t_gf_s: float) -> FloatArray:
    """G_F on the fine grid, from A_DI, from its measured start (else steady)."""
    g_fs = maps.g_fs(a_di_deg)
    return lag_foh(g_fs, grid.step_s, t_gf_s, grid.start.get("g_f_kg_s", float(g_fs[0])))


def gas_generator_speed(
    grid: FineGrid, maps: StaticMaps, g_f_kg_s: FloatArray, t_nt_s: float
) -> FloatArray:
    """n_T on the fine grid, from G_F, from its measured start (else steady)."""
    n_ts = maps.n_ts(g_f_kg_s)
    return lag_foh(n_ts, grid.step_s, t_nt_s, grid.start.get("n_t_rpm", float(n_ts[0])))


def free_turbine_speed(
    grid: FineGrid,
    imbalance_w: FloatArray,
    t_nfr: float,
    k_n: float,
    t_n_s: float,
    n_fr0_rpm: float,
) -> FloatArray:
    """n_FR on the fine grid from P = N_E - N_G (eq. 7, closed form in n^2)."""
    h = grid.step_s
    integral = np.concatenate(([0.0], np.cumsum(0.5 * h * (imbalance_w[1:] + imbalance_w[:-1]))))
    z = lag_foh(imbalance_w, h, t_n_s, float(imbalance_w[0]))
    square = n_fr0_rpm**2 + (2.0 / t_nfr) * integral + 2.0 * k_n * (z - z[0])
    return np.asarray(np.sqrt(np.maximum(square, 0.0)), dtype=np.float64)


def simulate(
    grid: FineGrid, maps: StaticMaps, constants: EngineConstants, n_fr0_rpm: float
) -> dict[str, FloatArray]:
    """Every output of eq. 7 at the record's samples, from the grid's start (else steady)."""
    a_di = regulator(grid, maps, constants.t_di_s)
    g_f = fuel_flow(grid, maps, a_di, constants.t_gf_s)
    n_t = gas_generator_speed(grid, maps, g_f, constants.t_nt_s)
    n_e = maps.n_e_w(n_t)
    n_fr = free_turbine_speed(
        grid,
        n_e - grid.load_power_w,
        constants.t_nfr_w_s_per_rpm2,
        constants.k_n,
        constants.t_n_s,
        n_fr0_rpm,
    )
    return {
        "a_di_deg": grid.sample(a_di),
        "g_f_kg_s": grid.sample(g_f),
        "n_t_rpm": grid.sample(n_t),
        "n_e_kw": grid.sample(n_e) / 1000.0,
        "n_fr_rpm": grid.sample(n_fr),
    }
