"""One load/save for every config dataclass (TOML or JSON) and ``--set key=value`` overrides.

A config file has one table per section, named after the dataclass it fills::

    [scene]            # talos_sts.scene.SceneConfig
    seat_height = 0.32
    [problem]          # talos_sts.standup.StandUpConfig
    m = 20
    [problem.k]        # talos_sts.costs.CostWeights
    head = 2.0

On the command line ``--set scene.seat_height=0.32 --set problem.k.head=2`` does the same.
Unknown sections or fields are errors that list the valid names.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import tomli_w

from talos_sts.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

T = TypeVar("T")


def from_dict(cls: type[T], data: Mapping[str, Any]) -> T:
    """Build dataclass ``cls`` from a mapping, recursing into dataclass-typed fields."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - set(fields)
    if unknown:
        raise ConfigError(
            f"unknown {cls.__name__} field(s) {', '.join(sorted(unknown))}; "
            f"choose {', '.join(fields)}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            kwargs[name] = from_dict(hint, value)  # type: ignore[arg-type]
        elif isinstance(value, list):
            kwargs[name] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        else:
            kwargs[name] = _scalar(f"{cls.__name__}.{name}", hint, value)
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"bad {cls.__name__}: {exc}") from exc


def _scalar(where: str, hint: Any, value: Any) -> Any:
    """Check a scalar against its field's type (int -> float is fine; bool is not a number)."""
    allowed = set(typing.get_args(hint)) if typing.get_origin(hint) is not None else {hint}
    if value is None and type(None) in allowed:
        return value
    if bool in allowed and isinstance(value, bool):
        return value
    if float in allowed and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if int in allowed and isinstance(value, int) and not isinstance(value, bool):
        return value
    if str in allowed and isinstance(value, str):
        return value
    names = {bool: "true or false", float: "a number", int: "an integer", str: "a string"}
    wanted = " or ".join(names.get(t, getattr(t, "__name__", str(t))) for t in allowed if t)
    if type(None) in allowed:
        wanted = wanted.replace(" or NoneType", "") + " (or left out)"
    raise ConfigError(f"{where} must be {wanted}; got {value!r}")


def to_dict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)


def load_sections(path: Path) -> dict[str, Any]:
    """Read a TOML (``.toml``) or JSON (``.json``) config file into a dict of sections."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror}") from exc
    try:
        if path.suffix == ".json":
            return dict(json.loads(text))
        return tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"config {path} is not valid {path.suffix[1:].upper()}: {exc}") from exc


def save_sections(path: Path, sections: Mapping[str, Any]) -> None:
    """Write sections (dataclasses or dicts) as TOML or JSON by the file's suffix."""
    plain = {k: to_dict(v) if dataclasses.is_dataclass(v) else v for k, v in sections.items()}
    plain = json.loads(json.dumps(plain))  # tuples -> lists, drop None below
    plain = _drop_none(plain)
    path = Path(path)
    path.write_text(json.dumps(plain, indent=2) if path.suffix == ".json" else tomli_w.dumps(plain))


def _drop_none(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    return d


def parse_overrides(items: Iterable[str], sections: Iterable[str]) -> dict[str, Any]:
    """``["scene.seat_height=0.3", "problem.k.head=2"]`` -> nested dict of parsed values."""
    valid = tuple(sections)
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        parts = key.strip().split(".")
        if not sep or len(parts) < 2 or parts[0] not in valid:
            raise ConfigError(
                f"bad override {item!r}; write SECTION.FIELD=VALUE with SECTION one of "
                f"{', '.join(valid)} (e.g. scene.seat_height=0.32)"
            )
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = _parse_value(raw.strip())
    return out


def _parse_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word is a string: solver names, variants


def merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = merge(out.get(k, {}), v) if isinstance(v, Mapping) else v
    return out
