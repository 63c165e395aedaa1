"""Loading profiles from YAML, with errors that name the file and the field.

A profile argument is either a path to a YAML file or the name of a bundled profile
(``gpu12-hydrobrake``, the default bench). Bundled files live in ``device_profiles/``
of the source tree and are packaged into the wheel as ``hilgw/_data/device_profiles``.

A profile may inherit another's settings (``extends: gpu12-base``): the chain is merged
here, before validation, and every field remembers the file and line that set it, so a
problem in an inherited field names the parent file (see :func:`resolve_profile`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from hilgw.errors import ConfigError
from hilgw.files import MAX_PROFILE_BYTES, compose_yaml, read_text_file
from hilgw.profile.problems import Problem, ProfileError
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
    """The profile ``path`` with its ``extends`` chain merged (:func:`resolve_profile`),
    plus the line of every mapping key and list item, so a problem found later (schema,
    CAN layout, solver step) can name the line to edit.

    The lines are the named file's own: a field it inherits is at the line of its
    ``extends`` (where it enters this file); :meth:`ResolvedProfile.relocate` names the
    file and line that set it. A base (``abstract: true``) is refused: it is no bench.
    """
    resolved = resolve_profile(path, what, max_bytes)
    return resolved.data, resolved.lines()


def _read_one_file(path: Path, what: str, max_bytes: int) -> tuple[dict[str, Any], FieldLines]:
    """One YAML file's mapping and its own lines, as written (no ``extends`` applied).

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


# --- Inheritance: ``extends`` ---------------------------------------------------------
#
# A profile may name a parent (``extends: gpu12-base`` or a path relative to itself); the
# parent's own ``extends`` is followed in turn. The child is merged onto the parent:
# mappings merge key by key (deeply), a list or a scalar replaces the inherited one, and
# a null removes the inherited key (its default applies: ``free_turbine: null`` for a
# field unit). A list of named items (channels, trips, commands) may instead be edited
# with a mapping of list edits, so a child adds channels without restating the parent's:
#   scp: {$after: {t_fuel_c: [...]}, $append: [...]}
# The merged mapping is validated once, by the caller. Every field keeps the file and the
# line that set it (:class:`FieldOrigin`), so a problem in an inherited field names the
# parent file, and ``hilgw profile show --resolved`` marks each override.

#: the key that names a profile's parent (the loader's own: popped before validation)
EXTENDS_KEY = "extends"
#: ``abstract: true`` marks a base: a parent for benches, not loadable as one itself
ABSTRACT_KEY = "abstract"
#: list edits a child may write where it inherits a list of named items
AFTER_EDIT = "$after"
APPEND_EDIT = "$append"
LIST_EDITS = (AFTER_EDIT, APPEND_EDIT)
#: a longer chain is a mistake (and bounds the work a hostile chain can cause)
MAX_EXTENDS_DEPTH = 16


@dataclass(frozen=True, slots=True)
class FieldOrigin:
    """Where a field of a merged profile was written: the file and its 1-based line."""

    source: str
    line: int


#: {location in the merged profile: the file and line that set it}
FieldOrigins = dict[Location, FieldOrigin]


@dataclass(frozen=True, slots=True)
class ResolvedProfile:
    """A profile's mapping with its ``extends`` chain merged, not yet validated.

    ``chain`` is the named file first, then its parent, up to the root; ``origins`` says
    which file (and line) set each field, so problems and ``show --resolved`` can name it.
    """

    data: dict[str, Any]
    origins: FieldOrigins
    chain: tuple[str, ...]
    #: the line of the named file's ``extends`` (None: it extends nothing)
    extends_line: int | None
    #: the line of the named file's ``abstract: true`` (None: a bench)
    abstract_line: int | None

    @property
    def source(self) -> str:
        """The file that was named (the chain's first)."""
        return self.chain[0]

    def lines(self) -> FieldLines:
        """The lines as the named file's: its own fields at their lines, an inherited
        field at the line of the ``extends`` that brings it in (a line in this file)."""
        fallback = self.extends_line or 1
        return {
            loc: origin.line if origin.source == self.source else fallback
            for loc, origin in self.origins.items()
        }

    def origin_of(self, field: str) -> FieldOrigin | None:
        """The file and line that set ``field`` or its nearest enclosing field (the walk
        of :func:`line_of`); None when nothing on its path is set by any file."""
        found: Location = ()
        origin: FieldOrigin | None = None
        for part in field_location(field):
            candidate = (*found, part)
            if candidate in self.origins:
                found = candidate
                origin = self.origins[candidate]
        return origin

    def problem(self, field: str, message: str) -> Problem:
        """A problem of ``field``, located in the file (and at the line) that set it."""
        origin = self.origin_of(field)
        if origin is None:
            return Problem(self.source, None, field, message)
        return Problem(origin.source, origin.line, field, message)

    def relocate(self, problem: Problem) -> Problem:
        """``problem`` (located in the named file, as :mod:`hilgw.validation` reports it)
        moved to the parent file and line that set its field, when a parent set it."""
        if problem.source != self.source or len(self.chain) == 1:
            return problem
        origin = self.origin_of(problem.field)
        if origin is None or origin.source == self.source:
            return problem
        message = f"{problem.message} (inherited by {self.source})"
        return Problem(origin.source, origin.line, problem.field, message)


