"""Frozen-dataclass configs loaded from TOML, strictly: an unknown key or a wrong type is a ConfigError.

Every configurable part of the toolkit owns a frozen dataclass (``SimConfig``, ``SlamConfig``, ...);
this module turns nested TOML tables into those dataclasses and back, and applies ``a.b.c=value``
overrides from the command line.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import types
import typing
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, TypeVar

from lmslam.errors import ConfigError, DataFormatError, MissingDataError

T = TypeVar("T")

#: A config field that roots a ``numpy.random.SeedSequence``, which takes integers >= 0 only: loading
#: checks it here, so that a negative seed is one error naming its key, not numpy's traceback.
Seed = Annotated[int, "seed"]


def check_seed(key: str, value: Any) -> int:
    """``value`` as a seed, or a ConfigError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(key, f"a seed must be an integer >= 0, got {value!r}")
    return value


def check_number(key: str, value: Any, *, above: float | None = None, at_least: float | None = None,
                 at_most: float | None = None) -> float:
    """``value`` if it is a finite number within the given bounds, else a ConfigError naming ``key``.

    For the range checks of the config classes: a plain ``value <= 0`` lets NaN through (every comparison
    with NaN is false) and inf then fails deep inside numpy or gtsam; here both are rejected up front."""
    try:
        ok = not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
    except OverflowError:  # an int too large for a float
        ok = False
    ok = ok and (above is None or value > above) and (at_least is None or value >= at_least)
    ok = ok and (at_most is None or value <= at_most)
    if not ok:
        rules = [f"{op} {bound:g}" for op, bound in ((">", above), (">=", at_least), ("<=", at_most))
                 if bound is not None]
        rule = f" {' and '.join(rules)}" if rules else ""
        raise ConfigError(key, f"must be a finite number{rule}, got {value!r}")
    return float(value)


