"""The layers import downwards only: what a module needs to be read, not what uses it.

Each check imports one module in a fresh interpreter and lists what came with it, so an
import added anywhere below that pulls in an upper layer (or a heavy library) fails here.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("zenoh", "pymodbus", "asyncua", "scipy", "can", "cantools", "aiohttp")


def imported_by(module: str) -> set[str]:
    code = f"import json, sys; import {module}; print(json.dumps(sorted(m for m in sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    return set(json.loads(out))


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        # the profile (schema, generated views, located problems) sits below the runtime
        ("hilgw.profile.artifacts", ("hilgw.runtime", "hilgw.scenarios", "hilgw.launch")),
        ("hilgw.profile.loader", ("hilgw.runtime", "hilgw.scenarios", "hilgw.validation")),
        # endpoints translate: they never import the runtime, scenarios or the profile
        ("hilgw.endpoints.registry", ("hilgw.runtime", "hilgw.profile", "hilgw.scenarios")),
        ("hilgw.endpoints.can.kind", ("hilgw.runtime", "hilgw.profile", "hilgw.scenarios")),
        ("hilgw.endpoints.modbus.kind", ("hilgw.runtime", "hilgw.profile", "hilgw.scenarios")),
        ("hilgw.endpoints.zenoh.kind", ("hilgw.runtime", "hilgw.profile", "hilgw.scenarios")),
        # the plant is pure physics
        ("hilgw.plant.plant", ("hilgw.runtime", "hilgw.channels", "hilgw.endpoints")),
        # the runtime does not reach up into what assembles it (its operator desk starts
        # bundled scenarios, so it knows the scenario layer)
        ("hilgw.runtime.gateway", ("hilgw.launch", "hilgw.recording", "hilgw.cli", "hilgw.ui")),
    ],
)
def test_a_layer_does_not_import_the_layers_above(module: str, forbidden: tuple[str, ...]) -> None:
    found = sorted(
        m for m in imported_by(module) if any(m == f or m.startswith(f + ".") for f in forbidden)
    )
    assert found == [], f"{module} imports {found}"


@pytest.mark.parametrize(
    "module",
    ["hilgw.profile.artifacts", "hilgw.runtime.gateway", "hilgw.launch", "hilgw.cli"],
)
def test_heavy_libraries_stay_out_until_an_endpoint_is_built(module: str) -> None:
    found = sorted(m for m in imported_by(module) if m.split(".")[0] in HEAVY)
    assert found == [], f"{module} imports {found}"


def _imports(path: Path) -> list[str]:
    """The hilgw modules a source file imports, top level or inside functions."""
    found: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
        elif isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
    return [name for name in found if name.startswith("hilgw.")]


SRC = Path(__file__).resolve().parent.parent / "src" / "hilgw"
#: documents of a whole bench that happen to be about one fieldbus (they read the profile
#: and the status record they describe)
EXPORTS = {"endpoints/zenoh/key_doc.py"}


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        # endpoints translate: channels and the registry below them, nothing above
        (
            "endpoints",
            ("hilgw.plant", "hilgw.runtime", "hilgw.profile", "hilgw.scenarios", "hilgw.cli"),
        ),
        ("plant", ("hilgw.channels", "hilgw.endpoints", "hilgw.runtime", "hilgw.profile")),
        ("channels", ("hilgw.endpoints", "hilgw.runtime", "hilgw.profile", "hilgw.scenarios")),
        ("profile", ("hilgw.runtime", "hilgw.scenarios", "hilgw.launch", "hilgw.validation")),
    ],
)
def test_no_module_of_a_layer_names_a_layer_above(package: str, forbidden: tuple[str, ...]) -> None:
    offenders = {
        str(path.relative_to(SRC)): bad
        for path in sorted((SRC / package).rglob("*.py"))
        if str(path.relative_to(SRC)) not in EXPORTS
        and (bad := [m for m in _imports(path) if m.startswith(forbidden)])
    }
    assert offenders == {}