def resolve_profile(
    path: Path,
    what: str = "profile",
    max_bytes: int = MAX_PROFILE_BYTES,
    *,
    allow_abstract: bool = False,
) -> ResolvedProfile:
    """Read ``path`` and every file its ``extends`` chain names, merged (not validated).

    Raises :class:`~hilgw.profile.problems.ProfileError` naming the file and line of a bad
    ``extends`` (no such profile, a cycle, too long a chain) or a bad list edit, and, unless
    ``allow_abstract``, of a base's ``abstract: true`` (a base is no bench).
    """
    data, origins, chain, top = _resolve_chain(path, (), what, max_bytes)
    if top.abstract_line is not None and not allow_abstract:
        raise _problem_error(
            FieldOrigin(str(path), top.abstract_line),
            ABSTRACT_KEY,
            "this file is a base for other profiles to extend, not a bench: check or run a "
            "profile that extends it (hilgw profile show --resolved shows what it holds)",
        )
    return ResolvedProfile(data, origins, chain, top.extends_line, top.abstract_line)


@dataclass(frozen=True, slots=True)
class _TopLines:
    """The lines of a file's loader keys (``extends``, ``abstract``), if it has them."""

    extends_line: int | None
    abstract_line: int | None


def _resolve_chain(
    path: Path, below: tuple[Path, ...], what: str, max_bytes: int
) -> tuple[dict[str, Any], FieldOrigins, tuple[str, ...], _TopLines]:
    """``path`` merged onto its parents; ``below`` are the files that extend it (for
    cycles: each is resolved, so a link or ``./`` does not hide one)."""
    source = str(path)
    data, lines = _read_one_file(path, what, max_bytes)
    origins = {loc: FieldOrigin(source, line) for loc, line in lines.items()}
    top = _TopLines(lines.get((EXTENDS_KEY,)), None)
    if ABSTRACT_KEY in data:
        abstract = data.pop(ABSTRACT_KEY)
        if not isinstance(abstract, bool):
            raise _problem_error(
                origins.get((ABSTRACT_KEY,)), ABSTRACT_KEY, "must be true or false", source
            )
        top = _TopLines(top.extends_line, lines.get((ABSTRACT_KEY,), 1) if abstract else None)
    parent = data.pop(EXTENDS_KEY, None)
    own = {loc: o for loc, o in origins.items() if loc[:1] not in ((EXTENDS_KEY,), (ABSTRACT_KEY,))}
    merged_origins: FieldOrigins = {}
    if parent is None:
        return _carry(data, own, (), merged_origins, ()), merged_origins, (source,), top
    extends_origin = origins.get((EXTENDS_KEY,))
    chain = (*below, path.resolve())
    if len(chain) >= MAX_EXTENDS_DEPTH:
        raise _problem_error(
            extends_origin, EXTENDS_KEY, f"more than {MAX_EXTENDS_DEPTH} files extend each other"
        )
    parent_path = _parent_path(path, parent, extends_origin)
    if parent_path.resolve() in chain:
        loop = chain[chain.index(parent_path.resolve()) :]
        names = " -> ".join(str(p) for p in (*loop, parent_path.resolve()))
        raise _problem_error(extends_origin, EXTENDS_KEY, f"profiles extend each other: {names}")
    base, base_origins, parents, _ = _resolve_chain(parent_path, chain, what, max_bytes)
    merged = _merge(base, base_origins, data, own, (), merged_origins)
    return merged, merged_origins, (source, *parents), top


