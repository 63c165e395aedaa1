"""The commands the runtime reads are declared once (ControllerCommands) and a profile's
command channels are checked against that declaration and the loading device's."""

from __future__ import annotations

from typing import Any

import pytest

from hilgw.channels.command_record import RUNTIME_COMMANDS, ControllerCommands
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile


def default_dump() -> dict[str, Any]:
    return load_profile(None).model_dump(mode="json")


def with_commands(names: list[str] | None = None, rename: dict[str, str] | None = None) -> Profile:
    data = default_dump()
    commands = data["acquisition"]["commands"]
    if names is not None:
        commands = [c for c in commands if c["name"] in names]
    for c in commands:
        c["name"] = (rename or {}).get(c["name"], c["name"])
    data["acquisition"]["commands"] = commands
    return Profile.model_validate(data)


def test_the_default_profile_has_every_runtime_command_and_the_brake_valves() -> None:
    artifacts = build_artifacts(load_profile(None))
    assert artifacts.problems == []
    names = {spec.name for spec in artifacts.registry.group("command")}
    assert names >= RUNTIME_COMMANDS
    assert names - RUNTIME_COMMANDS == {"brake_inlet_valve_cmd", "brake_outlet_valve_cmd"}


@pytest.mark.parametrize("missing", sorted(RUNTIME_COMMANDS))
def test_a_profile_lacking_a_runtime_command_is_refused_naming_it(missing: str) -> None:
    names = [c["name"] for c in default_dump()["acquisition"]["commands"] if c["name"] != missing]
    problems = build_artifacts(with_commands(names)).problems
    assert [m for _, m in problems if f"'{missing}'" in m], problems
    assert all(field == "acquisition.commands" for field, _ in problems)


def test_a_command_nothing_reads_is_a_problem_not_a_silent_no_op() -> None:
    problems = build_artifacts(with_commands(rename={"governor_mode": "governer_mode"})).problems
    messages = [m for _, m in problems]
    assert any("'governer_mode' is read by neither" in m for m in messages), messages
    assert any("no command channel 'governor_mode'" in m for m in messages), messages


def test_a_profile_without_commands_runs_the_internal_controllers_only() -> None:
    assert build_artifacts(with_commands([])).problems == []


def test_the_record_takes_only_the_commands_it_declares() -> None:
    record = ControllerCommands()
    record.update({"governor_mode": 2.0, "trip_reset": 1.0, "brake_inlet_valve_cmd": 0.4})
    assert record.governor_mode == 2.0
    assert record.trip_reset_on and not record.start_on
    assert not hasattr(record, "brake_inlet_valve_cmd")
