"""
Reading YAML input with one-line errors that name the file and the line.

Input files (scenarios, parameter files) are small, flat documents: nesting deeper than
:data:`MAX_DEPTH` levels is refused with a one-line error (it would otherwise end in Python's
recursion limit inside the YAML parser or in the code that walks the data), and so is an integer
beyond the 64-bit range (float() of it overflows).

Aliases (``*name``) are refused while the document is composed, before anything walks it:
an alias tree a few hundred bytes long ("billion laughs") stands for a document of billions
of nodes, which a walk, a copy or an error message quoting a value would expand. No input
file of the package needs an alias; write the values out. This module is the package's only
YAML reader (scenarios, parameter files, dataset indexes, bag metadata).
"""
from __future__ import annotations

import yaml

#: Deepest nesting of mappings/lists accepted in an input file (a scenario needs 4).
MAX_DEPTH = 32


class AliasRefused(yaml.YAMLError):
    """A YAML alias (``*name``) in an input document; ``line`` is 1-based."""

    def __init__(self, name: str, line: int):
        super().__init__(f'alias *{name}')
        self.name, self.line = name, line


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader that stops at the first alias event, before it is resolved."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise AliasRefused(str(event.anchor), event.start_mark.line + 1)
        return super().compose_node(parent, index)


def load_text(text: str):
    """Return the document in ``text`` (yaml.safe_load without aliases); raise yaml.YAMLError."""
    return yaml.load(text, Loader=_NoAliasLoader)   # noqa: S506 - a SafeLoader subclass


def parse_yaml(text: str, where: str, error: type[Exception]):
    """Return the document; bad syntax, an alias, deep nesting raise ``error('<where>: ...')``."""
    try:
        data = load_text(text)
    except AliasRefused as exc:
        raise error(f'{where}: YAML alias *{exc.name} at line {exc.line} refused (aliases are '
                    'not accepted in input files; write the values out)') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark else ''
        raise error(f'{where}: malformed YAML{line}') from None
    except RecursionError:
        raise error(f'{where}: nested more than {MAX_DEPTH} levels deep') from None
    except (ValueError, TypeError, OverflowError) as exc:   # e.g. an out-of-range date
        raise error(f'{where}: unreadable YAML value ({type(exc).__name__})') from None
    depth, huge = _depth_and_huge_integer(data)
    if depth > MAX_DEPTH:
        raise error(f'{where}: nested more than {MAX_DEPTH} levels deep')
    if huge:
        raise error(f'{where}: an integer beyond +-2^63 (no input quantity is that large)')
    return data


def _depth_and_huge_integer(data) -> tuple[int, bool]:
    """
    Return how deep mappings and lists nest in ``data`` (0 for a scalar), without recursion.

    And whether an int outside the 64-bit range appears (float() of it would overflow). The
    walk stops once the depth exceeds MAX_DEPTH. A document without aliases is a tree, so
    each node is visited once.
    """
    deepest, huge, stack = 0, False, [(data, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            deepest = max(deepest, depth + 1)
            if deepest > MAX_DEPTH:
                break
            children = list(node.keys()) + list(node.values()) if isinstance(node, dict) else node
            stack.extend((child, depth + 1) for child in children)
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) >= 2 ** 63:
            huge = True
    return deepest, huge


def read_yaml(path, where: str, error: type[Exception]):
    """Return parse_yaml of a file; an unreadable file raises ``error('<where>: cannot read')``."""
    try:
        with open(path) as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, 'strerror', None) or 'not UTF-8 text'
        raise error(f'{where}: cannot read ({reason})') from None
    return parse_yaml(text, where, error)
