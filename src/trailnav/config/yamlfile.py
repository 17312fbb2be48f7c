"""The one YAML reader of trailnav: plain data from a file, refusing what a config never needs.

Every YAML file trailnav reads (navigation, simulator, experiment, training and ROS node
configs, label mappings, YOLO ``data.yaml``) goes through :func:`read_yaml`. It is
``yaml.safe_load`` with four differences, each error naming the file and the line:

- aliases (``*name``) and merge keys (``<<``) are refused: an alias bomb of a kilobyte would
  otherwise expand to gigabytes, and a config is short enough to write out;
- a key given twice in one mapping is refused (``yaml.safe_load`` keeps the last silently);
- nesting deeper than :data:`MAX_DEPTH` levels is refused;
- floats follow YAML 1.2: ``1e6``, ``1.5e-3`` and ``-2E+3`` are numbers (YAML 1.1 reads
  ``1e6`` as a string and needs a dot and a signed exponent).

A duplicate key, for example, is reported as
``nav.yaml: line 7: duplicate key 'speed_m_s' (first given on line 3)``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node

from trailnav.config.checks import brief
from trailnav.errors import ConfigError

__all__ = ["MAX_DEPTH", "read_yaml"]

MAX_DEPTH = 64  # nesting levels of lists and mappings; trailnav's configs use fewer than 5


class _Refused(Exception):
    """Something the reader refuses, at a mark of the file."""

    def __init__(self, mark: yaml.Mark | None, reason: str) -> None:
        super().__init__(reason)
        self.line = mark.line + 1 if mark is not None else 0
        self.reason = reason


# YAML 1.2 floats that YAML 1.1 leaves as strings: an exponent without a dot or without a sign.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class _SafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without aliases, merge keys and duplicate keys, with 1.2 floats."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        """Refuse an alias, and nesting deeper than MAX_DEPTH, before building the node."""
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(
                event.start_mark,
                f"alias *{event.anchor}: YAML aliases are not accepted in trailnav files; "
                "write the value out where it is used",
            )
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(
                    self.peek_event().start_mark,
                    f"nested more than {MAX_DEPTH} levels deep",
                )
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if node is None:  # PyYAML always builds a node; some of its stubs allow None
            raise _Refused(self.peek_event().start_mark, "an empty node")
        return node

    def flatten_mapping(self, node: MappingNode) -> None:
        """Refuse merge keys (``<<``) instead of merging."""
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise _Refused(
                    key_node.start_mark,
                    "merge key '<<': YAML merge keys are not accepted in trailnav files; "
                    "write the keys out",
                )

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        """A mapping, refusing a key given twice."""
        self.flatten_mapping(node)
        first_line: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                seen = key in first_line
            except TypeError:  # unhashable: the base class raises its own error
                continue
            if seen:
                raise _Refused(
                    key_node.start_mark,
                    f"duplicate key {brief(key)} (first given on line {first_line[key]})",
                )
            first_line[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


_SafeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def read_yaml(path: str | Path) -> Any:
    """The plain data (dicts, lists, scalars) of YAML file ``path``; None when it is empty.

    Raises:
        ConfigError: naming the file (and the line, where there is one) when the file cannot
            be read, is not valid YAML, or uses an alias, a merge key, a duplicate key or
            nesting deeper than :data:`MAX_DEPTH`.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"cannot read the file ({err.strerror or err})", file=str(path)) from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"not a text file ({err.reason})", file=str(path)) from err
    loader = _SafeLoader(text)
    try:
        return loader.get_single_data()
    except _Refused as err:
        where = f"line {err.line}: " if err.line else ""
        raise ConfigError(where + err.reason, file=str(path)) from None
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = " ".join(p for p in (err.context, err.problem) if p)
        raise ConfigError(f"{where}not valid YAML: {problem}", file=str(path)) from err
    except yaml.YAMLError as err:
        raise ConfigError(f"not valid YAML: {brief(str(err))}", file=str(path)) from err
    finally:
        loader.dispose()
