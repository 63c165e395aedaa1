"""The whole plant: gas generator, free turbine (eq. 7 or 8) and loading device.

One flat state vector (a list of floats) holds every state, each component owning a
slice of it, so the same ``evaluate`` serves the fixed-step integrator of the runtime and
``scipy.integrate.solve_ivp`` in the benchmarks: one set of equations, two integrators.

The fixed step is explicit Euler on these rates. Every time constant of the plant is at
least twice the solver step (checked when the plant is built), the rate limits and clamps
keep states physical, and a non-finite state raises :class:`~hilgw.errors.PlantError`
instead of propagating NaN.

The gas generator's discrete inputs (fuel shut-off valve, starter, igniter) and its one
discrete state, the flame, live on :attr:`Plant.gas_generator`; after each Euler step
:meth:`~hilgw.plant.gas_turbine.GasGenerator.update_flame` lights or extinguishes the
flame (a hybrid model: the rates see the flame as constant over a step).

Fault switches (:mod:`hilgw.plant.faults`) live on the plant (:attr:`Plant.faults`, the gas
turbine) and on the loading device (``device.faults``, the hydraulic brake);
:meth:`Plant.set_fault` sets either by name. The snapshot's ``torque_knm`` and ``n_g_kw``
are the bench's measurements: a device that measures its torque (the brake's load cell on
the torque arm) reports them, so they follow a drifting load cell, while
``shaft_torque_knm`` and ``shaft_power_kw`` are the true values the dynamics use.
"""

from __future__ import annotations

import math
from typing import Any

from hilgw.errors import ConfigError, PlantError
from hilgw.plant.ambient import Ambient
from hilgw.plant.faults import FaultSwitches, PlantFaults
from hilgw.plant.gas_turbine import RPM_TO_RAD_S, BenchFreeTurbine, FieldFreeTurbine, GasGenerator
from hilgw.plant.gas_turbine_params import GasTurbineParams
from hilgw.plant.loads.base import LoadingDevice

GG = 0  # offset of the gas generator's states
FT = 3  # offset of the free turbine's states


