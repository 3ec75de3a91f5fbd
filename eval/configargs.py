"""Command-line flags generated from frozen config dataclasses, one flag per field.

A field's type decides how its text is parsed, its ``metadata["help"]`` is the flag's help, and
``metadata["flags"]`` may add short aliases. The same parser reads config-file values, so a flag
and a file entry say the same thing.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import functools
import math
import numbers
import os
import re
import types
import typing
from typing import Any, Literal, get_args, get_origin

from eval.errors import ConfigValueError, RunConfigError

NONE_WORDS = ("none", "null", "")
# A piece after an item that has its own values (``tube#scale=2,mass=0.3``): one more of them.
_OWN_VALUE = re.compile(r"^\s*[A-Za-z_]+\s*=")


@functools.cache  # a config checks its values against them at every construction
def field_types(config_cls: type) -> dict[str, Any]:
    """Resolved type hints of a config dataclass."""
    return typing.get_type_hints(config_cls)


def did_you_mean(name: str, names) -> str:
    """``" (did you mean 'NAME'?)"`` for the one of ``names`` closest to a mistyped ``name``, or
    nothing where none is close: for a refusal's message."""
    close = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def split_items(text: str) -> list[str]:
    """The comma-separated items of ``text``, stripped (empty ones kept); an item with its own
    values (``NAME#key=value,key=value``, as objects are written) keeps the commas between them,
    and so does an existing file or folder whose path holds some (``scans, red/cup,2.obj``)."""
    pieces = text.split(",")
    items: list[str] = []
    start = 0
    while start < len(pieces):
        if items and "#" in items[-1] and _OWN_VALUE.match(pieces[start]):
            items[-1] += "," + pieces[start].strip()
            start += 1
            continue
        end = _path_end(pieces, start)
        items.append(",".join(pieces[start:end]).strip())
        start = end
    return items


_MOST_COMMAS_IN_A_PATH = 8  # bounds the look-ahead: a long list costs a few checks per item


def assignment(item: str, flag: str, form: str) -> tuple[str, str]:
    """A ``flag`` item ``NAME=VALUE`` as (field name, value text), dashes in the name read as
    underscores; a missing ``=`` or value is refused, saying to write ``form``."""
    name, sep, value = item.partition("=")
    if not sep or not value.strip():
        raise RunConfigError(f"{flag} {item!r}: write {form}")
    return name.strip().replace("-", "_"), value


def _path_end(pieces: list[str], start: int) -> int:
    """One past the last of ``pieces[start:]`` that the longest existing path joins from
    ``start`` (its last piece may carry ``#`` values); ``start + 1`` where none does."""
    for end in range(min(len(pieces), start + _MOST_COMMAS_IN_A_PATH + 1), start + 1, -1):
        joined, last = ",".join(pieces[start:end]), pieces[end - 1]
        if os.path.exists(joined.strip()) or (
            "#" in last
            and os.path.exists(
                ",".join([*pieces[start : end - 1], last.rpartition("#")[0]]).strip()
            )
        ):
            return end
    return start + 1


def parse_value(text: str, kind: Any, name: str) -> Any:
    """Parses the text form of one field value (as written on the command line)."""
    origin, args = get_origin(kind), get_args(kind)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if text.strip().lower() in NONE_WORDS and len(inner) < len(args):
            return None
        return parse_value(text, inner[0], name)
    if origin is Literal:
        if text not in args:
            raise ConfigValueError(
                f"{name} must be one of {', '.join(map(str, args))}; got {text!r}"
            )
        return text
    if origin is tuple:
        return _parse_tuple(text, args, name)
    if kind is bool:
        lowered = text.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ConfigValueError(f"{name} must be true or false; got {text!r}")
    try:
        value = kind(text)
    except (TypeError, ValueError) as exc:
        said = _KIND_WORDS.get(kind, f"a {kind.__name__}")
        raise ConfigValueError(f"{name} must be {said}; got {text!r}") from exc
    if kind is float and not math.isfinite(value):  # nan passes every range check as False
        raise ConfigValueError(f"{name} must be a finite number; got {text!r}")
    return value


