"""The one YAML reader (robots, drives overlays, motion programs): YAML 1.2 values, bounded work.

Every value remembers where it was, so errors can name file and line. The reader is PyYAML's
pure-Python safe loader (no tag runs code) with these changes:

* **YAML 1.2 core schema** for plain scalars: ``4e-05`` and ``1e3`` are floats (YAML 1.1
  wants a dot), ``012`` is twelve (not octal ten), ``0o17`` and ``0x1F`` are integers,
  ``1:30`` is a string (not ninety), only ``true``/``false`` are booleans (``yes``, ``no``,
  ``on``, ``off`` are strings) and ``null``, ``~`` or nothing is null. Integers stay ``int``.
* **Refused, with the line:** bytes that are not UTF-8 and control characters (line and
  column), a key given twice in one mapping (both lines), a mapping key that is not a scalar
  (a list or a mapping), an alias to a node that contains it.
* **Merge keys** (``<<: *defaults`` or ``<<: [*a, *b]``) are read: the mapping's own keys
  win, then the merged mappings in the order given.
* **Bounded work** (:mod:`inertia_study.model.limits`): the file size, the nesting depth and
  the number of nodes once aliases are expanded (a billion-laughs file is refused while it
  is being read, in milliseconds), all before any value is built.
"""

from __future__ import annotations

import math
import os
import re
import reprlib
from pathlib import Path
from typing import Any, NoReturn

import yaml

from inertia_study.errors import DescriptionError, where
from inertia_study.model.limits import MAX_MAGNITUDE, MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES

INT_TAG = "tag:yaml.org,2002:int"
FLOAT_TAG = "tag:yaml.org,2002:float"
BOOL_TAG = "tag:yaml.org,2002:bool"
NULL_TAG = "tag:yaml.org,2002:null"
MERGE_TAG = "tag:yaml.org,2002:merge"
ANCHOR_KEY, ANCHOR_PREFIX = "defaults", "x-"  # top-level keys that only hold anchors
MAX_INT_DIGITS = 400  # beyond any float; Python's own int() stops at 4300 digits
ComposerError, ConstructorError = yaml.composer.ComposerError, yaml.constructor.ConstructorError
MappingNode, ScalarNode, SequenceNode = yaml.MappingNode, yaml.ScalarNode, yaml.SequenceNode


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
            raise self.fail(key, f"{key!r} must be a list of {size} numbers, found {shown(value)}")
        return [to_number(v, self, key) for v in value]

    def check_keys(self, allowed: set[str], what: str, *, anchors: bool = False) -> None:
        """Reject keys outside ``allowed`` (typos must not pass silently).

        With ``anchors`` (the top level of a file), ``defaults`` and keys starting with
        ``x-`` are allowed too and mean nothing: places to define anchors that merge keys
        (``<<: *name``) use elsewhere in the file.
        """
        for key in self:
            if anchors and (key == ANCHOR_KEY or (isinstance(key, str) and key.startswith(ANCHOR_PREFIX))):
                continue
            if key not in allowed:
                raise self.fail(
                    key, f"unknown field {shown(key)} in {what} (allowed: {', '.join(sorted(allowed))})"
                )


def shown(value: Any, width: int = 60) -> str:
    """``repr(value)`` cut to ``width`` characters, for messages (a value may be large)."""
    text = _SHORT.repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def _short_repr() -> reprlib.Repr:
    short = reprlib.Repr()  # Python 3.11's takes no arguments
    short.maxlevel, short.maxlist, short.maxdict, short.maxtuple, short.maxset = 3, 6, 6, 6, 6
    short.maxstring = short.maxother = 60
    return short


_SHORT = _short_repr()


def to_number(value: Any, mapping: Mapping, key: str) -> float:
    """``value`` as a finite float within :data:`~inertia_study.model.limits.MAX_MAGNITUDE`, or an error at ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise mapping.fail(key, f"{key!r} must be a number, found {shown(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise mapping.fail(key, f"{key!r} is too large for a number: {shown(value, 30)}") from None
    if not math.isfinite(number):
        raise mapping.fail(key, f"{key!r} must be finite, found {value!r}")
    if abs(number) > MAX_MAGNITUDE:
        raise mapping.fail(key, f"{key!r} is {number:.3g}: beyond {MAX_MAGNITUDE:g}, more than any robot's "
                                "quantity in SI units")
    return number


# -- YAML 1.2 core schema ------------------------------------------------------------------

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")


class _Resolver12(yaml.resolver.Resolver):
    """The YAML 1.2 core schema's implicit types (plus the merge key ``<<``)."""

    yaml_implicit_resolvers: dict = {}  # not the YAML 1.1 ones PyYAML's Resolver has


