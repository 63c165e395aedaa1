"""Loading profiles from YAML, with errors that name the file and the field.

A profile argument is either a path to a YAML file or the name of a bundled profile
(``gpu12-hydrobrake``, the default bench). Bundled files live in ``device_profiles/``
of the source tree and are packaged into the wheel as ``hilgw/_data/device_profiles``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from hilgw.errors import ConfigError
from hilgw.files import MAX_PROFILE_BYTES, compose_yaml, read_text_file
from hilgw.profile.schema import Profile

DEFAULT_PROFILE = "gpu12-hydrobrake"
ModelT = TypeVar("ModelT", bound=BaseModel)
#: a field's place in the YAML document: mapping keys and list indexes from the top
Location = tuple[str | int, ...]
#: {location of a mapping key or list item: its 1-based line in the file}
FieldLines = dict[Location, int]


def bundled_dir(kind: str) -> Path:
    """The folder of bundled ``device_profiles`` or ``scenarios`` (wheel or source tree)."""
    packaged = Path(str(resources.files("hilgw"))) / "_data" / kind
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[3] / kind


def resolve(name_or_path: str | Path | None, kind: str, default: str) -> Path:
    """A path for a file argument: an existing path, or the name of a bundled file.

    A path that exists but is no regular file (a directory, ``/dev/zero``) is returned
    as it is when no bundled file has that name, so the reader names what is wrong.
    """
    if name_or_path is None:
        name_or_path = default
    path = Path(name_or_path)
    if path.is_file():
        return path
    for candidate in (bundled_dir(kind) / path, bundled_dir(kind) / f"{path}.yaml"):
        if candidate.is_file():
            return candidate
    if path.exists():
        return path
    raise ConfigError(f"no such file, and no bundled {kind} entry of that name", source=str(path))


def read_yaml(
    path: Path, what: str = "profile", max_bytes: int = MAX_PROFILE_BYTES
) -> dict[str, Any]:
    """Parse a YAML mapping; syntax errors name the file, line and column.

    The file is read with :func:`hilgw.files.read_text_file` (size-capped, UTF-8) and
    parsed with the bounded loader (no alias bombs, no unbounded nesting).
    """
    source = str(path)
    _, data = compose_yaml(read_text_file(path, what, max_bytes), source)
    if not isinstance(data, dict):
        raise ConfigError("the file must hold a mapping at the top", source=source)
    return data


def read_yaml_with_lines(
    path: Path, what: str = "profile", max_bytes: int = MAX_PROFILE_BYTES
) -> tuple[dict[str, Any], FieldLines]:
    """Like :func:`read_yaml`, plus the line of every mapping key and list item, so a
    problem found later (schema, CAN layout, solver step) can name the line to edit.

    The document is composed once (bounded, as :func:`read_yaml`), and the lines are
    taken from the composed nodes' ``start_mark``; nothing is parsed twice.
    """
    source = str(path)
    node, data = compose_yaml(read_text_file(path, what, max_bytes), source)
    if not isinstance(node, yaml.MappingNode) or not isinstance(data, dict):
        raise ConfigError("the file must hold a mapping at the top", source=source)
    lines: FieldLines = {}
    _record_lines(node, (), lines)
    return data, lines


def _record_lines(node: yaml.Node, where: Location, lines: FieldLines) -> None:
    """Record the line of ``node`` and of everything under it (an alias's target keeps
    the line where it was written, which is where it must be edited)."""
    lines.setdefault(where, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            name = key.value if isinstance(key, yaml.ScalarNode) else str(key)
            lines.setdefault((*where, name), key.start_mark.line + 1)
            _record_lines(value, (*where, name), lines)
    elif isinstance(node, yaml.SequenceNode):
        for k, item in enumerate(node.value):
            _record_lines(item, (*where, k), lines)


def field_location(field: str) -> Location:
    """A dotted field path (``acquisition.scp.3.quantity``) as a location: digits are
    list indexes."""
    if not field:
        return ()
    return tuple(int(part) if part.isdigit() else part for part in field.split("."))


def line_of(lines: FieldLines, field: str) -> int | None:
    """The line of ``field`` in the file, or of its nearest enclosing field written there;
    None when not even its top-level section is in the file (a default applies).

    A path part the file does not have is skipped, not the end of the walk: pydantic puts
    the tag of a discriminated union into the path (``loading_device.hydraulic_brake.
    max_torque_knm``), and the file has ``loading_device.max_torque_knm``.
    """
    found: Location = ()
    line: int | None = None
    for part in field_location(field):
        candidate = (*found, part)
        if candidate in lines:
            found = candidate
            line = lines[candidate]
    return line


def schema_problems(
    model: type[ModelT], data: dict[str, Any]
) -> tuple[ModelT | None, list[tuple[str, str]]]:
    """``data`` validated against ``model``, or None and every (dotted field, message)."""
    try:
        return model.model_validate(data), []
    except ValidationError as exc:
        return None, [
            (".".join(str(part) for part in err["loc"]), err["msg"]) for err in exc.errors()
        ]


def validate(model: type[ModelT], data: dict[str, Any], source: str) -> ModelT:
    """Validate ``data`` against ``model``; every problem is reported with its field path."""
    value, problems = schema_problems(model, data)
    if value is None:
        first_field, first_msg = problems[0]
        raise ConfigError(first_msg, source=source, field=first_field, problems=problems)
    return value


def load_profile(name_or_path: str | Path | None = None) -> Profile:
    """Load and validate a profile (the default bench when none is named); schema errors
    name the file, the line and the field (:class:`hilgw.validation.ProfileError`).

    Only the schema is checked here; :func:`hilgw.validation.check_profile`
    also checks what is generated from the profile and the solver step of a purpose.
    """
    from hilgw.profile.problems import Problem, ProfileError

    path = resolve(name_or_path, "device_profiles", DEFAULT_PROFILE)
    source = str(path)
    data, lines = read_yaml_with_lines(path)
    profile, problems = schema_problems(Profile, data)
    if profile is None:
        raise ProfileError(source, [Problem(source, line_of(lines, f), f, m) for f, m in problems])
    return profile
