"""YAML reading that remembers where each value was, so errors can name file and line."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NoReturn

import yaml

from inertia_study.errors import DescriptionError, where


class Mapping(dict):
    """A YAML mapping that knows its file and the line of each key (1-based)."""

    path: Path
    line: int
    lines: dict[str, int]

    def at(self, key: str | None = None) -> str:
        """Location prefix for ``key`` (or for the mapping itself)."""
        line = self.lines.get(key, self.line) if key is not None else self.line
        return where(self.path, line)

    def fail(self, key: str | None, message: str) -> DescriptionError:
        """A :class:`DescriptionError` located at ``key``."""
        return DescriptionError(f"{self.at(key)}{message}")

    def require(self, key: str, what: str = "") -> Any:
        """The value of ``key``; an error naming the missing field otherwise."""
        if key not in self:
            context = f" in {what}" if what else ""
            return self._missing(key, context)
        return self[key]

    def _missing(self, key: str, context: str) -> NoReturn:
        raise self.fail(None, f"missing field {key!r}{context}")

    def number(self, key: str, default: float | None = None, *, what: str = "") -> float:
        """A finite number at ``key`` (``default`` when absent and a default is given)."""
        if key not in self:
            if default is None:
                self._missing(key, f" in {what}" if what else "")
            return float(default)
        return to_number(self[key], self, key)

    def vector(self, key: str, size: int, default: list[float] | None = None) -> list[float]:
        """A list of ``size`` finite numbers at ``key``."""
        if key not in self:
            if default is None:
                self._missing(key, "")
            return list(default)
        value = self[key]
        if not isinstance(value, list) or len(value) != size:
            raise self.fail(key, f"{key!r} must be a list of {size} numbers, found {value!r}")
        return [to_number(v, self, key) for v in value]

    def check_keys(self, allowed: set[str], what: str) -> None:
        """Reject keys outside ``allowed`` (typos must not pass silently)."""
        for key in self:
            if key not in allowed:
                raise self.fail(
                    key, f"unknown field {key!r} in {what} (allowed: {', '.join(sorted(allowed))})"
                )


def to_number(value: Any, mapping: Mapping, key: str) -> float:
    """``value`` as a finite float, or an error located at ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise mapping.fail(key, f"{key!r} must be a number, found {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise mapping.fail(key, f"{key!r} must be finite, found {value!r}")
    return number


class _Loader(yaml.SafeLoader):
    """SafeLoader whose mappings are :class:`Mapping` objects with line numbers."""


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> Mapping:
    result = Mapping()
    result.path = loader.source_path
    result.line = node.start_mark.line + 1
    result.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        result[key] = loader.construct_object(value_node, deep=True)
        result.lines[str(key)] = key_node.start_mark.line + 1
    return result


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(path: Path) -> Mapping:
    """Read a YAML file whose top level is a mapping; errors name the file and line."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise DescriptionError(f"{path}: cannot read: {err.strerror or err}") from err
    loader = _Loader(text)
    loader.source_path = path
    try:
        data = loader.get_single_data()
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise DescriptionError(f"{where(path, line)}invalid YAML: {problem}") from err
    finally:
        loader.dispose()
    if not isinstance(data, Mapping):
        raise DescriptionError(f"{path}: expected a YAML mapping at the top level")
    return data
