"""The bench: plant and internal reference controllers, built from one profile.

``Bench.step()`` advances everything by one solver step: governor -> A_DIZ, loading-system
controller -> torque demand -> device torque loop -> device commands, then the plant.
Measurements reach the controllers one solver step late, as on a sampled controller.
``Bench.set_steady()`` is the paper's static mode: it solves the steady state for an
operating point and initialises plant and controllers there, bumplessly (a running
engine: flame lit, the start sequence in ``running``).

The fuel is the start sequence's (:mod:`hilgw.control.start_sequence`) until the engine
runs at idle: from standstill only a start (``start`` command, a program's start step)
cranks, purges, lights and accelerates it; the governor then takes over. While the
sequence owns the fuel the governor is not stepped (it is preset at the hand-over). The
governor gets the measured gas-generator speed and the exhaust-gas temperature (its T4
limiter); the limiter that holds the engine goes to the plant's snapshot
(``governor_limiter``).
Every Bench owns its objects; two benches in one process share nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from hilgw.control.dynamometer import DynamometerController
from hilgw.control.governor import LIMITER_CODES, Governor
from hilgw.control.start_sequence import StartSequence
from hilgw.control.torque_loops import TorqueLoop, torque_loop_for
from hilgw.errors import ConfigError, OperatingPointError
from hilgw.plant.ambient import Ambient
from hilgw.plant.gas_turbine import RPM_TO_RAD_S, GasGenerator
from hilgw.plant.loads import build_device
from hilgw.plant.plant import FT, GG, Plant
from hilgw.profile.schema import Profile

#: explicit Euler needs at least this many steps per time constant to stay stable
MIN_STEPS_PER_TIME_CONSTANT = 2.0


@dataclass(frozen=True, slots=True)
class StepProblem:
    """A fixed step too long for the plant: ``field`` is the step's setting (the one that
    applies where the bench runs), ``time_constant_field`` the constant it fails."""

    field: str
    message: str
    time_constant_field: str


def build_plant(profile: Profile, ambient: Ambient | None = None) -> Plant:
    """The profile's plant (gas turbine and loading device), as a bench builds it."""
    device = build_device(profile.loading_device) if profile.loading_device else None
    return Plant(profile.engine, device, ambient)


def _named_time_constants(profile: Profile) -> list[tuple[str, float]]:
    """The plant's time constants with their dotted profile fields, so a step problem can
    name the one to edit (:meth:`Plant.min_time_constant_s` knows only the values).

    The engine's are listed; a loading device's are found by name (every
    ``*time_constant_s`` setting of its parameters), so a new device kind needs no entry
    here (devices declare themselves: :mod:`hilgw.plant.loads.base`).
    """
    engine = profile.engine
    g = engine.gas_generator
    named = [
        ("engine.gas_generator.t_di_s", g.t_di_s),
        ("engine.gas_generator.t_gf_s", g.t_gf_s),
        ("engine.gas_generator.t_nt_s", g.t_nt_s),
    ]
    if engine.model == "bench":
        if engine.free_turbine is not None:
            named.append(("engine.free_turbine.t_n_s", engine.free_turbine.t_n_s))
        if profile.loading_device is not None:
            named += _time_constant_fields(profile.loading_device, "loading_device")
    return named


def _time_constant_fields(params: BaseModel, where: str) -> list[tuple[str, float]]:
    """Every ``*time_constant_s`` number in ``params`` and its sections, in field order."""
    found: list[tuple[str, float]] = []
    for name, value in params:
        if isinstance(value, BaseModel):
            found += _time_constant_fields(value, f"{where}.{name}")
        elif name.endswith("time_constant_s") and isinstance(value, int | float):
            found.append((f"{where}.{name}", float(value)))
    return found


def smallest_time_constant(profile: Profile, plant: Plant | None = None) -> tuple[str, float]:
    """(dotted field, value in s) of the plant's smallest time constant.

    The value is the plant's own (:meth:`Plant.min_time_constant_s`, which the step must
    resolve); the field is the profile setting that holds it, or the plant's section
    when no named setting matches (a new device kind not listed here yet).
    """
    plant = plant or build_plant(profile)
    t_min_s = plant.min_time_constant_s()
    for field, value_s in _named_time_constants(profile):
        if value_s == t_min_s:
            return field, t_min_s
    return ("loading_device" if profile.loading_device else "engine"), t_min_s


