"""Reading YAML input with one-line errors that name the file and the line."""
from __future__ import annotations

import yaml


def parse_yaml(text: str, where: str, error: type[Exception]):
    """yaml.safe_load(text); a syntax error becomes error("<where>: malformed YAML at line N")."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark else ""
        raise error(f"{where}: malformed YAML{line}") from None


def read_yaml(path, where: str, error: type[Exception]):
    """parse_yaml of a file; an unreadable file becomes error("<where>: cannot read (...)")."""
    try:
        with open(path) as handle:
            text = handle.read()
    except OSError as exc:
        raise error(f"{where}: cannot read ({exc.strerror})") from None
    return parse_yaml(text, where, error)
