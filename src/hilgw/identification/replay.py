"""Replay: recorded inputs (A_DIZ and the load power) fed through the plant model.

As in the paper's §5, the model is driven by the experimental gas-regulator angle and
load power, and its outputs are set beside the measured ones. The plant is the one the
bench runs (:class:`~hilgw.plant.plant.Plant`, same equations, same fixed-step integrator);
for eq. 7 the loading device is replaced by :class:`PrescribedLoad`, which absorbs the
recorded power (N_G/w as torque), with the inertia of the profile's device on the shaft.

What a record's row means (the convention ``run.csv`` is written to, see
:meth:`hilgw.scenarios.driver.ScenarioDriver._save_row`): every value of row k is of the
one instant t_k, inputs included. For a command that is a sample-and-hold of the command
at t_k, as a DAQ takes it: the value in effect from t_k on. The replay holds it over
[t_k, t_k+1) (zero-order hold) and takes the load power (a measured, continuous
quantity) linear between samples. That is exact wherever the command changes only at
sample instants (a program of held angles, a staircase step test, a controller clocked
with the recorder); a command that moves within a sample step (a closed-loop governor
recorded every 0.1 s) is replayed half a sample step late on average, which a record
taken at the solver step (``hilgw simulate --save-step`` equal to the solver step)
avoids. The free turbine integrates the power imbalance open loop (a prescribed power
gives it no restoring term), so n_FR is the output most sensitive to both: k = 1 below
(a prescribed torque) restores it.

Inputs between samples: A_DIZ is held (a sampled command), the load power is linear.
``speed_exponent`` k optionally makes the load follow the model's speed,
N_G = N_G,rec * (n_FR / n_FR,rec)^k (k = 3: a hydraulic brake at a fixed fill, Froude's
law), which keeps an open-loop replay from drifting when the record's power is biased;
k = 0 (the default) feeds the recorded power as the paper does.

The replay starts from the measured states where given (``start_state``), else from the
steady state at the first input (the static mode): the gas
generator at A_DIZ(0), the free turbine at the record's first n_FR, the imbalance lag at
the imbalance the record starts with (so a start slightly off balance gives no kick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hilgw.errors import ConfigError
from hilgw.identification.records import ANGLE, LOAD, OUTPUTS, FloatArray, Record
from hilgw.plant.ambient import Ambient
from hilgw.plant.loads.base import RPM_TO_RAD_S, LoadingDevice
from hilgw.plant.plant import FT, GG, Plant
from hilgw.profile.schema import Profile


class PrescribedLoad(LoadingDevice[None, None]):
    """A loading device that absorbs a given power (no states of its own)."""

    def __init__(self, inertia_kg_m2: float, n_floor_rpm: float = 300.0) -> None:
        self.commands = None
        self.faults = None
        self._inertia_kg_m2 = inertia_kg_m2
        self.n_floor_rpm = n_floor_rpm
        #: the power to absorb now, W (set by the caller before each step)
        self.power_w = 0.0
        #: the speed the power was recorded at and the exponent of the speed law
        self.reference_rpm = 0.0
        self.speed_exponent = 0.0

    @property
    def inertia_kg_m2(self) -> float:
        return self._inertia_kg_m2

    @property
    def min_time_constant_s(self) -> float:
        return math.inf

    def initial_state(self) -> list[float]:
        return []

    def evaluate(self, x: list[float], i: int, n_fr_rpm: float, dx: list[float]) -> float:
        power = self.power_w
        if self.speed_exponent and self.reference_rpm > 0.0:
            power *= (max(n_fr_rpm, 0.0) / self.reference_rpm) ** self.speed_exponent
        return power / (max(n_fr_rpm, self.n_floor_rpm) * RPM_TO_RAD_S)

    def clamp(self, x: list[float], i: int) -> None:
        return None

    def measurements(self, x: list[float], i: int, n_fr_rpm: float) -> dict[str, float]:
        return {}

    def steady_state(self, n_fr_rpm: float, torque_nm: float) -> list[float]:
        self.power_w = torque_nm * n_fr_rpm * RPM_TO_RAD_S
        return []


@dataclass
class ReplayResult:
    """Model outputs at the record's samples, and Theil's C_T for each measured output."""

    time_s: FloatArray
    model: dict[str, FloatArray]
    theil: dict[str, float] = field(default_factory=dict)


def _device_inertia(profile: Profile) -> float:
    from hilgw.plant.loads import build_device

    if profile.loading_device is None:
        return 0.0
    return build_device(profile.loading_device).inertia_kg_m2


def build_replay_plant(profile: Profile) -> tuple[Plant, PrescribedLoad | None]:
    """The profile's engine on a :class:`PrescribedLoad` (eq. 7) or alone (eq. 8)."""
    ambient = Ambient(profile.ambient.temperature_c, profile.ambient.pressure_kpa)
    if profile.engine.model == "field":
        return Plant(profile.engine, None, ambient), None
    ft = profile.engine.free_turbine
    floor = ft.n_floor_rpm if ft is not None else 300.0
    device = PrescribedLoad(_device_inertia(profile), floor)
    return Plant(profile.engine, device, ambient), device


