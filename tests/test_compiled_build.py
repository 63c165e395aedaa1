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
import sys
from pathlib import Path

import pytest

from hilgw.errors import ConfigError
from hilgw.profile.loader import bundled_dir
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


def program_digests(python: Path | str, cwd: Path) -> dict[str, list[object]]:
    """PROGRAM_SNIPPET's [passed, rows, digest] of every bench, in ``python``'s hilgw."""
    out = subprocess.run(
        [str(python), "-c", PROGRAM_SNIPPET, *BENCHES],
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
        timeout=900,
    )
    digests: dict[str, list[object]] = json.loads(out.stdout)
    return digests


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
    compiled = program_digests(compiled_python, tmp_path)
    interpreted = program_digests(sys.executable, tmp_path)  # this process's hilgw
    for name in BENCHES:
        assert interpreted[name][0] is True, name
        assert interpreted[name][1] > 28_000, name  # a row per 0.1 s of the 2,820-s program
        assert compiled[name] == interpreted[name], name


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


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[project]\nname = 'x'\n", "no mypyc-files list"),
        (
            "[tool.hatch.build.targets.wheel.hooks.custom]\nmypyc-files = ['lib/x.py']\n",
            "lib/x.py is not under src/",
        ),
    ],
)
def test_a_pyproject_without_a_usable_module_list_is_refused(
    tmp_path: Path, text: str, message: str
) -> None:
    (tmp_path / "pyproject.toml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        mypyc_modules(tmp_path)
