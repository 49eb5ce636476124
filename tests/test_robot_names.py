"""A shipped robot is named in any case wherever one is named: ``load_robot("Scara")``,
``armlab fk PUMA ...``, ``sim://PUMA``, the GUI's robot selector and port; a model
file's path is never case-folded. ``armlab --version`` prints the installed version."""

from __future__ import annotations

import importlib.metadata
import shutil
from pathlib import Path

import pytest

import armlab
from armlab import load_robot
from armlab.app.cli import main
from armlab.app.gui.offer import Offer
from armlab.bus import open_bus
from armlab.errors import InputError
from armlab.model import model_path

Z6 = ["0"] * 6


@pytest.mark.parametrize(("text", "name"), [
    ("PUMA", "puma"), ("Scara", "scara"), ("AnthroPomorphic", "anthropomorphic"),
    ("puma", "puma")])
def test_a_shipped_robot_loads_in_any_case(text: str, name: str) -> None:
    from armlab.model import shipped_name
    assert shipped_name(text) == name
    assert load_robot(text).name == name
    assert model_path(text) == model_path(name)


def test_a_path_and_other_text_are_not_shipped_names() -> None:
    from armlab.model import shipped_name
    assert shipped_name(Path("puma")) is None
    assert shipped_name("pumas") is None and shipped_name("") is None


def test_a_model_files_path_is_never_case_folded(tmp_path: Path) -> None:
    shutil.copy(model_path("puma"), tmp_path / "Arm.toml")
    assert load_robot(tmp_path / "Arm.toml").name == "puma"
    if (tmp_path / "arm.toml").exists():
        pytest.skip("a case-insensitive file system")
    with pytest.raises(InputError, match="no such file"):
        load_robot(str(tmp_path / "arm.toml"))
    with pytest.raises(InputError, match="no such file"):
        load_robot(Path("PUMA"))              # a Path is a file's, never a shipped name


def test_the_cli_takes_a_robot_name_in_any_case(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fk", "puma", *Z6]) == 0
    lower = capsys.readouterr().out
    assert main(["fk", "PUMA", *Z6]) == 0
    assert capsys.readouterr().out == lower


def test_the_simulated_bus_takes_a_robot_name_in_any_case() -> None:
    with open_bus("sim://PUMA?servo=ideal") as bus:
        assert bus.ping(1) == 0


def test_the_gui_offer_takes_a_shipped_name_in_any_case() -> None:
    offer = Offer()
    assert offer.robot("Puma").name == "puma"
    assert offer.bus_url("sim://SCARA") == "sim://scara"
    assert offer.bus_url("legacy+sim://Puma") == "legacy+sim://puma"
    with pytest.raises(InputError, match="not offered"):
        offer.robot("pumas")


def test_version_is_the_installed_one(capsys: pytest.CaptureFixture[str]) -> None:
    assert armlab.__version__ == importlib.metadata.version("armlab")
    assert main(["--version"]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"armlab {importlib.metadata.version('armlab')}\n"
    assert captured.err == ""
