"""One load/save for every config dataclass, and ``--set`` overrides."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from talos_sts.config import from_dict, load_sections, merge, parse_overrides, save_sections
from talos_sts.costs import CostWeights
from talos_sts.errors import ConfigError
from talos_sts.scene import SceneConfig
from talos_sts.standup import StandUpConfig


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_configs_round_trip_through_toml_and_json(tmp_path: Path, suffix: str) -> None:
    scene = SceneConfig(seat_height=0.32, timestep=0.001)
    problem = StandUpConfig(m=20, k=CostWeights(head=2.0), peak_force_limit=250.0)
    path = tmp_path / f"run{suffix}"
    save_sections(path, {"scene": scene, "problem": problem})
    data = load_sections(path)
    assert from_dict(SceneConfig, data["scene"]) == scene
    assert from_dict(StandUpConfig, data["problem"]) == problem


def test_none_fields_are_left_out_and_come_back_as_defaults(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    save_sections(path, {"problem": StandUpConfig()})  # peak_force_limit is None
    assert "peak_force_limit" not in path.read_text()
    assert from_dict(StandUpConfig, load_sections(path)["problem"]) == StandUpConfig()


def test_overrides_parse_toml_values_into_nested_sections() -> None:
    got = parse_overrides(
        ["scene.seat_height=0.3", "problem.k.head=2", "problem.width_form=standard"],
        ("scene", "problem"),
    )
    assert got == {
        "scene": {"seat_height": 0.3},
        "problem": {"k": {"head": 2}, "width_form": "standard"},
    }


def test_overrides_win_over_the_file_without_dropping_its_other_fields() -> None:
    file = {"problem": {"m": 6, "k": {"head": 1.0, "foot_pitch": 5.0}}}
    got = merge(file, {"problem": {"k": {"head": 3.0}}})
    assert got == {"problem": {"m": 6, "k": {"head": 3.0, "foot_pitch": 5.0}}}
    assert from_dict(StandUpConfig, got["problem"]).k == CostWeights(head=3.0, foot_pitch=5.0)


def test_unknown_fields_are_errors_that_list_the_valid_names() -> None:
    with pytest.raises(ConfigError, match=r"unknown SceneConfig field\(s\) seat.*seat_height"):
        from_dict(SceneConfig, {"seat": 0.3})


def test_invalid_values_are_caught_by_the_dataclass_on_construction() -> None:
    with pytest.raises(ConfigError, match="timestep"):
        from_dict(SceneConfig, {"timestep": 0.5})


@pytest.mark.parametrize("item", ["seat_height=0.3", "scene.seat_height", "chair.height=1"])
def test_malformed_overrides_say_how_to_write_them(item: str) -> None:
    with pytest.raises(ConfigError, match=r"SECTION\.FIELD=VALUE"):
        parse_overrides([item], ("scene", "problem"))


def test_a_malformed_file_is_a_config_error_naming_the_format(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene\nseat_height = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_sections(bad)


@pytest.mark.parametrize(
    ("cls", "data", "message"),
    [
        (SceneConfig, {"timestep": "abc"}, "SceneConfig.timestep must be a number; got 'abc'"),
        (StandUpConfig, {"m": 2.5}, "StandUpConfig.m must be an integer"),
        (StandUpConfig, {"per_hand": 1}, "per_hand must be true or false"),
        (StandUpConfig, {"peak_force_limit": "high"}, "a number (or left out)"),
    ],
)
def test_values_of_the_wrong_type_name_the_field_and_the_type_it_needs(
    cls: type, data: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        from_dict(cls, data)


def test_integers_are_accepted_where_numbers_are_expected() -> None:
    cfg = from_dict(StandUpConfig, {"upper": 200, "peak_force_limit": 250})
    assert cfg.upper == 200.0 and isinstance(cfg.upper, float)