def _parent_path(path: Path, parent: Any, origin: FieldOrigin | None) -> Path:
    """The file ``extends: parent`` names: a path relative to ``path`` (with or without
    ``.yaml``), else a bundled profile of that name."""
    if not isinstance(parent, str) or not parent.strip():
        raise _problem_error(
            origin,
            EXTENDS_KEY,
            "must name a profile: a bundled name or a path relative to this file",
        )
    bundled = bundled_dir("device_profiles")
    candidates = [
        path.parent / parent,
        path.parent / f"{parent}.yaml",
        bundled / parent,
        bundled / f"{parent}.yaml",
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise _problem_error(origin, EXTENDS_KEY, f"no profile '{parent}' (looked for {tried})")


def _problem_error(
    origin: FieldOrigin | None, field: str, message: str, source: str = "<profile>"
) -> ProfileError:
    """A refusal located at ``origin`` (the file and line of the offending key)."""
    if origin is None:
        return ProfileError(source, [Problem(source, None, field, message)])
    return ProfileError(origin.source, [Problem(origin.source, origin.line, field, message)])


def _dotted(where: Location) -> str:
    return ".".join(str(part) for part in where)


def _part(key: Any) -> str:
    """A mapping key as a location part (as :func:`_record_lines` writes it)."""
    return key if isinstance(key, str) else str(key)


def _is_list_edit(value: Any) -> bool:
    """A mapping whose keys all start with ``$``: list edits, not a mapping to merge."""
    return (
        isinstance(value, dict)
        and bool(value)
        and all(isinstance(key, str) and key.startswith("$") for key in value)
    )


def _carry(
    value: Any, src: FieldOrigins, src_at: Location, out: FieldOrigins, out_at: Location
) -> Any:
    """``value`` taken as it is, its origins moved from ``src_at`` to ``out_at``; a list
    edit here has no inherited list to edit, which is an error."""
    if _is_list_edit(value):
        raise _problem_error(
            src.get(src_at),
            _dotted(out_at),
            f"{', '.join(LIST_EDITS)} edit an inherited list, and no parent sets a list here",
        )
    if src_at in src:
        out[out_at] = src[src_at]
    if isinstance(value, dict):
        return {
            key: _carry(item, src, (*src_at, _part(key)), out, (*out_at, _part(key)))
            for key, item in value.items()
        }
    if isinstance(value, list):
        return [_carry(item, src, (*src_at, k), out, (*out_at, k)) for k, item in enumerate(value)]
    return value


def _merge(
    base: Any,
    base_origins: FieldOrigins,
    over: Any,
    over_origins: FieldOrigins,
    at: Location,
    out: FieldOrigins,
) -> Any:
    """The child's ``over`` merged onto the parent's ``base`` at ``at`` (both resolved
    locations are ``at``: the parent's origins are already those of its merged form)."""
    if _is_list_edit(over) and isinstance(base, list):
        return _edit_list(base, base_origins, over, over_origins, at, out)
    if _is_list_edit(over) or not (isinstance(base, dict) and isinstance(over, dict)):
        return _carry(over, over_origins, at, out, at)
    if at in base_origins:  # a mapping both set: where it was introduced
        out[at] = base_origins[at]
    merged: dict[Any, Any] = {}
    for key, value in base.items():
        here = (*at, _part(key))
        if key not in over:
            merged[key] = _carry(value, base_origins, here, out, here)
        elif over[key] is not None:  # null: the inherited key removed, its default applies
            merged[key] = _merge(value, base_origins, over[key], over_origins, here, out)
    for key, value in over.items():
        if key not in base and value is not None:
            here = (*at, _part(key))
            merged[key] = _carry(value, over_origins, here, out, here)
    return merged


def _edit_list(
    base: list[Any],
    base_origins: FieldOrigins,
    edits: dict[str, Any],
    edit_origins: FieldOrigins,
    at: Location,
    out: FieldOrigins,
) -> list[Any]:
    """The inherited list with a child's items inserted after named ones (``$after``) and
    at the end (``$append``); items are matched by their ``name``."""
    field = _dotted(at)
    for key in edits:
        if key not in LIST_EDITS:
            raise _problem_error(
                edit_origins.get((*at, key)),
                f"{field}.{key}",
                f"unknown list edit (known: {', '.join(LIST_EDITS)})",
            )
    after = edits.get(AFTER_EDIT) or {}
    append = edits.get(APPEND_EDIT) or []
    if not isinstance(after, dict) or not all(isinstance(v, list) for v in after.values()):
        raise _problem_error(
            edit_origins.get((*at, AFTER_EDIT)),
            f"{field}.{AFTER_EDIT}",
            "must map the name of an inherited item to a list of items to insert after it",
        )
    if not isinstance(append, list):
        raise _problem_error(
            edit_origins.get((*at, APPEND_EDIT)),
            f"{field}.{APPEND_EDIT}",
            "must be a list of items to add at the end",
        )
    names = [item.get("name") if isinstance(item, dict) else None for item in base]
    for anchor in after:
        if names.count(anchor) != 1:
            how = "no inherited item" if anchor not in names else "more than one inherited item"
            raise _problem_error(
                edit_origins.get((*at, AFTER_EDIT, _part(anchor))),
                f"{field}.{AFTER_EDIT}.{anchor}",
                f"{how} is named '{anchor}' (inherited: {', '.join(str(n) for n in names)})",
            )
    if at in base_origins:
        out[at] = base_origins[at]
    merged: list[Any] = []
    for k, item in enumerate(base):
        merged.append(_carry(item, base_origins, (*at, k), out, (*at, len(merged))))
        if isinstance(item, dict) and item.get("name") in after:
            anchor = _part(item["name"])
            for j, new in enumerate(after[item["name"]]):
                src = (*at, AFTER_EDIT, anchor, j)
                merged.append(_carry(new, edit_origins, src, out, (*at, len(merged))))
    for j, new in enumerate(append):
        src = (*at, APPEND_EDIT, j)
        merged.append(_carry(new, edit_origins, src, out, (*at, len(merged))))
    return merged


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
    path = resolve(name_or_path, "device_profiles", DEFAULT_PROFILE)
    resolved = resolve_profile(path)
    profile, problems = schema_problems(Profile, resolved.data)
    if profile is None:
        raise ProfileError(str(path), [resolved.problem(f, m) for f, m in problems])
    return profile
