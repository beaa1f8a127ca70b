"""User-facing errors: each carries a one-line message naming what is wrong."""

import difflib


#: Longest message kept; the rest (e.g. a pasted value) is cut with '...'.
MAX_MESSAGE = 400


def one_line(message) -> str:
    """Return a message (text or exception) as one line; an empty exception gives its type."""
    text = ' '.join(str(message).split())
    if not text and isinstance(message, BaseException):
        return type(message).__name__
    return text


def rcl_one_line(message) -> str:
    """Return :func:`one_line` of an rcl error without its trailing ``', at /file.c:line'``."""
    return one_line(message).split(', at /')[0]


def shown(text: str) -> str:
    """User text as an error message may show it: on one line (repr() unless printable)."""
    return text if text.isprintable() else repr(text)


class HydroRigError(Exception):
    """
    Base of the errors the CLI and node report as one line, without a traceback.

    The message is made one line here, whatever text it quotes (a YAML key with a newline, a
    long value): runs of whitespace become one space, and it is cut at MAX_MESSAGE characters.
    """

    def __init__(self, message='', *args):
        """Store ``message`` as one line of at most MAX_MESSAGE characters."""
        text = one_line(message)
        if len(text) > MAX_MESSAGE:
            text = text[:MAX_MESSAGE - 3] + '...'
        super().__init__(text, *args)


#: Most names an unknown-name error suggests.
MAX_SUGGESTIONS = 3


def unknown_name(name, known, what: str = 'parameter') -> str:
    """
    Return ``'<name>: unknown <what>; did you mean a, b or c?'`` for a misspelt name.

    At most MAX_SUGGESTIONS close names (difflib's ratio >= 0.6), best first; none close:
    the message says so rather than listing every known name.
    """
    text = str(name)
    close = difflib.get_close_matches(text, [str(k) for k in known], n=MAX_SUGGESTIONS)
    if not close:
        return f'{text}: unknown {what} (no known name is close to it)'
    listed = close[0] if len(close) == 1 else f'{", ".join(close[:-1])} or {close[-1]}'
    return f'{text}: unknown {what}; did you mean {listed}?'


def refuse_unknown(data, known, where: str, error: type[Exception]) -> None:
    """Raise ``error('<where>: unknown field(s) a, b')`` for the keys of ``data`` not ``known``."""
    unknown = set(data) - set(known)
    if unknown:
        raise error(f'{where}: unknown field(s) {", ".join(sorted(map(str, unknown)))}')


class ParameterError(HydroRigError, ValueError):
    """A parameter is unknown, malformed or not physical."""


class ScenarioError(HydroRigError, ValueError):
    """A scenario file is missing, malformed or not physical."""


class ModelDivergedError(HydroRigError, FloatingPointError):
    """The integrated state became non-finite; the state before the failing step is kept."""


class BagError(HydroRigError):
    """A bag could not be written, read or recovered."""
