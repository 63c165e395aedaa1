"""The optional compiled build (``HILGW_MYPYC=1 pip install .``), built from this tree.

It must compile every module its list in pyproject.toml names, leave the parameter
modules Python, record every bundled bench's Table-2 program bit for bit as the
interpreted build does (the same IEEE arithmetic in the same order), and still let a
bench's own device subclass the compiled device base. The build takes about a minute
(mypyc and gcc) and fetches its build requirements from the package index.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline
from hilgw.testing.compiled_build import build_compiled_env, compiled_modules, mypyc_modules

ROOT = Path(__file__).resolve().parents[1]
CUSTOM_DEVICE = "tests/test_custom_device.py"  # a Fan, its faults and its own torque loop
BENCHES = sorted(path.stem for path in bundled_dir("device_profiles").glob("gpu12-*.yaml"))

#: the Table-2 program of the benches named on the command line: whether it passed, its
#: row count and a digest of every value it recorded
PROGRAM_SNIPPET = """
import hashlib, json, struct, sys
from hilgw.profile.loader import load_profile
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import run_offline
out = {}
for name in sys.argv[1:]:
    r = run_offline(load_profile(name), load_scenario("table2-acceptance"))
    h = hashlib.sha256()
    for row in r.record.rows:
        h.update(struct.pack(f"{len(row)}d", *row))
    out[name] = [r.passed, len(r.record.rows), h.hexdigest()]
print(json.dumps(out))
"""


def program_digest(name: str) -> list[object]:
    """The snippet's [passed, rows, digest] of bench ``name``, in this (interpreted) process."""
    import hashlib
    import struct

    result = run_offline(load_profile(name), load_scenario("table2-acceptance"))
    digest = hashlib.sha256()
    for row in result.record.rows:
        digest.update(struct.pack(f"{len(row)}d", *row))
    return [result.passed, len(result.record.rows), digest.hexdigest()]


@pytest.fixture(scope="module")
def compiled_python(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_compiled_env(ROOT, tmp_path_factory.mktemp("compiled") / "env")


def test_every_listed_module_is_compiled_and_the_parameters_stay_python(
    compiled_python: Path, tmp_path: Path
) -> None:
    names = mypyc_modules(ROOT)
    assert "hilgw.plant.plant" in names and "hilgw.runtime.bench" in names
    assert compiled_modules(compiled_python, names, tmp_path) == sorted(names)
    python_side = ["hilgw.plant.loads.hydraulic_brake_params", "hilgw.profile.schema"]
    assert compiled_modules(compiled_python, python_side, tmp_path) == []


def test_every_bench_records_its_program_bit_for_bit_as_interpreted(
    compiled_python: Path, tmp_path: Path
) -> None:
    assert len(BENCHES) == 7
    out = subprocess.run(
        [str(compiled_python), "-c", PROGRAM_SNIPPET, *BENCHES],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    compiled = json.loads(out.stdout)
    for name in BENCHES:
        interpreted = program_digest(name)
        assert interpreted[0] is True, name
        assert interpreted[1] > 28_000, name  # a row per 0.1 s of the 2,820-s program
        assert compiled[name] == interpreted, name


def test_a_bench_own_device_subclasses_the_compiled_device_base(compiled_python: Path) -> None:
    out = subprocess.run(
        [str(compiled_python), "-m", "pytest", "-q", "-p", "no:cacheprovider", CUSTOM_DEVICE],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert " passed" in out.stdout and "skipped" not in out.stdout