def step_problem(
    profile: Profile,
    step_s: float,
    step_field: str,
    *,
    what: str = "solver step",
    plant: Plant | None = None,
) -> StepProblem | None:
    """The problem of integrating ``profile``'s plant with the fixed step ``step_s`` (set
    by ``step_field``), or None when the step resolves every time constant.

    One check for every place a bench is built or a profile is checked
    (:class:`Bench`, :mod:`hilgw.validation`), so ``hilgw profile check`` and
    the bench refuse the same profiles with the same words.
    """
    constant_field, t_min_s = smallest_time_constant(profile, plant)
    if step_s * MIN_STEPS_PER_TIME_CONSTANT <= t_min_s:
        return None
    return StepProblem(
        step_field,
        f"{what} {step_s} s is too long for the plant's smallest time constant {t_min_s} s, "
        f"{constant_field} (need at most {t_min_s / MIN_STEPS_PER_TIME_CONSTANT} s)",
        constant_field,
    )


def check_step(
    profile: Profile,
    step_s: float,
    step_field: str,
    *,
    what: str = "solver step",
    plant: Plant | None = None,
) -> None:
    """Raise the :func:`step_problem` of ``step_s``, if any, as a ConfigError."""
    problem = step_problem(profile, step_s, step_field, what=what, plant=plant)
    if problem is not None:
        raise ConfigError(problem.message, field=problem.field)


