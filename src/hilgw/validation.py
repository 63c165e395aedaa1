"""One validation pass over a profile, the same for ``profile check``, ``run``,
``simulate`` and ``steady``.

Before this pass a profile could pass ``hilgw profile check`` and still be refused when
a bench was built (a solver step too long for a time constant), and the refusal named a
setting that did not apply (``simulation.solver_step_s`` in a live run, which steps the
plant with ``runtime.plant_step_s``). Now every command runs :func:`profile_problems`
for its purpose before it builds anything, and ``profile check`` runs it for every
purpose, so what ``check`` accepts the commands accept.

A pass collects every problem instead of stopping at the first: the pydantic schema, the
generated views (:func:`hilgw.profile.artifacts.build_artifacts`: channel registry, CAN
layout, register map, Zenoh keys, protection channels) and the fixed-step checks of the
purpose (:func:`hilgw.runtime.bench.step_problem`, the check the bench itself raises).
Each :class:`Problem` names the file, the line of the field in it and the dotted field,
as ``device_profiles/x.yaml:23: engine.gas_generator.t_di_s: ...``. A profile that does
not come from a file (built in code) is reported as ``<embedded>``, without lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

from hilgw.errors import ConfigError
from hilgw.profile.loader import (
    DEFAULT_PROFILE,
    FieldLines,
    line_of,
    resolve,
    resolve_profile,
    schema_problems,
)
from hilgw.profile.problems import Problem, ProfileError
from hilgw.profile.schema import Profile

#: what a profile is checked for: a live ``run`` (the runtime's ``plant_step_s``), an
#: offline ``simulate`` (``simulation.solver_step_s``), the static mode ``steady``, or
#: ``check``: every one of them
Purpose = Literal["run", "simulate", "steady", "check"]
#: the purposes ``check`` covers
COMMANDS: tuple[Purpose, ...] = ("run", "simulate", "steady")
#: the source named for a profile that comes from no file
EMBEDDED = "<embedded>"


@dataclass(frozen=True, slots=True)
class _Step:
    """The fixed step a purpose integrates the plant with, and the setting it comes from."""

    step_s: float
    field: str
    what: str


def _steps(
    profile: Profile, purpose: Purpose, solver_step_s: float | None
) -> list[tuple[Purpose, _Step]]:
    """The step of each purpose covered by ``purpose`` (``check``: all of them)."""
    simulation = profile.simulation
    offline = (
        _Step(solver_step_s, "--solver-step", "solver step")
        if solver_step_s is not None
        else _Step(simulation.solver_step_s, "simulation.solver_step_s", "solver step")
    )
    by_purpose: dict[Purpose, _Step] = {
        "run": _Step(profile.runtime.plant_step_s, "runtime.plant_step_s", "plant step"),
        "simulate": offline,
        # the static mode builds a bench with the profile's solver step
        "steady": _Step(simulation.solver_step_s, "simulation.solver_step_s", "solver step"),
    }
    covered = COMMANDS if purpose == "check" else (purpose,)
    return [(p, by_purpose[p]) for p in covered]


def _settings_problems(
    profile: Profile, solver_step_s: float | None, save_step_s: float | None
) -> list[tuple[str, str, str | None]]:
    """The paper's step rule (solver step <= save step, save a whole multiple) for an
    offline run, before the scenario (and so the simulation time) is known."""
    from hilgw.errors import SimulationSettingsError
    from hilgw.runtime.settings import SimulationSettings

    solver = solver_step_s or profile.simulation.solver_step_s
    save = save_step_s or profile.simulation.save_step_s
    fields = {
        "solver_step_s": "--solver-step" if solver_step_s else "simulation.solver_step_s",
        "save_step_s": "--save-step" if save_step_s else "simulation.save_step_s",
    }
    try:
        SimulationSettings(solver, save, save)
    except SimulationSettingsError as exc:
        field = fields.get(exc.field, exc.field)
        return [(field, exc.reason, None)]
    return []


def profile_problems(
    profile: Profile,
    purpose: Purpose,
    *,
    source: str | None = None,
    lines: FieldLines | None = None,
    solver_step_s: float | None = None,
    save_step_s: float | None = None,
) -> list[Problem]:
    """Every problem of a schema-valid ``profile`` for ``purpose``, without building a
    bench: the generated views' problems and the fixed-step checks.

    ``source`` is the file the profile came from (None: ``<embedded>``), ``lines`` its
    field lines (:func:`hilgw.profile.loader.read_yaml_with_lines`);
    ``solver_step_s``/``save_step_s`` are ``simulate``'s ``--solver-step``/``--save-step``.
    """
    from hilgw.profile.artifacts import build_artifacts
    from hilgw.runtime.bench import build_plant, step_problem

    where = source or EMBEDDED
    found: list[tuple[str, str, str | None]] = []  # field, message, field whose line
    try:
        found += [(f, m, None) for f, m in build_artifacts(profile, where).problems]
    except ConfigError as exc:  # the channel registry raises with all of its problems
        found += [(f, m, None) for f, m in exc.problems]
    try:
        plant = build_plant(profile)
    except ConfigError as exc:
        found += [(f, m, None) for f, m in exc.problems]
    else:
        commands: dict[tuple[str, str, str | None], list[str]] = {}
        for command, step in _steps(profile, purpose, solver_step_s):
            problem = step_problem(profile, step.step_s, step.field, what=step.what, plant=plant)
            if problem is not None:
                key = (problem.field, problem.message, problem.time_constant_field)
                commands.setdefault(key, []).append(command)
        for (field, message, constant_field), names in commands.items():
            if purpose == "check":
                message = f"{message} [hilgw {', '.join(names)}]"
            found.append((field, message, constant_field))
    if purpose in ("simulate", "check"):
        found += _settings_problems(profile, solver_step_s, save_step_s)
    return [_located(where, lines, f, m, fallback) for f, m, fallback in found]


def _located(
    source: str, lines: FieldLines | None, field: str, message: str, fallback: str | None
) -> Problem:
    """A problem with the line of ``field``; when the file does not set that field (its
    default applies), the line of ``fallback``, the field the problem arises from."""
    if lines is None:
        return Problem(source, None, field, message)
    line = _line_if_set(lines, field)
    if line is None and fallback is not None:
        line = line_of(lines, fallback)
        if line is not None:
            message += f"; the file leaves {field} at its default, line {line} is {fallback}"
    if line is None:
        line = line_of(lines, field)
    return Problem(source, line, field, message)


def _line_if_set(lines: FieldLines, field: str) -> int | None:
    """The line of ``field`` only when the file writes that very field."""
    from hilgw.profile.loader import field_location

    return lines.get(field_location(field))


@dataclass(frozen=True, slots=True)
class Checked:
    """The outcome of a pass over a file: the profile (None when the schema refused it),
    the source named in problems, and every problem."""

    profile: Profile | None
    source: str
    problems: list[Problem]


def validate_file(
    name_or_path: str | Path | None,
    purpose: Purpose,
    *,
    solver_step_s: float | None = None,
    save_step_s: float | None = None,
) -> Checked:
    """Read a profile file (or a bundled profile's name; None: the default bench) and run
    the whole pass for ``purpose``. Schema problems stop the pass there (nothing else can
    be built from an invalid profile); a file that cannot be read or parsed raises."""
    if purpose not in get_args(Purpose):
        raise ConfigError(f"unknown purpose {purpose!r}", field="purpose")
    path = resolve(name_or_path, "device_profiles", DEFAULT_PROFILE)
    source = str(path)
    resolved = resolve_profile(path)
    lines = resolved.lines()
    profile, schema = schema_problems(Profile, resolved.data)
    if profile is None:
        found = [_located(source, lines, f, m, None) for f, m in schema]
    else:
        found = profile_problems(
            profile,
            purpose,
            source=source,
            lines=lines,
            solver_step_s=solver_step_s,
            save_step_s=save_step_s,
        )
    # a field the file inherits is named at the parent's line that set it, for every
    # command (run, simulate, steady, check), not at the child's extends line
    return Checked(profile, source, [resolved.relocate(problem) for problem in found])


def check_profile(
    name_or_path: str | Path | None,
    purpose: Purpose,
    *,
    solver_step_s: float | None = None,
    save_step_s: float | None = None,
) -> Profile:
    """The profile, checked for ``purpose``; raises :class:`ProfileError` listing
    every problem (the refusal of ``run``, ``simulate``, ``steady`` and ``check``)."""
    checked = validate_file(
        name_or_path, purpose, solver_step_s=solver_step_s, save_step_s=save_step_s
    )
    if checked.problems or checked.profile is None:
        raise ProfileError(checked.source, checked.problems)
    return checked.profile


def check_embedded(profile: Profile, purpose: Purpose) -> None:
    """Check a profile built in code (no file): problems name ``<embedded>``."""
    found = profile_problems(profile, purpose)
    if found:
        raise ProfileError(EMBEDDED, found)
