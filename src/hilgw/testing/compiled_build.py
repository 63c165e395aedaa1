"""The optional compiled build (``HILGW_MYPYC=1 pip install .``) beside the interpreted one.

The test that the compiled build computes what the interpreted one does, and the plant
benchmark that times both, need the same thing: a virtual environment holding a wheel of
this source tree built with mypyc. :func:`build_compiled_env` makes one. It sees the
site-packages of the interpreter that creates it (a ``.pth`` file naming them: a venv's
``--system-site-packages`` would reach only the base interpreter's), so only hilgw itself
is installed into it, and hilgw there is the compiled wheel, which comes first on that
environment's path. The build runs in pip's isolated build environment, which pip
fills from the package index (mypy, setuptools, pydantic, hatchling), and needs a C
compiler and the Python headers.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hilgw.errors import ConfigError

#: prints the hilgw modules of the running interpreter that are extension modules
COMPILED_MODULES_SNIPPET = (
    "import importlib, json, sys\n"
    "names = sys.argv[1:]\n"
    "files = {n: importlib.import_module(n).__file__ or '' for n in names}\n"
    "print(json.dumps(sorted(n for n, f in files.items() if not f.endswith('.py'))))\n"
)


def mypyc_modules(root: Path) -> list[str]:
    """The dotted names of the modules the compiled build compiles, from the list in
    ``root/pyproject.toml`` (``[tool.hatch.build.targets.wheel.hooks.custom]``)."""
    import tomllib

    path = root / "pyproject.toml"
    with path.open("rb") as f:
        config = tomllib.load(f)
    try:
        files = config["tool"]["hatch"]["build"]["targets"]["wheel"]["hooks"]["custom"][
            "mypyc-files"
        ]
    except KeyError as exc:
        raise ConfigError("no mypyc-files list", source=str(path)) from exc
    names = []
    for file in files:
        relative = Path(file).with_suffix("")
        if relative.parts[0] != "src":
            raise ConfigError(f"{file} is not under src/", source=str(path))
        names.append(".".join(relative.parts[1:]))
    return names


def build_compiled_env(root: Path, env_dir: Path, timeout_s: float = 900.0) -> Path:
    """A virtual environment at ``env_dir`` with the compiled wheel of the source tree at
    ``root`` installed; returns its Python. Raises :class:`subprocess.CalledProcessError`
    (with pip's output) when the build fails."""
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True, timeout=timeout_s)
    python = env_dir / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    ours = [entry for entry in sys.path if entry.endswith(("site-packages", "dist-packages"))]
    (Path(purelib) / "hilgw-dependencies.pth").write_text("".join(f"{e}\n" for e in ours))
    wheels = env_dir / "wheel"
    env = {**os.environ, "HILGW_MYPYC": "1"}
    pip = [str(python), "-m", "pip", "--disable-pip-version-check"]
    build = [*pip, "wheel", "--no-deps", "-w", str(wheels), str(root)]
    subprocess.run(build, env=env, check=True, capture_output=True, timeout=timeout_s)
    wheel = [str(path) for path in sorted(wheels.glob("hilgw-*.whl"))]
    install = [*pip, "install", "--no-deps", *wheel]
    subprocess.run(install, check=True, capture_output=True, timeout=timeout_s)
    return python


def compiled_modules(python: Path, names: list[str], cwd: Path) -> list[str]:
    """Which of ``names`` are extension modules in ``python``'s hilgw (``cwd``: a
    directory with no ``hilgw`` of its own, so the installed one is imported)."""
    import json

    out = subprocess.run(
        [str(python), "-c", COMPILED_MODULES_SNIPPET, *names],
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
    )
    found: list[str] = json.loads(out.stdout)
    return found
