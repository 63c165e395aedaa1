"""Shared fixtures: profiles are loaded once per session, benches are always fresh."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.runtime.bench import Bench

pytest_plugins = ["pytester"]  # the hilgw plugin is tested on a user's test file


@pytest.fixture(scope="session", autouse=True)
def run_catalog(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Every ``hilgw run``/``simulate`` of the session (subprocesses inherit it) registers
    in one throwaway catalog, never in the home directory's."""
    path = str(tmp_path_factory.mktemp("catalog") / "runs.sqlite")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HILGW_CATALOG", path)
        yield path


@pytest.fixture(scope="session")
def default_profile() -> Profile:
    return load_profile()


@pytest.fixture()
def make_bench() -> Callable[..., Bench]:
    def make(name: str | None = None, **kwargs: object) -> Bench:
        return Bench(load_profile(name), **kwargs)  # type: ignore[arg-type]

    return make