class Bench:
    """One bench in one process."""

    def __init__(
        self,
        profile: Profile,
        ambient: Ambient | None = None,
        solver_step_s: float | None = None,
        *,
        step_field: str | None = None,
    ) -> None:
        """``solver_step_s`` overrides the profile's ``simulation.solver_step_s``;
        ``step_field`` names the setting it came from in a refusal (by default
        ``runtime.plant_step_s`` when it is that value, as in a live gateway)."""
        self.profile = profile
        self.ambient = ambient or Ambient(
            profile.ambient.temperature_c, profile.ambient.pressure_kpa
        )
        self.device = build_device(profile.loading_device) if profile.loading_device else None
        self.plant = Plant(profile.engine, self.device, self.ambient)
        self.dt_s = solver_step_s or profile.simulation.solver_step_s
        if step_field is None:
            if solver_step_s is None or solver_step_s == profile.simulation.solver_step_s:
                step_field = "simulation.solver_step_s"
            elif solver_step_s == profile.runtime.plant_step_s:
                step_field = "runtime.plant_step_s"
            else:
                step_field = "solver_step_s"
        check_step(profile, self.dt_s, step_field, plant=self.plant)
        controllers = profile.controllers
        # the governor carries its own copy of the engine model, never the plant's object
        engine_model = GasGenerator(profile.engine.gas_generator, self.ambient)
        self.governor = Governor(controllers.governor, engine_model)
        self.dyno = DynamometerController(controllers.dynamometer)
        #: the bench control system's start/stop sequence: it owns the fuel until idle
        self.sequence = StartSequence(controllers.start_sequence, self.plant, self.governor)
        self.torque_loop: TorqueLoop | None = None
        if self.device is not None and self.plant.uses_device:
            self.torque_loop = torque_loop_for(self.device, controllers.torque_loop)
        self.time_s = 0.0
        self.steps = 0
        #: the governor's T4 sample and how many solver steps it is held
        self._egt_every = max(1, round(controllers.governor.egt_sample_s / self.dt_s))
        self._egt_c = self.ambient.temperature_c
        self.torque_demand_nm = 0.0
        #: called once after the next control step, then dropped: a scenario completes the
        #: row it saved with the commands that step computed
        #: (:meth:`~hilgw.scenarios.driver.ScenarioDriver._save_row`)
        self.after_next_control: list[Callable[[], None]] = []

    def set_ambient(self, ambient: Ambient) -> None:
        """Change the engine inlet conditions for plant and governor alike."""
        self.ambient = ambient
        self.plant.set_ambient(ambient)
        self.governor.engine.set_ambient(ambient)

    def control(self) -> None:
        """One step of the internal controllers: new commands from the last measurements."""
        dt = self.dt_s
        plant = self.plant
        sequence = self.sequence
        state = plant.state
        if sequence.state != "running":  # sequence.owns_fuel, without the property call
            plant.a_diz_deg = sequence.update(dt, self.time_s)
            plant.governor_limiter = 0.0
        else:
            gg = plant.gas_generator
            governor = self.governor
            if self.steps % self._egt_every == 0:  # T4 sampled at the governor's rate
                self._egt_c = gg.egt_c(state[GG + 1], state[GG + 2])
            plant.a_diz_deg = governor.update(dt, state[GG + 2], self._egt_c)
            plant.governor_limiter = LIMITER_CODES[governor.limiter]
            if not gg.flame_on:
                sequence.watch(self.time_s)
        torque_loop = self.torque_loop
        if torque_loop is not None:
            n_fr = state[FT]
            demand = self.dyno.update(dt, n_fr)
            self.torque_demand_nm = demand
            torque_loop.update(dt, demand, plant.load_torque_nm, n_fr)

    def step(self) -> None:
        """Advance controllers and plant by one solver step."""
        self.control()
        if self.after_next_control:
            hooks = self.after_next_control
            self.after_next_control = []
            for hook in hooks:
                hook()
        self.plant.step(self.dt_s)
        self.steps += 1
        self.time_s = self.steps * self.dt_s

    def step_to(self, steps: int) -> None:
        """Step until :attr:`steps` reaches ``steps`` (the loop inside the bench, so a
        compiled bench runs it natively)."""
        while self.steps < steps:
            self.step()

    def run_for(self, duration_s: float) -> None:
        """Step for ``duration_s`` (rounded to whole solver steps)."""
        for _ in range(round(duration_s / self.dt_s)):
            self.step()

    # -- static mode --

    def set_steady(
        self,
        *,
        speed_rpm: float | None = None,
        power_kw: float | None = None,
        a_diz_deg: float | None = None,
    ) -> dict[str, Any]:
        """Solve the steady state and initialise plant and controllers there.

        Give the free-turbine speed and either the power or the gas-regulator angle (for a
        field unit, eq. 8, the speed follows from the power and may be left out). The
        governor is left holding that power (or angle), the loading-system controller that
        speed. Returns the plant snapshot.
        """
        if (power_kw is None) == (a_diz_deg is None):
            raise OperatingPointError("give exactly one of power_kw and a_diz_deg")
        plant = self.plant
        gg = plant.gas_generator
        if a_diz_deg is not None:
            if not 0.0 <= a_diz_deg <= gg.params.a_di_max_deg:
                raise OperatingPointError(
                    f"A_DIZ {a_diz_deg} deg is outside 0..{gg.params.a_di_max_deg} deg"
                )
            a_di, g_f, n_t = gg.steady_from_angle(a_diz_deg)
            n_e_w = gg.available_power_w(n_t)
        else:
            power = power_kw if power_kw is not None else 0.0
            n_e_w = power * 1000.0
            corrected_max = gg.f3.ys[-1] * gg.flow_factor * 1000.0
            if not 0.0 <= n_e_w <= corrected_max:
                raise OperatingPointError(
                    f"{power} kW is outside the engine's 0..{corrected_max / 1000:.0f} kW"
                )
            a_di, g_f, n_t = gg.steady_state(n_e_w)
        x = plant.initial_state()
        x[GG : GG + 3] = [a_di, g_f, n_t]
        if plant.field_turbine is not None:
            n_fr = plant.field_turbine.speed_target_rpm(n_e_w)
            if speed_rpm is not None and abs(speed_rpm - n_fr) > 1.0:
                raise OperatingPointError(
                    f"a field unit (eq. 8) runs at {n_fr:.0f} rpm at {n_e_w / 1000:.0f} kW, "
                    f"not {speed_rpm:.0f} rpm"
                )
            x[FT] = n_fr
        else:
            if speed_rpm is None or speed_rpm <= 0.0:
                raise OperatingPointError("the bench model (eq. 7) needs a positive speed_rpm")
            if self.device is None:
                raise ConfigError("the bench model needs a loading device", field="loading_device")
            torque_nm = n_e_w / (speed_rpm * RPM_TO_RAD_S)
            x[FT] = speed_rpm
            x[FT + 1] = 0.0  # no imbalance, so its lag state is zero
            x[plant.device_offset :] = self.device.steady_state(speed_rpm, torque_nm)
        plant.a_diz_deg = a_di
        plant.state = x
        plant.flame_on = True
        self.sequence.set_running()
        snapshot = plant.snapshot()
        self._preset_controllers(a_diz_deg, power_kw, n_t, x[FT])
        return snapshot

    def _preset_controllers(
        self, a_diz_deg: float | None, power_kw: float | None, n_t_rpm: float, n_fr_rpm: float
    ) -> None:
        governor = self.governor
        if a_diz_deg is not None:
            governor.set_mode("angle", a_diz_deg)
        else:
            governor.set_mode("power", power_kw or 0.0)
            governor.preset(n_t_rpm, self.plant.a_diz_deg)
        if self.torque_loop is not None:
            torque = self.plant.load_torque_nm
            self.dyno.set_mode("speed", speed_rpm=n_fr_rpm)
            self.dyno.speed_ref.value = n_fr_rpm
            self.dyno.demand.value = torque
            self.dyno.speed_pi.preset(torque)
            self.torque_demand_nm = torque
            self.torque_loop.preset()
