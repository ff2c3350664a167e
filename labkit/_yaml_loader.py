"""The bounded YAML loader of parameter files: YAML 1.2 scalars, no duplicate keys, no aliases.

PyYAML's ``SafeLoader`` follows YAML 1.1: ``4e4`` is a string, ``010`` is octal eight, ``1:30``
is ninety and ``no`` is False, and a key written twice silently keeps its last value.
:func:`read_yaml` reads with YAML 1.2 core-schema scalars instead, refuses a duplicate key,
anchors, aliases and the merge key ``<<``, limits nesting to :data:`MAX_NESTING` levels and
keeps a number longer than :data:`MAX_NUMBER_CHARS` characters unconverted (as
:class:`LongNumber`), so loading any file is quick.  Private to :mod:`labkit.params`.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["read_yaml", "LongNumber", "MAX_NESTING", "MAX_NUMBER_CHARS"]

MAX_NESTING = 8          # a parameter file is two levels deep
MAX_NUMBER_CHARS = 64    # digits, sign, point and exponent of one number


def read_yaml(text: str, where: str, error: type[Exception]) -> tuple[Any, dict[str, int]]:
    """``(data, lines)``: the document in ``text`` and the line of each top-level key.

    Every problem (not YAML, a key given twice, an alias, too deep) raises ``error`` with
    ``where`` and the line.
    """
    try:
        # the reader refuses characters YAML does not allow (NUL, most control characters)
        # as soon as it is made
        loader = _StrictLoader(text)
    except yaml.YAMLError as exc:
        raise error(f"{where}: not valid YAML ({exc}); a parameter file is plain text") from None
    try:
        node = loader.get_single_node()
        lines = {}
        if isinstance(node, yaml.MappingNode):
            for key_node, _ in node.value:
                lines[str(key_node.value)] = key_node.start_mark.line + 1
        data = loader.construct_document(node) if node is not None else None
    except _DuplicateKey as exc:
        raise error(f"{where}, line {exc.line}: key {exc.key!r} is given twice") from None
    except _Refused as exc:
        line = f", line {exc.line}" if exc.line else ""
        raise error(f"{where}{line}: {exc}") from None
    except RecursionError:
        raise error(f"{where}: nested too deeply to be a parameter file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f", line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise error(f"{where}{line}: not valid YAML ({problem})") from None
    finally:
        loader.dispose()
    return data, lines


class _Refused(Exception):
    """Something the bounded loader does not accept (message and YAML position)."""

    def __init__(self, message: str, mark: Any) -> None:
        super().__init__(message)
        self.line = mark.line + 1 if mark is not None else None


class _DuplicateKey(Exception):
    def __init__(self, key: object, line: int) -> None:
        super().__init__(key, line)
        self.key, self.line = key, line


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 core-schema scalars and duplicate-key detection.

    Bounded: anchors and aliases (``&a``, ``*a``, the stuff of "billion laughs" files) and the
    merge key ``<<`` are refused, nesting is limited to :data:`MAX_NESTING` levels and numbers
    to :data:`MAX_NUMBER_CHARS` characters, so loading any file is quick.
    """

    _depth = 0

    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _Refused("anchors and aliases (&name, *name, as used by the merge key <<) are "
                           "not allowed in a parameter file; write each entry out in full",
                           event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                raise _Refused(f"nested more than {MAX_NESTING} levels deep; a parameter file "
                               "has two (name: value, unit, description)", event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):  # noqa: ANN001 - PyYAML's signature
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise _Refused("the YAML merge key '<<' is not supported in a parameter file; "
                               "write each parameter's value, unit and description in full",
                               key_node.start_mark)
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, (str, int, float)):
                raise yaml.constructor.ConstructorError(
                    None, None, "a key must be a plain name, not a list or mapping", key_node.start_mark)
            if key in seen:
                raise _DuplicateKey(key, key_node.start_mark.line + 1)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=True)


# Replace YAML 1.1 implicit resolvers (sexagesimal, octal, yes/no, ...) by YAML 1.2 core ones.
_StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in {
        "tag:yaml.org,2002:bool", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"}]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()
}
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:int", re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789")
)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
               r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."),
)


class LongNumber:
    """A number written with more than MAX_NUMBER_CHARS characters (never converted: bounded)."""

    def __init__(self, text: str) -> None:
        self.chars = len(text)

    def __repr__(self) -> str:
        return f"<a number of {self.chars} characters>"


def _construct_int(loader: yaml.SafeLoader, node: yaml.Node) -> int | LongNumber:
    text = loader.construct_scalar(node)
    return LongNumber(text) if len(text) > MAX_NUMBER_CHARS else int(text)  # '010' is ten


def _construct_float(loader: yaml.SafeLoader, node: yaml.Node) -> float | LongNumber:
    text = loader.construct_scalar(node)
    if len(text) > MAX_NUMBER_CHARS:
        return LongNumber(text)
    return float(text.lower().replace(".inf", "inf").replace(".nan", "nan"))


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)