_Resolver12.add_implicit_resolver(BOOL_TAG, _BOOL, list("tTfF"))
_Resolver12.add_implicit_resolver(INT_TAG, _INT, list("-+0123456789"))
_Resolver12.add_implicit_resolver(FLOAT_TAG, _FLOAT, list("-+0123456789."))
_Resolver12.add_implicit_resolver(NULL_TAG, _NULL, ["~", "n", "N", ""])
_Resolver12.add_implicit_resolver(MERGE_TAG, re.compile(r"^(?:<<)$"), ["<"])


class _Loader(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, yaml.composer.Composer,
              yaml.constructor.SafeConstructor, _Resolver12):
    """The safe loader with YAML 1.2 scalars, located mappings and bounded composition."""

    def __init__(self, text: str, path: Path) -> None:
        yaml.reader.Reader.__init__(self, text)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        _Resolver12.__init__(self)
        self.source_path = path
        self.depth = 0
        self.max_depth = MAX_YAML_DEPTH.value()
        self.max_nodes = MAX_YAML_NODES.value()
        self.total = 0  # nodes composed so far, aliases counted expanded
        self.shape: dict[int, tuple[int, int]] = {}  # id(node) -> (nodes once expanded, depth)

    def compose_node(self, parent, index):
        """Compose as PyYAML does, counting each node's expanded size and depth as it completes."""
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            node = super().compose_node(parent, index)
            if id(node) not in self.shape:
                raise ComposerError(None, None, "an alias refers to a node that contains it (a recursive structure)", mark)
            self._count(self.shape[id(node)][0], mark)
            return node
        mark = self.peek_event().start_mark
        self._count(1, mark)
        self.depth += 1
        if self.depth > self.max_depth:
            raise _Limit(MAX_YAML_DEPTH, self.depth, mark)
        node = super().compose_node(parent, index)
        self.depth -= 1
        if isinstance(node, ScalarNode):
            children: list = []
        elif isinstance(node, SequenceNode):
            children = node.value
        else:
            children = [n for pair in node.value for n in pair]
        size = 1 + sum(self.shape[id(child)][0] for child in children)
        depth = 1 + max((self.shape[id(child)][1] for child in children), default=0)
        if size > self.max_nodes:
            raise _Limit(MAX_YAML_NODES, size, mark)
        if depth > self.max_depth:
            raise _Limit(MAX_YAML_DEPTH, depth, mark)
        self.shape[id(node)] = (size, depth)
        return node

    def _count(self, nodes: int, mark) -> None:
        """Add ``nodes`` to the document's expanded size; refuse it past the limit."""
        self.total += nodes
        if self.total > self.max_nodes:
            raise _Limit(MAX_YAML_NODES, self.total, mark)

    def fetch_flow_collection_start(self, TokenClass):
        """Refuse ``[`` or ``{`` nested too deeply as soon as it is scanned (the scanner looks ahead)."""
        if self.flow_level >= self.max_depth:
            raise _Limit(MAX_YAML_DEPTH, self.flow_level + 1, self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def construct_object(self, node, deep=False):
        """Construct as PyYAML does; a value its constructor cannot take is an error at its mark."""
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except Exception as err:  # noqa: BLE001 - any constructor's complaint about a value
            raise ConstructorError(None, None, f"cannot read {node.tag.rsplit(':', 1)[-1]} value: {err}",
                                   node.start_mark) from None


class _Limit(yaml.YAMLError):
    """A limit of :mod:`inertia_study.model.limits` met while composing (carries the mark)."""

    def __init__(self, limit, found: int, mark) -> None:
        super().__init__(limit.what)
        self.limit, self.found, self.mark = limit, found, mark


def _construct_int(loader: _Loader, node: Any) -> int:
    text = loader.construct_scalar(node)
    if len(text) > MAX_INT_DIGITS:
        raise ConstructorError(None, None, f"an integer of {len(text)} digits is too large for a number", node.start_mark)
    if not _INT.match(text):  # an explicit !!int tag on another text
        raise ConstructorError(None, None, f"{text[:30]!r} is not an integer", node.start_mark)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text)


def _construct_float(loader: _Loader, node: Any) -> float:
    text = loader.construct_scalar(node)
    if not (_FLOAT.match(text) or _INT.match(text)):
        raise ConstructorError(None, None, f"{text[:30]!r} is not a number", node.start_mark)
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return -math.inf if text.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    if lowered.startswith(("0o", "0x")):
        return float(_construct_int(loader, node))
    return float(text)


def _construct_bool(loader: _Loader, node: Any) -> bool:
    return loader.construct_scalar(node).lower() == "true"