def _coerce(tp: Any, value: Any, key: str) -> Any:
    if tp == Seed:
        return check_seed(key, value)
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(key, f"expected a table, got {type(value).__name__}")
        return from_dict(tp, value, prefix=key)  # type: ignore[arg-type]
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, key)
            except ConfigError as err:
                errors.append(err.why)
        raise ConfigError(key, "; ".join(errors))
    if origin is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError(key, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(key, f"expected a list, got {type(value).__name__}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{key}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(key, f"expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
        return value
    return value


def _paths_to(cls: type, name: str, depth: int = 3) -> list[str]:
    """Dotted paths of the nested config tables below ``cls`` that have a key ``name`` (shortest first):
    what a user who wrote ``slam.x`` where the config nests it as ``episode.slam.x`` meant."""
    found: list[str] = []
    if depth == 0:
        return found
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        sub = hints[f.name]
        if dataclasses.is_dataclass(sub) and isinstance(sub, type):
            found += [f"{f.name}.{name}"] if any(g.name == name for g in dataclasses.fields(sub)) else []
            found += [f"{f.name}.{p}" for p in _paths_to(sub, name, depth - 1)]
    return sorted(found, key=lambda p: p.count("."))


def from_dict(cls: type[T], data: dict[str, Any], prefix: str = "", base: T | None = None) -> T:
    """Build dataclass ``cls`` from a (nested) mapping, the keys it leaves out ``base``'s (else the
    defaults); unknown keys and bad types raise ConfigError. A table is laid over its field's default, so
    a table that sets one key keeps the others of the enclosing config's default (a driver's
    ``Evaluation(associations=("nn",))``), not those of the table's class."""
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    names = set(fields)
    for key in data:
        if key not in names:
            full = f"{prefix}.{key}" if prefix else key
            meant = [f"{prefix}.{p}" if prefix else p for p in _paths_to(cls, key)]
            hint = f"; did you mean '{meant[0]}'?" if meant else ""
            raise ConfigError(full, f"unknown key (known: {', '.join(sorted(names))}){hint}")
    kwargs = {}
    for name, value in data.items():
        full = f"{prefix}.{name}" if prefix else name
        tp = hints[name]
        if dataclasses.is_dataclass(tp) and isinstance(value, dict):
            under = getattr(base, name) if base is not None else _default(fields[name])
            kwargs[name] = from_dict(tp, value, full, under)  # type: ignore[arg-type]
        else:
            kwargs[name] = _coerce(tp, value, full)
    try:
        obj = dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)  # type: ignore[type-var]
    except ConfigError as err:
        raise ConfigError(qualified(prefix, err.key), err.why) from None
    except TypeError as err:
        raise ConfigError(prefix or cls.__name__, str(err)) from None
    return obj


def _default(field: dataclasses.Field[Any]) -> Any:
    """A field's default value, None where it has none."""
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None if field.default is dataclasses.MISSING else field.default


def qualified(prefix: str, key: str) -> str:
    """The full dotted key of ``key``, raised by a config's own checks, which know only the last parts of
    where they sit: ``qualified("episode.slam", "robust_scale")`` is "episode.slam.robust_scale",
    ``qualified("episode.evaluation", "evaluation.runs")`` "episode.evaluation.runs"."""
    outer, inner = prefix.split(".") if prefix else [], key.split(".")
    for k in range(min(len(outer), len(inner)), 0, -1):
        if outer[-k:] == inner[:k]:
            return ".".join([*outer[:-k], *inner])
    return ".".join([*outer, *inner])


#: Field metadata of an option added after results were recorded whose default does what the code did
#: before the option existed: `identity` leaves the option out while it is at that default, so the
#: fingerprints of finished runs stay valid and an upgrade does not recompute them.
NEUTRAL_DEFAULT: dict[str, bool] = {"neutral_default": True}


def to_dict(obj: Any) -> dict[str, Any]:
    """The plain-data form of a config dataclass (tuples become lists), fit for TOML/JSON."""
    return _plain(obj, identity=False)


def differences(a: Any, b: Any, common: bool = False, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, value in ``a``, value in ``b``) wherever two nested config dicts differ, by key; a key
    one lacks has the value None there, or with ``common`` only the keys both have count (a file written by
    an older version lacks the keys added since)."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = set(a) & set(b) if common else set(a) | set(b)
        out = []
        for k in sorted(keys):
            out += differences(a.get(k), b.get(k), common, f"{prefix}.{k}" if prefix else k)
        return out
    return [] if a == b else [(prefix, a, b)]


def identity(obj: Any) -> dict[str, Any]:
    """`to_dict` without the `NEUTRAL_DEFAULT` options at their defaults: what decides a result, for
    fingerprints."""
    return _plain(obj, identity=True)


def _plain(v: Any, identity: bool) -> Any:
    if dataclasses.is_dataclass(v):
        return {
            f.name: _plain(getattr(v, f.name), identity)
            for f in dataclasses.fields(v)
            if not (identity and f.metadata.get("neutral_default") and getattr(v, f.name) == _default(f))
        }
    if isinstance(v, tuple | list):
        return [_plain(x, identity) for x in v]
    return v


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a syntax error names the file and line."""
    path = Path(path)
    if path.is_dir():
        raise DataFormatError(path, None, "is a folder, not a config file")
    if not path.is_file():
        raise MissingDataError(f"{path}: config file not found")
    try:  # utf-8-sig: a byte-order mark (some Windows editors write one) was "Invalid statement" at 1:1
        return tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        line = getattr(err, "lineno", None)
        raise DataFormatError(path, line, f"invalid TOML: {err}") from None
    except UnicodeDecodeError as err:  # TOML is UTF-8 by definition
        raise DataFormatError(path, None, f"not a TOML file: not UTF-8 text (byte {err.start})") from None


def deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with the tables of ``over`` merged in recursively (``over`` wins)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def given_by(key: str, keys: Iterable[str]) -> str | None:
    """The one of ``keys`` that config key ``key`` (``a.b``, or an element's ``a.b[0]``) is or lies below,
    else None: which override a bad value came from, so that the file is not blamed for it."""
    return next((k for k in keys if key == k or key.startswith((f"{k}.", f"{k}["))), None)


def load(cls: type[T], path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> T:
    """Defaults of ``cls``, updated from a TOML file and then from dotted ``overrides``."""
    data: dict[str, Any] = read_toml(path) if path is not None else {}
    for dotted, value in (overrides or {}).items():
        set_dotted(data, dotted, value)
    try:
        return from_dict(cls, data)
    except ConfigError as err:
        if path is None or given_by(err.key, overrides or {}):
            raise
        raise in_file(err, path) from None


def in_file(err: ConfigError, path: str | Path, at: str | None = None) -> ConfigError:
    """``err``, a bad value of TOML file ``path``, naming the file and the line that sets its key (or key
    ``at``: a table of it, where the file leaves the key itself to a default)."""
    return ConfigError(err.key, f"{err.why} ({_where(Path(path), at or err.key)})")


def config_key(cls: type, key: str, tables: Sequence[str] = ("",)) -> str | None:
    """The full key of config ``cls`` that ``key`` is, raised by a check that knows only its part of the
    config (``sim.navigation.robot_radius`` of the EpisodeConfig at ``episode`` in a learning config): the
    first of ``tables`` under which it is one of ``cls``'s keys, else None (a plugin's, an option's)."""
    for table in tables:
        full = qualified(table, key)
        node: Any = cls
        for part in re.sub(r"\[\d+\]", "", full).split("."):
            if not (dataclasses.is_dataclass(node) and part in {f.name for f in dataclasses.fields(node)}):
                break
            node = typing.get_type_hints(node)[part]
        else:
            return full
    return None


def sets(data: Mapping[str, Any], key: str) -> bool:
    """Whether nested ``data`` (a TOML file's) gives config key ``key`` (of an element, ``a.b[0]``: its
    list)."""
    node: Any = data
    for part in re.sub(r"\[\d+\]", "", key).split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True


def located(err: ConfigError, cls: type, path: str | Path | None, overrides: Iterable[str] = (),
            tables: Sequence[str] = ("",)) -> ConfigError:
    """``err``, raised by a check made after config ``cls`` loaded from TOML file ``path`` (while its world
    was built or its episodes planned), named by its full key (`config_key`), with the file and line that
    set its value; a value of ``overrides`` (--set) or a default is named by its key alone, as at load.
    ``err`` itself where its key is none of ``cls``'s."""
    key = config_key(cls, err.key, tables)
    if key is None:
        return err
    if path is None or given_by(key, overrides) or not sets(read_toml(path), key):
        return ConfigError(key, err.why)
    return in_file(ConfigError(key, err.why), path)


@contextmanager
def locating(cls: type, path: str | Path | None, overrides: Iterable[str] = (),
             tables: Sequence[str] = ("",)) -> Iterator[None]:
    """Within the block, a ConfigError of config ``cls`` is `located`: what a command that loaded ``cls``
    from ``path`` wraps the building of its world and its episodes in (not the loading, which locates its
    own errors)."""
    keys = list(overrides)
    try:
        yield
    except ConfigError as err:
        named = located(err, cls, path, keys, tables)
        if named is err:
            raise
        raise named from None


_HEADER = re.compile(r"^\s*\[+\s*([^\]]+?)\s*\]+")
_ASSIGNED = re.compile(r"""^\s*((?:"[^"]*"|'[^']*'|[\w-]+)(?:\s*\.\s*(?:"[^"]*"|'[^']*'|[\w-]+))*)\s*=""")


def _key_parts(key: str) -> list[str]:
    return [part.strip().strip("\"'") for part in key.split(".")]


def _where(path: Path, dotted: str) -> str:
    """``path``, with the line that sets ``dotted`` (``key =`` under its table, or its ``[table]``), else the
    one line that sets its last part, when exactly one line does."""
    dotted = re.sub(r"\[\d+\]", "", dotted)  # an element's error, 'evaluation.approaches[0]': its list's line
    last = dotted.rsplit(".", 1)[-1]
    table: list[str] = []
    exact, by_name = [], []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if header := _HEADER.match(line):
            key = table = _key_parts(header.group(1))
        elif assigned := _ASSIGNED.match(line):
            key = table + _key_parts(assigned.group(1))
        else:
            continue
        exact += [i] if ".".join(key) == dotted else []
        by_name += [i] if key[-1] == last else []
    lines = exact or by_name
    return f"{path}:{lines[0]}" if len(lines) == 1 else str(path)


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """``set_dotted(d, "sim.sensor.radius", 1.0)`` sets ``d["sim"]["sensor"]["radius"]``."""
    *heads, last = dotted.split(".")
    node = data
    for head in heads:
        node = node.setdefault(head, {})
        if not isinstance(node, dict):
            raise ConfigError(dotted, f"'{head}' is not a table")
    node[last] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` from the CLI; the value is read as TOML (numbers, booleans, lists, strings)."""
    key, equals, raw = text.partition("=")
    # an empty name ("=3", ".a=1", "a..b=1") was an unknown key '' or 'a' blamed on the config file
    if not equals or not all(part.strip() for part in key.split(".")):
        raise ConfigError(text, "an override must look like key=value, the key a dotted name (sim.markers)")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw.strip().startswith(("[", "{")):
            why = f"{raw!r} is not a TOML list or table (strings in one need quotes: [\"ours\", \"never\"])"
            raise ConfigError(key.strip(), why) from None
        value = raw
    return key.strip(), value


def replace(obj: T, **changes: Any) -> T:
    """``dataclasses.replace`` for nested configs: ``replace(cfg, **{"sim.detector.radius": 1.0})``, the
    Python form of ``--set``. A key the config lacks, or a value its checks refuse, is a ConfigError naming
    the whole dotted key."""
    return _replace(obj, changes, "")


def _replace(obj: T, changes: Mapping[str, Any], prefix: str) -> T:
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(prefix, f"is a value ({obj!r}), not a table of keys")
    names = {f.name for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise ConfigError(qualified(prefix, head), f"unknown key (known: {', '.join(sorted(names))})")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, sub in nested.items():
        direct[head] = _replace(getattr(obj, head), sub, qualified(prefix, head))
    try:
        return dataclasses.replace(obj, **direct)  # type: ignore[type-var]
    except ConfigError as err:  # a config's own check knows only the last parts of its key
        raise ConfigError(qualified(prefix, err.key), err.why) from None


def toml_dumps(data: dict[str, Any]) -> str:
    """TOML text of a nested dict of numbers, strings, booleans and lists (None values are left out)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, int | float):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    lines: list[str] = []

    def table(d: dict[str, Any], name: str) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and v is not None}
        if name and (scalars or not any(isinstance(v, dict) for v in d.values())):
            lines.append(f"\n[{name}]")
        lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(v, f"{name}.{k}" if name else k)

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
