"""Profiles that inherit (``extends:``): the merge rules, the errors (naming the file and
the line that set a field), ``hilgw profile show --resolved``, and the bundled benches,
each of which a controller can connect to (SCP channels, every runtime command, a DBC
with frames)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import cantools
import pytest
import yaml

from hilgw.channels.command_record import RUNTIME_COMMANDS
from hilgw.cli import main
from hilgw.endpoints.can.dbc import dbc_bytes
from hilgw.endpoints.can.layout import CanLayout
from hilgw.endpoints.modbus.register_map import RegisterMap, register_map_csv
from hilgw.endpoints.zenoh.key_doc import key_doc_json
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import (
    DEFAULT_PROFILE,
    bundled_dir,
    load_profile,
    resolve_profile,
)
from hilgw.profile.problems import ProfileError

FIXTURES = Path(__file__).parent / "fixtures"
#: the default bench written out in one file (the tests of other modules edit its text)
FLAT_DEFAULT = FIXTURES / "gpu12-hydrobrake-flat.yaml"
#: the default bench as bundled: an extension of the engine base
EXTENDED_DEFAULT = bundled_dir("device_profiles") / f"{DEFAULT_PROFILE}.yaml"
BUNDLED = sorted(p.stem for p in bundled_dir("device_profiles").glob("*.yaml"))
BASE = "bases/gpu12-base"


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def _line(path: Path, needle: str) -> int:
    """The 1-based line of the first line of ``path`` holding ``needle``."""
    for number, line in enumerate(path.read_text("utf-8").splitlines(), start=1):
        if needle in line:
            return number
    raise AssertionError(f"{needle!r} not in {path}")


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``hilgw`` in a process of its own, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "hilgw.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


# --- the merge rules ---------------------------------------------------------------


def test_mappings_merge_deeply_lists_replace_and_null_removes(tmp_path: Path) -> None:
    _write(
        tmp_path,
        "parent.yaml",
        "a: {b: 1, c: {d: 2, e: 3}}\nl: [1, 2]\ngone: {x: 1}\nkept: 5\n",
    )
    child = _write(
        tmp_path, "child.yaml", "extends: parent.yaml\na: {c: {d: 20}, f: 4}\nl: [9]\ngone: null\n"
    )
    resolved = resolve_profile(child)
    assert resolved.data == {"a": {"b": 1, "c": {"d": 20, "e": 3}, "f": 4}, "l": [9], "kept": 5}
    assert resolved.chain == (str(child), str(tmp_path / "parent.yaml"))
    assert resolved.origins[("a", "c", "d")].source == str(child)
    assert resolved.origins[("a", "c", "e")].source == str(tmp_path / "parent.yaml")


def test_list_edits_insert_after_a_named_item_and_append(tmp_path: Path) -> None:
    _write(tmp_path, "parent.yaml", "items: [{name: a}, {name: b}, {name: c}]\n")
    child = _write(
        tmp_path,
        "child.yaml",
        "extends: parent\nitems:\n  $after: {a: [{name: a2}]}\n  $append: [{name: z}]\n",
    )
    resolved = resolve_profile(child)
    assert [item["name"] for item in resolved.data["items"]] == ["a", "a2", "b", "c", "z"]
    assert resolved.origins[("items", 1)].source == str(child)
    assert resolved.origins[("items", 2)].source == str(tmp_path / "parent.yaml")


@pytest.mark.parametrize(
    ("child_text", "field", "needle", "message"),
    [
        ("items:\n  $after: {nope: [{name: x}]}\n", "items.$after.nope", "nope", "no inherited"),
        ("items:\n  $insert: [{name: x}]\n", "items.$insert", "$insert", "unknown list edit"),
        ("other:\n  $append: [{name: x}]\n", "other", "other", "no parent sets a list"),
    ],
)
def test_a_bad_list_edit_names_the_file_and_line(
    tmp_path: Path, child_text: str, field: str, needle: str, message: str
) -> None:
    _write(tmp_path, "parent.yaml", "items: [{name: a}]\n")
    child = _write(tmp_path, "child.yaml", "extends: parent\n" + child_text)
    with pytest.raises(ProfileError, match=message) as caught:
        resolve_profile(child)
    problem = caught.value.located[0]
    assert (problem.source, problem.line, problem.field) == (
        str(child),
        _line(child, needle),
        field,
    )


def test_chains_are_followed(tmp_path: Path) -> None:
    _write(tmp_path, "grand.yaml", "a: 1\nb: 1\nc: 1\n")
    _write(tmp_path, "parent.yaml", "extends: grand\nb: 2\n")
    child = _write(tmp_path, "child.yaml", "extends: parent.yaml\nc: 3\n")
    resolved = resolve_profile(child)
    assert resolved.data == {"a": 1, "b": 2, "c": 3}
    assert [Path(s).name for s in resolved.chain] == ["child.yaml", "parent.yaml", "grand.yaml"]
    assert {loc[0]: Path(o.source).name for loc, o in resolved.origins.items() if loc} == {
        "a": "grand.yaml",
        "b": "parent.yaml",
        "c": "child.yaml",
    }


@pytest.mark.parametrize("length", [1, 2, 3])
def test_a_cycle_is_an_error_naming_the_files(tmp_path: Path, length: int) -> None:
    names = [f"p{k}.yaml" for k in range(length)]
    for k, name in enumerate(names):
        _write(tmp_path, name, f"extends: {names[(k + 1) % length]}\nx: {k}\n")
    with pytest.raises(ProfileError, match="profiles extend each other") as caught:
        resolve_profile(tmp_path / names[0])
    problem = caught.value.located[0]
    assert problem.field == "extends"
    assert problem.line == 1
    for name in names:
        assert name in str(caught.value)


def test_a_missing_parent_names_the_file_and_line(tmp_path: Path) -> None:
    child = _write(tmp_path, "child.yaml", "# a bench\nextends: no-such-profile\n")
    with pytest.raises(ProfileError, match="no profile 'no-such-profile'") as caught:
        load_profile(child)
    assert str(caught.value).startswith(f"{child}:2: extends: no profile 'no-such-profile'")


def test_the_base_is_no_bench_and_not_in_the_bundled_list() -> None:
    assert {"gpu12-dcgen", "gpu12-field", "gpu12-hydrobrake", "gpu12-syncgen"} <= set(BUNDLED)
    assert "gpu12-base" not in BUNDLED
    done = _cli("profile", "check", BASE)
    assert done.returncode == 2
    assert "abstract: this file is a base for other profiles to extend, not a bench" in done.stderr


# --- errors in inherited fields name the file that set them ------------------------


@pytest.fixture
def broken_parent(tmp_path: Path) -> tuple[Path, Path]:
    """A parent (the flat default) whose gas regulator time constant is negative, and a
    child that only renames the bench."""
    text = FLAT_DEFAULT.read_text("utf-8")
    assert text.count("t_di_s: 0.2 ") == 1
    parent = _write(tmp_path, "parent.yaml", text.replace("t_di_s: 0.2 ", "t_di_s: -0.2 "))
    child = _write(
        tmp_path, "child.yaml", "extends: parent.yaml\nbench:\n  name: a renamed bench\n"
    )
    return parent, child


def test_an_error_in_an_inherited_field_names_the_parent_and_its_line(
    broken_parent: tuple[Path, Path],
) -> None:
    parent, child = broken_parent
    with pytest.raises(ProfileError) as caught:
        load_profile(child)
    located = [(p.source, p.line) for p in caught.value.located if "t_di_s" in p.field]
    assert located == [(str(parent), _line(parent, "t_di_s: -0.2"))]


@pytest.mark.parametrize(
    "command",
    [
        ("profile", "check"),
        ("simulate", "--no-plot", "--quiet"),
        ("steady", "--power-kw", "12000"),
        ("run", "--duration", "1", "--opcua-port", "-1", "--zenoh-listen", "off"),
    ],
)
def test_every_command_names_the_parent_and_its_line(
    broken_parent: tuple[Path, Path], command: tuple[str, ...]
) -> None:
    parent, child = broken_parent
    done = _cli(*command, str(child))
    assert done.returncode == 2
    line = _line(parent, "t_di_s: -0.2")
    assert f"{parent}:{line}: engine.gas_generator.t_di_s: " in done.stderr
    assert f"(inherited by {child})" in done.stderr


# --- profile show --resolved -------------------------------------------------------


def test_show_resolved_marks_each_override_and_loads_back(
    broken_parent: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    _, child = broken_parent
    assert main(["profile", "show", str(child), "--resolved"]) == 0
    out = capsys.readouterr().out
    marked = {line.split(":")[0].strip() for line in out.splitlines() if "# from " in line}
    assert marked == {"name"}
    assert re.search(r"^  name: a renamed bench  # from child\.yaml:3$", out, re.MULTILINE)
    assert out.startswith("# child.yaml extends parent.yaml (resolved)\n")
    assert yaml.safe_load(out) == resolve_profile(child).data


def test_show_resolved_of_a_bundled_bench_marks_its_device(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["profile", "show", "gpu12-dcgen", "--resolved"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^loading_device:  # from gpu12-dcgen\.yaml:\d+$", out, re.MULTILINE)
    assert re.search(r"^  model: bench$", out, re.MULTILINE)  # the base's, unmarked
    assert "name: n_generator_rpm" in out


# --- the default bench: unchanged, and the same when written as an extension -------


def test_the_default_as_an_extension_of_the_base_is_the_same_bench() -> None:
    """The base plus the brake's additions is the default bench, field for field and
    artifact for artifact, as the same bench written out in one file (the fixture that the
    text-editing tests edit): an edit to the bundled bench or its base belongs in
    tests/fixtures/gpu12-hydrobrake-flat.yaml too."""
    flat = load_profile(FLAT_DEFAULT)
    extended = load_profile(EXTENDED_DEFAULT)
    assert extended.model_dump() == flat.model_dump(), (
        "bases/gpu12-base.yaml + device_profiles/gpu12-hydrobrake.yaml differ from "
        "tests/fixtures/gpu12-hydrobrake-flat.yaml: mirror the edit"
    )
    a, b = build_artifacts(flat), build_artifacts(extended)
    assert dbc_bytes(a.view("can", CanLayout), flat.bench.id) == dbc_bytes(
        b.view("can", CanLayout), extended.bench.id
    )
    assert register_map_csv(a.view("modbus", RegisterMap)) == register_map_csv(
        b.view("modbus", RegisterMap)
    )
    assert key_doc_json(flat, a) == key_doc_json(extended, b)


# --- every bundled bench is one a controller can connect to -------------------------

CHECK_SUMMARY = re.compile(
    r"(?P<scp>\d+) SCP analog, (?P<discrete>\d+) discrete, (?P<rcp>\d+) RCP channels, "
    r"(?P<commands>\d+) commands"
)


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_profile_passes_check_with_channels_and_commands(name: str) -> None:
    done = _cli("profile", "check", name)
    assert done.returncode == 0, done.stderr
    counts = CHECK_SUMMARY.search(done.stdout)
    assert counts is not None, done.stdout
    assert int(counts["scp"]) > 0
    assert int(counts["commands"]) >= len(RUNTIME_COMMANDS)
    registry = build_artifacts(load_profile(name)).registry
    assert {spec.name for spec in registry.group("command")} >= RUNTIME_COMMANDS


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_profile_has_a_dbc_with_frames(name: str, tmp_path: Path) -> None:
    dbc = tmp_path / f"{name}.dbc"
    done = _cli("profile", "export-dbc", name, "-o", str(dbc))
    assert done.returncode == 0, done.stderr
    db = cantools.database.load_file(str(dbc), encoding="cp1252")
    assert db.messages
    signals = {signal.name for message in db.messages for signal in message.signals}
    assert signals >= RUNTIME_COMMANDS