class Plant:
    """Gas turbine plus loading device, integrated with a fixed explicit step."""

    def __init__(
        self,
        engine: GasTurbineParams,
        device: LoadingDevice[Any, Any] | None,
        ambient: Ambient | None = None,
    ) -> None:
        ambient = ambient or Ambient()
        for attribute in ("commands", "faults"):  # no class default: LoadingDevice is generic
            if device is not None and not hasattr(device, attribute):
                raise ConfigError(
                    f"{type(device).__name__} sets no self.{attribute} in __init__ "
                    "(None when it has none)",
                    field="loading_device",
                )
        self.engine_params = engine
        self.gas_generator = GasGenerator(engine.gas_generator, ambient)
        self.device = device
        self.bench_turbine: BenchFreeTurbine | None = None
        self.field_turbine: FieldFreeTurbine | None = None
        if engine.model == "bench":
            if engine.free_turbine is None:
                raise ConfigError("model 'bench' (eq. 7) needs free_turbine", field="engine")
            if device is None:
                raise ConfigError("model 'bench' (eq. 7) needs a loading_device", field="engine")
            self.bench_turbine = BenchFreeTurbine(engine.free_turbine, device.inertia_kg_m2)
            turbine_names: tuple[str, ...] = BenchFreeTurbine.state_names
            self.inertia_kg_m2 = self.bench_turbine.inertia_kg_m2
        else:
            if engine.field_unit is None:
                raise ConfigError("model 'field' (eq. 8) needs field_unit", field="engine")
            self.field_turbine = FieldFreeTurbine(engine.field_unit, ambient)
            turbine_names = FieldFreeTurbine.state_names
            self.inertia_kg_m2 = self.field_turbine.inertia_kg_m2
        self.device_offset = FT + len(turbine_names)
        device_names = device.state_names if device is not None and engine.model == "bench" else ()
        self.state_names: tuple[str, ...] = (
            GasGenerator.state_names + turbine_names + tuple(device_names)
        )
        self.ambient = ambient
        self.a_diz_deg = 0.0
        #: the bench governor's limiter that holds the engine
        #: (:data:`hilgw.control.governor.LIMITER_CODES`; 0 = none), reported as
        #: ``governor_limiter`` so scenarios, channels and records see it
        self.governor_limiter = 0.0
        self.state = self.initial_state()
        self.evaluated_state = self.state
        self._rates = [0.0] * len(self.state_names)
        self._device_clamp = device.clamp if device is not None and self.uses_device else None
        self._a_di_max_deg = engine.gas_generator.a_di_max_deg
        # algebraic outputs of the last evaluate(), for controllers and snapshots
        self.n_e_w = 0.0
        self.load_torque_nm = 0.0

    # -- construction helpers --

    @property
    def uses_device(self) -> bool:
        """True for eq. 7, where the loading device produces the load."""
        return self.bench_turbine is not None

    def min_time_constant_s(self) -> float:
        """Smallest configured time constant, which bounds the solver step."""
        g = self.engine_params.gas_generator
        values = [g.t_di_s, g.t_gf_s, g.t_nt_s]
        if self.bench_turbine is not None:
            values.append(self.bench_turbine.params.t_n_s)
        if self.device is not None and self.uses_device:
            values.append(self.device.min_time_constant_s)
        return min(values)

    def initial_state(self) -> list[float]:
        """Standstill: regulator closed, no fuel, both shafts at rest, device empty."""
        turbine = [0.0, 0.0] if self.bench_turbine is not None else [0.0]
        device = self.device.initial_state() if self.device is not None and self.uses_device else []
        return [0.0, 0.0, 0.0, *turbine, *device]

    # -- faults and the fuel shut-off valve --

    @property
    def faults(self) -> PlantFaults:
        """The gas turbine's fault switches (the gas generator consults them)."""
        return self.gas_generator.faults

    @faults.setter
    def faults(self, faults: PlantFaults) -> None:
        self.gas_generator.faults = faults

    @property
    def device_faults(self) -> FaultSwitches | None:
        """The loading device's fault switches, if it declares any (the hydraulic brake)."""
        return self.device.faults if self.device is not None else None

    def set_fault(self, name: str, value: bool | float) -> None:
        """Set a fault switch of the plant or of its loading device by name (checked)."""
        device_faults = self.device_faults
        if device_faults is not None and name in device_faults.names:
            device_faults.set(name, value)
        else:
            self.faults.set(name, value)

    def clear_faults(self) -> None:
        """Every fault switch back to healthy."""
        self.faults.clear()
        if self.device_faults is not None:
            self.device_faults.clear()

    @property
    def fuel_shutoff_open(self) -> bool:
        """The fuel shut-off valve; closing it (a protection trip) cuts the fuel at once."""
        return self.gas_generator.fuel_shutoff_open

    @fuel_shutoff_open.setter
    def fuel_shutoff_open(self, is_open: bool) -> None:
        self.gas_generator.fuel_shutoff_open = is_open

    @property
    def flame_on(self) -> bool:
        """Combustion is established (lit only by the igniter: ``update_flame``)."""
        return self.gas_generator.flame_on

    @flame_on.setter
    def flame_on(self, lit: bool) -> None:
        self.gas_generator.flame_on = lit

    def set_ambient(self, ambient: Ambient) -> None:
        """Change the engine inlet conditions."""
        self.ambient = ambient
        self.gas_generator.set_ambient(ambient)
        if self.field_turbine is not None:
            self.field_turbine.set_ambient(ambient)

    # -- the equations --

    def evaluate(self, x: list[float], dx: list[float]) -> None:
        """All state rates at ``x`` with the commands held; caches N_E and the load torque."""
        a_max = self._a_di_max_deg
        a_diz = self.a_diz_deg
        a_diz = 0.0 if a_diz < 0.0 else (a_max if a_diz > a_max else a_diz)
        n_e_w = self.gas_generator.evaluate(x, GG, a_diz, dx)
        n_fr = x[FT]
        torque = 0.0
        bench_turbine = self.bench_turbine
        device = self.device
        if bench_turbine is not None and device is not None:
            torque = device.evaluate(x, self.device_offset, n_fr, dx)
            bench_turbine.evaluate(x, FT, n_e_w, torque, dx)
        elif self.field_turbine is not None:
            self.field_turbine.evaluate(x, FT, n_e_w, dx)
            load_w = self.field_turbine.implied_load_w(n_e_w, n_fr, dx[FT])
            torque = load_w / (n_fr * RPM_TO_RAD_S) if n_fr > 1.0 else 0.0
        self.n_e_w = n_e_w
        self.load_torque_nm = torque

    def step(self, dt_s: float) -> None:
        """Advance the state by one explicit Euler step of ``dt_s``.

        The state evaluated (the one at the start of the step) stays available with its
        outputs as :attr:`evaluated_state`, so a recorder can save it without evaluating
        the plant a second time.
        """
        dx = self._rates
        start = self.state
        self.evaluate(start, dx)
        # a comprehension, not map(add, ...): compiled (HILGW_MYPYC=1) it is a native loop,
        # where map calls operator.add through Python for every state (the program ran
        # 2.95 s against 2.11 s); interpreted, the two cost the same within the noise. zip
        # without strict=, which mypyc compiles as a Python call (both lists have one
        # entry per state, by construction)
        x = [v + dt_s * r for v, r in zip(start, dx)]  # noqa: B905
        self.clamp(x)
        self.gas_generator.update_flame(x, GG)
        self.state = x
        self.evaluated_state = start
        if not math.isfinite(sum(x)):
            bad = [n for n, v in zip(self.state_names, x, strict=True) if not math.isfinite(v)]
            raise PlantError(f"non-finite plant state {bad} (a model bug: please report it)")

    def clamp(self, x: list[float]) -> None:
        """Keep every state inside its physical range."""
        if x[GG] < 0.0:
            x[GG] = 0.0
        if x[GG + 1] < 0.0:
            x[GG + 1] = 0.0
        if x[GG + 2] < 0.0:
            x[GG + 2] = 0.0
        if x[FT] < 0.0:
            x[FT] = 0.0
        if self._device_clamp is not None:
            self._device_clamp(x, self.device_offset)

    def rates_for_solver(self, t: float, x: list[float]) -> list[float]:
        """``fun(t, y)`` for scipy's solve_ivp: the same equations as :meth:`step`."""
        x = [max(v, 0.0) if k < FT + 1 else v for k, v in enumerate(x)]
        dx = [0.0] * len(x)
        self.evaluate(x, dx)
        return dx

    # -- outputs --

    @property
    def n_fr_rpm(self) -> float:
        return self.state[FT]

    @property
    def n_t_rpm(self) -> float:
        return self.state[GG + 2]

    @property
    def shaft_power_w(self) -> float:
        """Power the load absorbs, N_G = M*w."""
        return self.load_torque_nm * self.state[FT] * RPM_TO_RAD_S

    def snapshot(self) -> dict[str, float]:
        """Every plant quantity with its unit in the key, at the current state."""
        self.evaluate(self.state, self._rates)
        return self._outputs(self.state)

    def snapshot_evaluated(self) -> dict[str, float]:
        """The snapshot of :attr:`evaluated_state`, from the outputs cached by :meth:`step`."""
        return self._outputs(self.evaluated_state)

    def _outputs(self, x: list[float]) -> dict[str, float]:
        gg = self.gas_generator
        g_f = x[GG + 1]
        n_t = x[GG + 2]
        out = {
            "a_diz_deg": self.a_diz_deg,
            "governor_limiter": self.governor_limiter,
            "a_di_deg": x[GG],
            "g_f_kg_s": x[GG + 1],
            "n_t_rpm": x[GG + 2],
            "n_t_corr_rpm": x[GG + 2] / self.ambient.speed_factor,
            "n_e_kw": self.n_e_w / 1000.0,
            "n_fr_rpm": x[FT],
            "n_g_kw": self.shaft_power_w / 1000.0,
            "torque_knm": self.load_torque_nm / 1000.0,
            "shaft_power_kw": self.shaft_power_w / 1000.0,
            "shaft_torque_knm": self.load_torque_nm / 1000.0,
            "ambient_c": self.ambient.temperature_c,
            "ambient_kpa": self.ambient.pressure_kpa,
            "egt_c": gg.egt_c(g_f, n_t),
            "flame_intensity": gg.flame_intensity(g_f, n_t),
            "starter_on": 1.0 if gg.starter_on else 0.0,
            "igniter_on": 1.0 if gg.igniter_on else 0.0,
            "fuel_shutoff_open": 1.0 if gg.fuel_shutoff_open else 0.0,
        }
        if self.device is not None and self.uses_device:
            # may replace torque_knm and n_g_kw by the device's own measurement of them
            out.update(self.device.measurements(x, self.device_offset, x[FT]))
        return out
