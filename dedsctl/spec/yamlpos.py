"""YAML loading that remembers where every value came from.

PyYAML's constructors drop positions and silently keep the last of duplicate keys.
We compose the node graph ourselves, so that every value of the resulting plain
Python structure has a known ``line:col`` (looked up by its path of keys and
indices), duplicate keys are an error, and a value that YAML read as a *tag* because
it begins with ``!`` gets a message telling the user to quote it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dedsctl.errors import Position, UserError

PathKey = tuple[str | int, ...]

_STANDARD_TAG = "tag:yaml.org,2002:"
_LEADING_BANG = re.compile(r"(?:^|[:\-\[,{]\s+|^\s*)(![^!\s]\S*)")


@dataclass
class Located:
    """A loaded document and the position of each of its values (by path)."""

    data: Any
    file: str
    positions: dict[PathKey, tuple[int, int]] = field(default_factory=dict)
    quoted: set[PathKey] = field(default_factory=set)  # scalars written in quotes (their column is the quote's)
    current: PathKey = ()
    constructor: Any = field(default=None, repr=False)

    def position(self, path: PathKey) -> Position:
        """The position of ``path``, or of its nearest ancestor that has one."""
        p = tuple(path)
        while p and p not in self.positions:
            p = p[:-1]
        line, col = self.positions.get(p, (None, None))  # type: ignore[assignment]
        return Position(self.file, line, col)


def _tag_hint(value: str, mark: yaml.Mark | None, file: str) -> UserError:
    pos = Position(file, mark.line + 1, mark.column + 1) if mark else Position(file)
    return UserError(
        f"YAML reads the leading '!' of {value!r} as a tag; quote the expression",
        pos,
    )


def _bang_in_line(text: str, line: int) -> tuple[int, str] | None:
    lines = text.splitlines()
    if not (0 <= line < len(lines)):
        return None
    src = lines[line].split("#", 1)[0]
    m = _LEADING_BANG.search(src)
    if m and not m.group(1).startswith("!!"):
        return m.start(1), m.group(1)
    return None


def load_yaml(path: str | Path) -> Located:
    """Load one YAML document from ``path`` with positions; raise UserError on any problem."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError("no such file", Position(file)) from None
    except IsADirectoryError:
        raise UserError("is a directory, not a spec file", Position(file)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"cannot read file: {err}", Position(file)) from None
    return loads_yaml(text, file)


def loads_yaml(text: str, file: str = "<string>") -> Located:
    """Like :func:`load_yaml` for text already in memory."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        if mark is not None:
            hit = _bang_in_line(text, mark.line)
            if hit is not None:
                col, value = hit
                raise UserError(
                    f"YAML reads the leading '!' of {value!r} as a tag; quote the expression",
                    Position(file, mark.line + 1, col + 1),
                ) from None
        pos = Position(file, mark.line + 1, mark.column + 1) if mark else Position(file)
        problem = err.problem or err.context or "malformed YAML"
        raise UserError(f"malformed YAML: {problem}", pos) from None
    except yaml.YAMLError as err:
        raise UserError(f"malformed YAML: {err}", Position(file)) from None
    located = Located(data=None, file=file)
    if node is None:
        raise UserError("empty document; expected a mapping with 'name', 'resources', 'laws', …", Position(file, 1, 1))
    located.data = _convert(node, (), located, text)
    return located


def _convert(node: yaml.Node, path: PathKey, located: Located, text: str) -> Any:
    if located.constructor is None:
        located.constructor = yaml.SafeLoader("")
    located.current = path
    mark = node.start_mark
    located.positions[path] = (mark.line + 1, mark.column + 1)
    tag = node.tag or ""
    if tag.startswith("!"):
        raise _tag_hint(tag, mark, located.file)
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                m = key_node.start_mark
                raise UserError("mapping keys must be plain names", Position(located.file, m.line + 1, m.column + 1))
            key = _scalar(key_node, located)
            key = str(key)
            if key in out:
                m = key_node.start_mark
                first = located.positions[(*path, key)]
                raise UserError(
                    f"duplicate key {key!r} (first given at line {first[0]})",
                    Position(located.file, m.line + 1, m.column + 1),
                )
            located.positions[(*path, key)] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            out[key] = _convert(value_node, (*path, key), located, text)
            # keep the key's own position for "unknown key" messages
            located.positions[(*path, key)] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            located.positions[(*path, key, "__value__")] = (
                value_node.start_mark.line + 1,
                value_node.start_mark.column + 1,
            )
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(child, (*path, i), located, text) for i, child in enumerate(node.value)]
    return _scalar(node, located)


def _scalar(node: yaml.Node, located: Located) -> Any:
    tag = node.tag or ""
    if tag.startswith("!"):
        raise _tag_hint(tag, node.start_mark, located.file)
    if tag.startswith(_STANDARD_TAG) or not tag:
        if isinstance(node, yaml.ScalarNode) and node.style in ("'", '"'):
            located.quoted.add(located.current)
        try:
            return located.constructor.construct_object(node, deep=True)
        except yaml.YAMLError as err:
            m = node.start_mark
            raise UserError(f"bad value: {err}", Position(located.file, m.line + 1, m.column + 1)) from None
    m = node.start_mark
    raise UserError(f"unsupported YAML tag {tag!r}", Position(located.file, m.line + 1, m.column + 1))