def replay(
    record: Record,
    profile: Profile,
    *,
    solver_step_s: float | None = None,
    speed_exponent: float = 0.0,
    n_fr0_rpm: float | None = None,
    start_state: dict[str, float] | None = None,
) -> ReplayResult:
    """Feed the record's A_DIZ and load power through the profile's plant.

    ``start_state``: measured initial A_DI, G_F, n_T (any of them) in place of the
    steady state at the first input (a record that starts in a transient).

    Row k's A_DIZ is the command in effect from t_k on and is held until t_k+1 (the
    module's convention, which ``run.csv`` follows); the model's outputs are taken at
    the record's instants, from the state at t_k.
    """
    from hilgw.analysis.adequacy import theil_u

    plant, device = build_replay_plant(profile)
    a_diz = record.column(ANGLE)
    time_s = record.time_s
    n_meas = record.columns.get("n_fr_rpm")
    load_kw = record.column(LOAD) if device is not None else np.zeros_like(time_s)
    if speed_exponent and n_meas is None:
        raise ConfigError(
            "a speed-dependent load needs the recorded n_fr_rpm", source=record.source
        )
    from hilgw.runtime.bench import check_step  # the one step check every command runs

    dt = solver_step_s or profile.simulation.solver_step_s
    check_step(profile, dt, "simulation.solver_step_s", plant=plant)
    _start_steady(plant, device, record, float(a_diz[0]), float(load_kw[0]), n_fr0_rpm)
    if start_state:
        _start_measured(plant, device, start_state, float(load_kw[0]))
    if device is not None:
        device.speed_exponent = speed_exponent
    rows: list[dict[str, float]] = []
    for k in range(time_s.size - 1):
        interval = float(time_s[k + 1] - time_s[k])
        substeps = max(1, round(interval / dt))
        h = interval / substeps
        plant.a_diz_deg = float(a_diz[k])
        for j in range(substeps):
            if device is not None:
                share = j / substeps
                device.power_w = 1000.0 * (load_kw[k] + share * (load_kw[k + 1] - load_kw[k]))
                if n_meas is not None:
                    device.reference_rpm = float(n_meas[k] + share * (n_meas[k + 1] - n_meas[k]))
            plant.step(h)
            if j == 0:
                rows.append(plant.snapshot_evaluated())
    plant.a_diz_deg = float(a_diz[-1])
    if device is not None:
        device.power_w = 1000.0 * float(load_kw[-1])
        if n_meas is not None:
            device.reference_rpm = float(n_meas[-1])
    rows.append(plant.snapshot())
    model = {name: np.array([row[name] for row in rows]) for name in OUTPUTS}
    theil = {
        name: theil_u(record.columns[name], model[name]) for name in OUTPUTS if record.has(name)
    }
    return ReplayResult(time_s=time_s, model=model, theil=theil)


def _start_steady(
    plant: Plant,
    device: PrescribedLoad | None,
    record: Record,
    a_diz_deg: float,
    load_kw: float,
    n_fr0_rpm: float | None,
) -> None:
    """The static mode at the first input: gas generator steady at A_DIZ(0)."""
    gg = plant.gas_generator
    a_max = gg.params.a_di_max_deg
    a0 = min(max(a_diz_deg, 0.0), a_max)
    a_di, g_f, n_t = gg.steady_from_angle(a0)
    x = plant.initial_state()
    x[GG : GG + 3] = [a_di, g_f, n_t]
    n_e_w = gg.available_power_w(n_t)
    if plant.field_turbine is not None:
        x[FT] = plant.field_turbine.speed_target_rpm(n_e_w) if n_fr0_rpm is None else n_fr0_rpm
    else:
        if n_fr0_rpm is None:
            if not record.has("n_fr_rpm"):
                raise ConfigError(
                    "the bench model (eq. 7) needs the starting free-turbine speed: give a "
                    "column n_fr_rpm or the starting speed",
                    source=record.source,
                    field="n_fr_rpm",
                )
            n_fr0_rpm = float(record.columns["n_fr_rpm"][0])
        x[FT] = n_fr0_rpm
        x[FT + 1] = n_e_w - 1000.0 * load_kw  # the imbalance the record starts with
    plant.a_diz_deg = a0
    plant.state = x
    if device is not None:
        device.power_w = 1000.0 * load_kw


def _start_measured(
    plant: Plant, device: PrescribedLoad | None, start: dict[str, float], load_kw: float
) -> None:
    """The gas generator's states from ``start`` where given (the rest stays steady)."""
    x = list(plant.state)
    for offset, name in enumerate(("a_di_deg", "g_f_kg_s", "n_t_rpm")):
        if name in start:
            x[GG + offset] = start[name]
    if device is not None and plant.field_turbine is None:
        x[FT + 1] = plant.gas_generator.available_power_w(x[GG + 2]) - 1000.0 * load_kw
    plant.state = x
