"""Reading a YAML file (machine, experiment, NC parameters) that a person wrote: strict and bounded.

Beside YAML's own syntax, :func:`load_yaml` refuses, each with a one-line ``ConfigError`` naming
``file:line``:

- text that is not UTF-8 (the byte and its line are named);
- a key written twice in one mapping (YAML parsers keep the last one silently);
- a file above :data:`MAX_YAML_BYTES`, nesting deeper than :data:`MAX_YAML_DEPTH`, or more
  than :data:`MAX_YAML_NODES` values once every alias is expanded (a "billion laughs" file of
  1 kB expands to 10^9 values), or an alias used inside its own anchor.

The ceilings are documented in ``docs/limits.md``; no machine or experiment file comes near them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.reader import ReaderError

from kincal.errors import ConfigError, shown
from kincal.files.paths import is_dir, is_file

MAX_YAML_BYTES = 4 * 2**20
"""The largest YAML file read (4 MiB); the bundled files are below 13 kB."""
MAX_YAML_NODES = 200_000
"""The most values (scalars, lists, mappings) a YAML document may hold with its aliases expanded."""
MAX_YAML_DEPTH = 64
"""The deepest nesting of lists and mappings."""


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys and nesting deeper than :data:`MAX_YAML_DEPTH`."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Node | None, index: object) -> Node:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise ComposerError(None, None, f"nested more than {MAX_YAML_DEPTH} levels deep", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        # the node's own keys, before a merge key (<<) adds those it may override
        seen: dict[object, int] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node)
            if key in seen:
                raise ConstructorError(
                    None, None, f"duplicate key {shown(key)} (first written on line {seen[key] + 1}); write each key once", key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def expanded_size(node: Node, where: str) -> int:
    """The number of values of a composed document with every alias expanded, without expanding it.

    ``size(node) = 1 + sum(size(child))``, each distinct node counted once and reused
    (an alias is the same node object as its anchor), so the cost is linear in the file.

    Raises:
        ConfigError: an alias used inside its own anchor (a recursive document).
    """
    sizes: dict[int, int] = {}
    pending: set[int] = set()
    stack: list[tuple[Node, bool]] = [(node, False)]
    while stack:
        current, children_done = stack.pop()
        key = id(current)
        if children_done:
            pending.discard(key)
            sizes[key] = 1 + sum(sizes[id(child)] for child in _children(current))
            continue
        if key in sizes:
            continue
        if key in pending:
            raise ConfigError("an alias is used inside its own anchor (a recursive document)", f"{where}:{current.start_mark.line + 1}")
        pending.add(key)
        stack.append((current, True))
        for child in _children(current):
            if id(child) in pending:
                raise ConfigError("an alias is used inside its own anchor (a recursive document)", f"{where}:{child.start_mark.line + 1}")
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(node)]


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file strictly (the module docstring); the document, or None for an empty file.

    Raises:
        ConfigError: the file is missing or unreadable, not UTF-8, not YAML, has a duplicate key,
            or is past a ceiling; the message names ``file:line``.
    """
    path = Path(path)
    where = str(path)
    if not is_file(path):
        raise ConfigError("not a file" if is_dir(path) else "file not found", where)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(f"the file has {size:,} bytes; a YAML file kincal reads has at most {MAX_YAML_BYTES:,} (docs/limits.md)", where)
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the file: {exc.strerror or exc}", where) from exc
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start}; save the file as UTF-8", f"{where}:{line}") from exc
    return parse_yaml(text, where)


def parse_yaml(text: str, where: str) -> Any:
    """Parse YAML text strictly, as :func:`load_yaml` a file; ``where`` names it in messages (``where:line``).

    Raises:
        ConfigError: not YAML, a duplicate key, or past a ceiling.
    """
    if len(text.encode("utf-8")) > MAX_YAML_BYTES:
        raise ConfigError(f"the text has more than {MAX_YAML_BYTES:,} bytes; a YAML document kincal reads has at most that (docs/limits.md)", where)
    loader = None
    try:
        loader = _StrictLoader(text)
        node = loader.get_single_node()
        if node is None:
            return None
        count = expanded_size(node, where)
        if count > MAX_YAML_NODES:
            raise ConfigError(
                f"the document holds {count:,} values once its aliases are expanded; at most {MAX_YAML_NODES:,} are read (docs/limits.md)", where
            )
        return loader.construct_document(node)
    except ReaderError as exc:  # a character YAML does not allow
        raise ConfigError(f"invalid YAML: {str(exc).splitlines()[0]}", f"{where}:{text.count(chr(10), 0, exc.position) + 1}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"invalid YAML: {problem}", f"{where}{line}") from exc
    except ValueError as exc:  # a number Python will not convert (an integer of more than 4300 digits)
        raise ConfigError(f"invalid YAML value: {exc}", where) from exc
    finally:
        if loader is not None:
            loader.dispose()