def _construct_mapping(loader: _Loader, node: Any) -> Mapping:
    """A :class:`Mapping` with key lines; duplicate keys refused, merge keys applied."""
    result = Mapping()
    result.path = loader.source_path
    result.line = node.start_mark.line + 1
    result.lines = {}
    merged: list[Mapping] = []
    for key_node, value_node in node.value:
        if key_node.tag == MERGE_TAG:
            merged += _merge_sources(loader, value_node)
            continue
        if not isinstance(key_node, ScalarNode):
            kind = "list" if isinstance(key_node, SequenceNode) else "mapping"
            raise ConstructorError(None, None, f"a mapping key must be a plain value, found a {kind}", key_node.start_mark)
        key = loader.construct_object(key_node, deep=True)
        line = key_node.start_mark.line + 1
        if key in result:
            raise ConstructorError(None, None, f"key {shown(key, 40)} is given twice, on lines "
                                   f"{result.lines[str(key)]} and {line}", key_node.start_mark)
        result[key] = loader.construct_object(value_node, deep=True)
        result.lines[str(key)] = line
    for source in merged:  # the mapping's own keys first, then the merged ones in order
        for key, value in source.items():
            if key not in result:
                result[key] = value
                result.lines[str(key)] = source.lines.get(str(key), source.line)
    return result


def _merge_sources(loader: _Loader, node) -> list[Mapping]:
    """The mappings a merge key ``<<`` names: one mapping or a list of them."""
    nodes = node.value if isinstance(node, SequenceNode) else [node]
    sources = []
    for item in nodes:
        if not isinstance(item, MappingNode):
            raise ConstructorError(None, None, "a merge key '<<' takes a mapping or a list of mappings", item.start_mark)
        sources.append(loader.construct_object(item, deep=True))
    return sources


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(INT_TAG, _construct_int)
_Loader.add_constructor(FLOAT_TAG, _construct_float)
_Loader.add_constructor(BOOL_TAG, _construct_bool)


def read_text(path: Path) -> str:
    """The file as text: UTF-8 (a byte-order mark is allowed), within the size limit.

    Raises:
        DescriptionError: the file cannot be read or is not UTF-8 (with the line and column
            of the first bad byte).
        LimitExceeded: the file is larger than :data:`~inertia_study.model.limits.MAX_YAML_BYTES`.

    """
    limit = MAX_YAML_BYTES.value()
    try:
        with path.open("rb") as handle:  # read no more than the limit, whatever the file is
            size = os.fstat(handle.fileno()).st_size
            data = handle.read(size + 1 if 0 < size <= limit else limit + 1)
    except OSError as err:
        raise DescriptionError(f"{path}: cannot read: {err.strerror or err}") from err
    if len(data) > limit:
        MAX_YAML_BYTES.check(max(len(data), _size(path)), f"{path}: a YAML file of ")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line, column = _line_column(data, err.start)
        raise DescriptionError(f"{path}:{line}: not UTF-8 text at column {column}: byte 0x{data[err.start]:02x} "
                               f"cannot start a character (save the file as UTF-8)") from None


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _line_column(data: bytes, offset: int) -> tuple[int, int]:
    """1-based line and column (in bytes) of ``offset`` in ``data``."""
    line = data.count(b"\n", 0, offset) + 1
    return line, offset - (data.rfind(b"\n", 0, offset) + 1) + 1


def load_yaml(path: Path) -> Mapping:
    """Read a YAML file whose top level is a mapping; errors name the file and line.

    Raises:
        DescriptionError: unreadable, not UTF-8, invalid YAML, a duplicate key, too large or
            too deep, or not a mapping at the top level.

    """
    path = Path(path)
    text = read_text(path)
    loader = None
    try:
        loader = _Loader(text, path)  # the reader checks every character here
        data = loader.get_single_data()
    except _Limit as err:
        message = f"{err.found} {err.limit.what}, more than the limit of {err.limit.value()} (set {err.limit.variable} to allow more)"
        raise DescriptionError(f"{_at(path, err.mark)}{message}") from None
    except yaml.reader.ReaderError as err:
        line, column = _text_line_column(text, err.position)
        raise DescriptionError(f"{path}:{line}: invalid YAML at column {column}: control character #x{err.character:04x} "
                               "is not allowed") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise DescriptionError(f"{_at(path, mark)}invalid YAML{_column(mark)}: {problem}") from None
    except RecursionError:  # not expected with the depth limit; kept as one line all the same
        raise DescriptionError(f"{path}: invalid YAML: nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(data, Mapping):
        raise DescriptionError(f"{path}: expected a YAML mapping at the top level")
    return data


def _at(path: Path, mark) -> str:
    """``path:line: `` of a PyYAML mark (``path: `` without one)."""
    return where(path, None if mark is None else mark.line + 1)


def _column(mark) -> str:
    return "" if mark is None else f" at column {mark.column + 1}"


def _text_line_column(text: str, position: int) -> tuple[int, int]:
    line = text.count("\n", 0, position) + 1
    return line, position - (text.rfind("\n", 0, position) + 1) + 1
