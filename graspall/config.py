"""Typed configuration: YAML fills dataclass fields, and any unknown key is an error naming it.

Every config in the project is a (nested) dataclass whose defaults match the paper.
``load_config`` and ``from_dict`` are the one way to turn YAML into those objects.
"""
from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key is wrong; the message names the key and what is allowed."""


def require(ok: bool, key: str, message: str) -> None:
    """Raise ``ConfigError`` naming ``key`` unless ``ok``: the one way validators state a rule."""
    if not ok:
        raise ConfigError(f"{key}: {message}")


def check_seed(seed: int, key: str) -> None:
    """Raise ``ConfigError`` naming ``key`` unless ``seed`` is a non-negative integer: the seeds of random
    streams (numpy's generators refuse a negative one, and would only say so inside a worker)."""
    require(isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0, key,
            f"must be a non-negative integer (a random stream's seed), got {seed!r}")


def _whole_number_at_least(minimum: int, expected: str) -> typing.Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum``, refused at the command line (``expected`` says
    what was wanted) before the command does any work."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r}: {expected}")
        return value
    return parse


# Every --seed (numpy's generators refuse a negative one, inside a worker), and every count of runs, frames, threads,
# scenes or workers (a benchmark of zero runs dies on its empty median; a 0 must not fall back to a default).
seed_arg = _whole_number_at_least(0, "a seed must be a non-negative integer")
count_arg = _whole_number_at_least(1, "expected a positive whole number")


def config_differences(a: dict, b: dict, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """Every leaf where two plain config mappings differ, as (dotted key path, value in ``a``, value in ``b``), in
    sorted key order (a key missing on one side reads as None): what a resumed run, a dataset folder or a pool of
    runs names when its configs disagree."""
    out: list[tuple[str, Any, Any]] = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_differences(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append((f"{prefix}{key}", va, vb))
    return out


def from_dict(cls: type[T], data: dict[str, Any] | None, where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, recursing into nested dataclass fields.

    Unknown keys raise ``ConfigError`` naming the dotted key path and the allowed keys.
    """
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{where or 'config'}: expected a mapping of keys, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        raise ConfigError(f"unknown config key '{key}'; allowed keys here: {', '.join(sorted(fields))}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(hints[name], value, f"{where}.{name}" if where else name)
    return cls(**kwargs)


def _coerce(hint: Any, value: Any, where: str) -> Any:
    """Convert a YAML value to the field's declared type where that is unambiguous."""
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, where)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _coerce(args[0], value, where) if len(args) == 1 else value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        args = typing.get_args(hint)
        item = args[0] if args else Any
        out = [_coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        return dict(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def to_dict(config: Any) -> dict[str, Any]:
    """Plain-dict form of a dataclass config (tuples become lists), for YAML and JSON."""
    def plain(v: Any) -> Any:
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v
    return plain(dataclasses.asdict(config))


PROJECT_ROOT = Path(__file__).resolve().parents[1]  # holds configs/ and checkpoints/


def project_path(path: str | Path) -> Path:
    """``path`` as given when it exists from the working folder, else from the project root when it exists
    there (so the repo-relative defaults, configs/... and checkpoints/..., work from any folder)."""
    path = Path(path).expanduser()
    if path.exists() or path.is_absolute() or not (PROJECT_ROOT / path).exists():
        return path
    return PROJECT_ROOT / path


def read_yaml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """The mapping in a YAML file (empty file: {}); relative paths resolve by ``project_path``."""
    path = project_path(path)
    if not path.is_file():
        raise ConfigError(f"{what} not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(data).__name__}")
    return data


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s keys on top, sections merged key by key (neither is modified)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = deep_merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``"section.key=value"`` as the nested mapping ``{"section": {"key": value}}``, the value read as YAML
    (so ``0.65`` is a number, ``[1, 2]`` a list); for a run that changes one setting of a config file."""
    dotted, sep, value = text.partition("=")
    keys = dotted.strip().split(".")
    if not sep or not all(keys):
        raise ConfigError(f"--set {text!r}: expected SECTION.KEY=VALUE, e.g. arm.carry_height_m=0.65")
    try:
        out: Any = yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {text!r}: the value is not valid YAML: {exc}") from None
    for key in reversed(keys):
        out = {key: out}
    return out


def load_config(cls: type[T], path: str | Path | None, overrides: list[str] | tuple[str, ...] = ()) -> T:
    """Read a YAML file into ``cls``; ``None`` gives the defaults. Relative paths resolve by ``project_path``.
    ``overrides`` (``parse_override`` texts) replace keys of the file before it is checked, so a mistyped key
    is refused as in the file itself."""
    if path is None and not overrides:
        return cls()
    source = project_path(path) if path is not None else None
    data = read_yaml(source) if source is not None else {}
    for text in overrides:
        data = deep_merge(data, parse_override(text))
    try:
        return from_dict(cls, data)
    except ConfigError as exc:
        where = str(source) if source is not None else "defaults"
        raise ConfigError(f"{where}{' with --set ' + ', '.join(overrides) if overrides else ''}: {exc}") from None
