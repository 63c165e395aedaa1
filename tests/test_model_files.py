"""The paper's file formats: plant model .xml and load model .csv round-trip exactly."""

from __future__ import annotations

from pathlib import Path

import pytest

from hilgw.cli import main
from hilgw.errors import ConfigError
from hilgw.profile.loader import load_profile
from hilgw.profile.model_files import load_csv, model_xml, read_load_csv, read_model_xml


@pytest.mark.parametrize(
    "name", ["gpu12-hydrobrake", "gpu12-dcgen", "gpu12-syncgen", "gpu12-field"]
)
def test_model_xml_round_trips(tmp_path: Path, name: str) -> None:
    profile = load_profile(name)
    path = tmp_path / "model.xml"
    path.write_text(model_xml(profile))
    assert read_model_xml(path, profile) == profile.engine


@pytest.mark.parametrize("name", ["gpu12-hydrobrake", "gpu12-dcgen", "gpu12-syncgen"])
def test_load_csv_round_trips(tmp_path: Path, name: str) -> None:
    profile = load_profile(name)
    path = tmp_path / "load.csv"
    path.write_text(load_csv(profile))
    assert read_load_csv(path) == profile.loading_device


def test_xml_states_the_paper_coefficients(tmp_path: Path) -> None:
    text = model_xml(load_profile())
    for name in ("T_DI", "T_GF", "T_NT", "T_NFR", "K_N", "T_N"):
        assert f'name="{name}"' in text
    assert '<characteristic name="f3" input="n_T"' in text


def test_import_model_cli_writes_a_loadable_profile(tmp_path: Path) -> None:
    model = tmp_path / "model.xml"
    load = tmp_path / "load.csv"
    assert main(["profile", "export-model", "-o", str(model)]) == 0
    assert main(["profile", "export-load", "-o", str(load)]) == 0
    model.write_text(
        model.read_text().replace(
            '<coefficient name="T_NT" unit="s">1.5</coefficient>',
            '<coefficient name="T_NT" unit="s">2.5</coefficient>',
        )
    )
    out = tmp_path / "identified.yaml"
    assert (
        main(
            ["profile", "import-model", "--model", str(model), "--load", str(load), "-o", str(out)]
        )
        == 0
    )
    imported = load_profile(out)
    assert imported.engine.gas_generator.t_nt_s == 2.5
    assert imported.loading_device == load_profile().loading_device
    assert imported.acquisition == load_profile().acquisition


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda t: t.replace('name="T_GF" unit="s">0.1<', 'name="T_GF" unit="s">fast<'),
            "coefficient T_GF",
        ),
        (
            lambda t: t.replace('<coefficient name="T_N" unit="s">0.5</coefficient>', ""),
            "coefficient T_N",
        ),
        (lambda t: t.replace("gtuModel", "otherModel"), "gtuModel"),
        (lambda t: t[:200], "not a readable XML"),
    ],
)
def test_broken_model_xml_is_named(tmp_path: Path, edit: object, message: str) -> None:
    path = tmp_path / "broken.xml"
    path.write_text(edit(model_xml(load_profile())))  # type: ignore[operator]
    with pytest.raises(ConfigError, match=message) as caught:
        read_model_xml(path, load_profile())
    assert str(path) in str(caught.value)


def test_broken_load_csv_names_the_field(tmp_path: Path) -> None:
    path = tmp_path / "load.csv"
    path.write_text(load_csv(load_profile()).replace("max_torque_knm,28.0", "max_torque_knm,-3"))
    with pytest.raises(ConfigError, match="max_torque_knm") as caught:
        read_load_csv(path)
    assert str(path) in str(caught.value)
