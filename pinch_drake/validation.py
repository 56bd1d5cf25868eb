"""What every config's ``validate`` shares: the error it raises and the checks it is made of."""

from __future__ import annotations

import dataclasses as dc
import math
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump, yaml_load_typed


MAX_SECONDS = 1e6  # 11.6 days: a longer duration (simulated or waited) is a typo, not a plan


class ScenarioError(ValueError):
    """A scenario (or other config file) that cannot be run; the message names the file and the
    field, and says what would be valid."""


def require(ok: bool, field: str, message: str) -> None:
    """Raises ScenarioError ``<field>: <message>`` unless ``ok``."""
    if not ok:
        raise ScenarioError(f"{field}: {message}")


def finite_positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


def finite_nonnegative(x: float) -> bool:
    return math.isfinite(x) and x >= 0


def all_finite(values) -> bool:
    return all(math.isfinite(x) for x in values)


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that gives a key twice (PyYAML keeps the last)."""


def _mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key '{key}' given twice (lines {seen[key] + 1} and "
                            f"{key_node.start_mark.line + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def parse_yaml(text: str, where: str):
    """The YAML document ``text`` (a mapping or empty), strictly: ScenarioError ``<where>: ...``
    in one line for text that is not well-formed YAML, a key given twice, or not a mapping."""
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError(f"{where}: not valid YAML: {at}{problem}") from None
    if data is not None and not isinstance(data, dict):
        raise ScenarioError(f"{where}: needs a mapping of field names to values at the top "
                            f"level, got {type(data).__name__}")
    return data or {}


def parse_yaml_value(text: str, where: str):
    """One YAML value (a number, a string, a list, ...) as ``--set KEY=VALUE`` gives it."""
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError(f"{where}: the value is not valid YAML: {problem}") from None


def read_yaml_file(path) -> tuple[str, dict]:
    """(text, data) of a YAML config file; ScenarioError naming the file, in one line, for a
    missing file, a folder, a file that is not UTF-8 text, or YAML that ``parse_yaml`` refuses."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: is a folder, not a YAML file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot be read ({e.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (not UTF-8): is it really a YAML "
                            f"scenario?") from None
    if "\0" in text:
        raise ScenarioError(f"{path}: not a text file (it holds NUL bytes)")
    return text, parse_yaml(text, str(path))


def load_typed(schema, path: Path | None, defaults=None, text: str | None = None,
               where: str | None = None):
    """``yaml_load_typed`` of the file ``path`` (or of ``text``), its errors as one-line
    ScenarioErrors naming ``where`` (default: the file) and, for a value of the wrong type or
    shape, the dotted name of the field. The YAML is read strictly first (read_yaml_file: not
    well-formed, a key given twice, not a mapping: each one line)."""
    where = where or str(path)
    if text is None:
        text, data = read_yaml_file(path)
    else:
        data = parse_yaml(text, where)
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except RuntimeError as e:
        raise ScenarioError(f"{where}: {_first_line(e)}") from None
    except (AssertionError, TypeError, ValueError) as e:  # Drake's YAML reader on a wrong shape
        field = _bad_field(schema, data)
        raise ScenarioError(f"{where}: {field + ': ' if field else ''}a value has the wrong type "
                            f"or shape ({_first_line(e)})") from None


def _bad_field(schema, data, prefix: str = "") -> str | None:
    """The dotted name of the first field in the YAML mapping ``data`` that ``schema`` cannot
    load, descending into nested dataclasses."""
    if not isinstance(data, dict):
        return None
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        try:
            yaml_load_typed(schema=schema, data=yaml_dump({key: value}),
                            allow_schema_with_no_yaml=True)
        except (AssertionError, TypeError, ValueError):
            hint = hints.get(key)
            inner = [t for t in (hint, *typing.get_args(hint)) if dc.is_dataclass(t)]
            deeper = _bad_field(inner[0], value, f"{prefix}{key}.") if inner else None
            return deeper or f"{prefix}{key}"
        except RuntimeError:
            continue
    return None


def _first_line(e: Exception) -> str:
    return str(e).strip().splitlines()[0]