# A field's type as its error names it.
_KIND_WORDS = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def check_value(value: Any, kind: Any, name: str) -> Any:
    """``value`` as a field of type ``kind`` holds it, as a Python caller gives it (``parse_value``
    reads text): a list as a tuple, an int as a float where a float is meant, a path as text.

    Raises:
        ConfigValueError: a value of another type (``poses="2"``, ``h=None``), a non-finite
            float or a choice not offered.
    """
    origin, args = get_origin(kind), get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        return check_value(value, next(a for a in args if a is not type(None)), name)
    if origin is Literal:
        if value not in args:
            raise ConfigValueError(
                f"{name} must be one of {', '.join(map(str, args))}; got {value!r}"
            )
        return value
    if origin is tuple:
        if not isinstance(value, tuple | list):
            raise ConfigValueError(f"{name} must be a tuple or list; got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(check_value(item, args[0], name) for item in value)
        if len(value) != len(args):
            raise ConfigValueError(
                f"{name} needs {len(args)} values; got {len(value)} in {value!r}"
            )
        return tuple(check_value(v, arg, name) for v, arg in zip(value, args, strict=True))
    if kind is str and isinstance(value, os.PathLike):
        return os.fspath(value)
    wanted = {int: numbers.Integral, float: numbers.Real}.get(kind, kind)
    if not isinstance(value, wanted) or (kind is not bool and isinstance(value, bool)):
        raise ConfigValueError(f"{name} must be {_KIND_WORDS.get(kind, kind)}; got {value!r}")
    if kind is float and not math.isfinite(value):
        raise ConfigValueError(f"{name} must be a finite number; got {value!r}")
    return kind(value)


def _parse_tuple(text: str, args: tuple[Any, ...], name: str) -> tuple[Any, ...]:
    items = [item for item in split_items(text) if item]
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(parse_value(item, args[0], name) for item in items)
    flat = _flat_arity(args)
    if len(items) != sum(flat):
        raise ConfigValueError(
            f"{name} needs {sum(flat)} comma-separated numbers; got {len(items)} in {text!r}"
        )
    values, start = [], 0
    for arg, width in zip(args, flat, strict=True):
        chunk = items[start : start + width]
        start += width
        values.append(
            _parse_tuple(",".join(chunk), get_args(arg), name)
            if get_origin(arg) is tuple
            else parse_value(chunk[0], arg, name)
        )
    return tuple(values)


def _flat_arity(args: tuple[Any, ...]) -> list[int]:
    return [sum(_flat_arity(get_args(a))) if get_origin(a) is tuple else 1 for a in args]


def format_value(value: Any) -> str:
    """Text form of a field value, the inverse of ``parse_value``."""
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return ",".join(format_value(v) for v in value)
    return str(value)


def add_config_flags(
    parser: argparse.ArgumentParser,
    config_cls: type,
    title: str,
    sections: dict[str, tuple[str, ...]] | None = None,
) -> None:
    """Adds one ``--field-name`` flag per field of ``config_cls`` to ``parser``, under
    ``title``, or under ``title — SECTION`` for the fields ``sections`` puts in a section."""
    sections = sections or {}
    section_of = {name: key for key, names in sections.items() for name in names}
    groups = {key: parser.add_argument_group(f"{title} — {key}") for key in sections}
    hints = field_types(config_cls)
    for field in dataclasses.fields(config_cls):
        key = section_of.get(field.name)
        if key is None and None not in groups:  # the fields no section names, after them
            groups[None] = parser.add_argument_group(title)
        group = groups[key]
        flags = [f"--{field.name.replace('_', '-')}", *field.metadata.get("flags", ())]
        default = format_value(field.default)
        kind = hints[field.name]
        if kind is bool:
            shape: dict[str, Any] = {"action": argparse.BooleanOptionalAction}  # --no-name too
        elif _any_length(kind):  # --objects a.obj b.obj (a shell glob), a,b or --objects b too
            metavar = field.name.removesuffix("s").upper()
            shape = {"nargs": "+", "action": "extend", "metavar": metavar}
        else:
            shape = {"metavar": _metavar(kind)}
        group.add_argument(
            *flags,
            dest=f"{config_cls.__name__}.{field.name}",
            default=argparse.SUPPRESS,
            help=f"{field.metadata.get('help', '')} (default: {default})",
            **shape,
        )


def config_from_args(args: argparse.Namespace, config_cls: type, base: Any | None = None) -> Any:
    """Builds ``config_cls`` from the flags given (others keep ``base``'s or default values)."""
    hints = field_types(config_cls)
    changes = {}
    for field in dataclasses.fields(config_cls):
        key = f"{config_cls.__name__}.{field.name}"
        if hasattr(args, key):
            value = getattr(args, key)  # text, a flag's bool (--name / --no-name) or texts
            if isinstance(value, list):  # the values after a flag of several (nargs)
                value = ",".join(value)
            changes[field.name] = (
                value
                if isinstance(value, bool)
                else parse_value(value, hints[field.name], field.name)
            )
    base = base if base is not None else config_cls()
    return dataclasses.replace(base, **changes)


def _any_length(kind: Any) -> bool:
    """Whether ``kind`` is a tuple of any length (``tuple[str, ...]``)."""
    return get_origin(kind) is tuple and get_args(kind)[1:] == (Ellipsis,)


def _metavar(kind: Any) -> str:
    origin, args = get_origin(kind), get_args(kind)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return f"{_metavar(inner[0])}|none"
    if origin is Literal:
        return "{" + ",".join(map(str, args)) + "}"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"{_metavar(args[0])},..."
        return ",".join(["X"] * sum(_flat_arity(args)))
    return getattr(kind, "__name__", "VALUE").upper()


def load_config_file(path: str, config_cls: type) -> Any:
    """A config from a TOML file of field = value lines, or from a run's manifest.json.

    Keys are the field names (dashes allowed); a value is written as in TOML (lists for tuples)
    or as the text a flag would take. Unknown keys are refused.
    """
    import json
    import tomllib
    from pathlib import Path

    file = Path(path)
    if not file.is_file():
        raise ConfigValueError(f"{file}: no such config file")
    if file.suffix.lower() not in (".toml", ".json"):
        raise ConfigValueError(
            f"{file}: a config file is TOML (.toml, run fields) or a run's manifest.json"
        )
    manifest = file.suffix.lower() == ".json"
    try:
        entries = json.loads(file.read_text()) if manifest else tomllib.loads(file.read_text())
    except (ValueError, OSError) as exc:
        raise ConfigValueError(f"{file}: cannot read it ({exc})") from exc
    if manifest:
        if not isinstance(entries, dict) or "config" not in entries:
            raise ConfigValueError(f"{file}: not a run's manifest.json (no 'config' entry)")
        entries = entries["config"]
    return config_from_entries(entries, config_cls, file)


def config_from_entries(entries: dict, config_cls: type, source: Any) -> Any:
    """A config from a file's ``field = value`` entries (``source``, the file, names it in
    errors); unknown keys are refused."""
    hints = field_types(config_cls)
    changes = {}
    for key, value in entries.items():
        name = key.replace("-", "_")
        if name not in hints:
            raise ConfigValueError(
                f"{source}: unknown field {key!r}{did_you_mean(name, hints)}; see --help for "
                "the fields"
            )
        changes[name] = value_from_file(value, hints[name], name)
    return config_cls(**changes)


def value_from_file(value: Any, kind: Any, name: str) -> Any:
    """A field's value as a TOML or JSON file holds it (a list for a tuple, or a flag's text)."""
    if isinstance(value, str):
        return parse_value(value, kind, name)
    if isinstance(value, list) and get_args(kind)[1:] == (Ellipsis,):  # its items as they are
        return tuple(value_from_file(item, get_args(kind)[0], name) for item in value)
    if isinstance(value, list):
        if not takes_several(kind):  # h = [0.3] would pass as 0.3 and [0.3, 0.4] fail as text
            raise ConfigValueError(f"{name} takes one value, not a list; got {value!r}")
        return parse_value(",".join(map(str, _flatten(value))), kind, name)
    if isinstance(value, bool) or value is None:
        return parse_value(format_value(value), kind, name)
    return parse_value(str(value), kind, name)


def takes_several(kind: Any) -> bool:
    """Whether a field of type ``kind`` (optional or not) holds a tuple of values."""
    if get_origin(kind) in (typing.Union, types.UnionType):
        return any(takes_several(arg) for arg in get_args(kind) if arg is not type(None))
    return get_origin(kind) is tuple


def _flatten(items: list) -> list:
    return [x for item in items for x in (_flatten(item) if isinstance(item, list) else [item])]
