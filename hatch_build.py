"""Opt-in mypyc build: HILGW_MYPYC=1 compiles the modules listed in pyproject.toml.

[tool.hatch.build.targets.wheel.hooks.custom] holds the list (mypyc-files, globs relative
to the repository root) and the build-time requirements (mypyc-dependencies). Without
HILGW_MYPYC=1, and always for an editable install, this hook does nothing: the wheel stays
pure Python (py3-none-any) and no compiler or mypy is needed.

mypyc runs out of tree (a temporary directory), with the repository's [tool.mypy] config
(strict, pydantic.mypy plugin); the .so files go into the wheel beside the .py sources,
never into src/ (an in-tree .so would shadow the edited .py of a later editable install).
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import tempfile
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

ENV_VAR = "HILGW_MYPYC"

# group_name: the shared runtime library is hilgw__mypyc.*.so at the wheel root, not <hash>__mypyc
SETUP_PY = """\
from setuptools import setup
from mypyc.build import mypycify

setup(
    name="hilgw_mypyc",
    ext_modules=mypycify({args!r}, opt_level={opt_level!r}, group_name="hilgw"),
)
"""


def _enabled() -> bool:
    return os.environ.get(ENV_VAR, "") == "1"


class MypycHook(BuildHookInterface):  # type: ignore[type-arg]
    """The opt-in mypyc step of the wheel target."""

    PLUGIN_NAME = "custom"

    def dependencies(self) -> list[str]:
        # installed into pip's isolated build env only when the compiled build is asked for
        return list(self.config.get("mypyc-dependencies", [])) if _enabled() else []

    def _files(self) -> list[str]:
        files: list[str] = []
        for pattern in self.config.get("mypyc-files", []):
            matched = sorted(glob.glob(os.path.join(self.root, pattern)))
            if not matched:
                raise ValueError(f"mypyc-files: {pattern!r} matches no file")
            files.extend(m for m in matched if m not in files)
        return files

    _tmp = ""  # the out-of-tree build directory, removed in finalize

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel" or not _enabled():
            return
        if version == "editable":
            self.app.display_warning(f"{ENV_VAR}=1 ignored for an editable install (pure Python)")
            return
        files = self._files()
        if not files:
            return
        self._tmp = tmp = tempfile.mkdtemp(prefix="hilgw-mypyc-")
        lib = os.path.join(tmp, "lib")
        args = ["--config-file", os.path.join(self.root, "pyproject.toml"), *files]
        opt_level = str(self.config.get("mypyc-opt-level", "3"))
        with open(os.path.join(tmp, "setup.py"), "w", encoding="utf-8") as f:
            f.write(SETUP_PY.format(args=args, opt_level=opt_level))
        self.app.display_info(f"mypyc: compiling {len(files)} module(s)")
        # cwd = the temporary directory: setuptools must not read the project's pyproject.toml,
        # and mypyc's build/ and .mypy_cache/ stay out of the repository
        proc = subprocess.run(
            [
                sys.executable,
                "setup.py",
                "build_ext",
                "--build-lib",
                lib,
                "--build-temp",
                os.path.join(tmp, "tmp"),
                "--parallel",
                str(os.cpu_count() or 1),
            ],
            cwd=tmp,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        if proc.returncode:
            shutil.rmtree(tmp, ignore_errors=True)  # finalize is not called after a failure
            raise RuntimeError(f"mypyc failed:\n{proc.stdout}")
        for so in glob.glob(os.path.join(lib, "**", "*.so"), recursive=True):
            build_data["force_include"][so] = os.path.relpath(so, lib)
        build_data["pure_python"] = False
        build_data["infer_tag"] = True  # cp311-cp311-linux_x86_64

    def finalize(self, version: str, build_data: dict[str, Any], artifact_path: str) -> None:
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = ""
