"""
Command inputs of the node: raw subscriptions, latest valid value per tick, refusal counts.

One ``CommandInput`` per input (``prv``, ``bdcv``).  The subscription takes the CDR
bytes (``raw=True``: no message object is built); the callback decodes the one double
with ``struct`` and applies the command rule (``constants.check_command``): a non-finite
value is refused (the last valid command stays), an out-of-range one clamped; it is kept as
*pending*.  The tick thread applies only the latest pending value, once per tick
(``apply``), so a flood of commands costs the tick thread nothing but one assignment per
tick.  A command thus takes effect at the next tick after it arrived.

What is refused or clamped is counted (total and per diagnostics window) and logged at
most once a second per input, so a flood of NaNs stays readable.
"""

from __future__ import annotations

import struct
from typing import Callable, Dict, Optional, Tuple

from hydro_rig_sim.constants import check_command, INPUTS

from hydro_rig_sim.interface.topics import COMMAND_TOPICS

from .rate_limit import RateLimitedLog

_LE = struct.Struct('<d')
_BE = struct.Struct('>d')


def decode_float64(data: bytes) -> float:
    """Return the value of a serialized std_msgs/Float64 (CDR, either byte order)."""
    if len(data) < 12:
        raise ValueError(f'std_msgs/Float64 needs 12 bytes, got {len(data)}')
    return (_LE if data[1] & 1 else _BE).unpack_from(data, 4)[0]


class CommandInput:
    """Receive one input's commands; hand the latest valid one to the tick thread."""

    def __init__(self, name: str, apply: Callable[[float], Optional[str]],
                 p_prv_max: Callable[[], float], warn: Callable[[str], None]):
        """Wrap ``apply(value)`` (an emulator command method, called by the tick thread)."""
        self.name = name
        self.topic = COMMAND_TOPICS[name]
        self._apply = apply
        self._p_prv_max = p_prv_max
        self.pending: Optional[float] = None
        self.received = 0
        self.counts = {'refused': 0, 'clamped': 0}
        self.window = {'refused': 0, 'clamped': 0}
        self._log = RateLimitedLog(warn)

    def __call__(self, data: bytes) -> None:
        """Handle one serialized std_msgs/Float64 (executor thread)."""
        self.received += 1
        try:
            value = decode_float64(bytes(data))
        except (ValueError, struct.error) as exc:
            self._count('refused', f'{self.topic}: malformed message ({exc}): rejected')
            return
        value, reason = check_command(self.name, value, self._p_prv_max())
        if reason:
            self._count('refused' if value is None else 'clamped', f'{self.topic}: {reason}')
        if value is not None:
            self.pending = value      # one reference assignment: atomic for the tick thread

    def apply(self) -> None:
        """Apply the latest pending command (tick thread, under the node's lock)."""
        value, self.pending = self.pending, None
        if value is not None:
            self._apply(value)

    def refuse(self, reason: str) -> None:
        """Count a message that could not be read as a command (e.g. bad JSON from a client)."""
        self.received += 1
        self._count('refused', f'{self.topic}: {reason}: rejected')

    def _count(self, kind: str, text: str) -> None:
        self.counts[kind] += 1
        self.window[kind] += 1
        self._log(text)

    def take_window(self) -> Tuple[int, int]:
        """Return (refused, clamped) since the last call and start a new window."""
        refused, clamped = self.window['refused'], self.window['clamped']
        self.window['refused'] -= refused
        self.window['clamped'] -= clamped
        return refused, clamped


def command_inputs(emu, p_prv_max, warn) -> Dict[str, CommandInput]:
    """Return a CommandInput per input of the emulator ``emu``."""
    apply = {'prv': emu.command_prv, 'bdcv': emu.command_bdcv}
    return {name: CommandInput(name, apply[name], p_prv_max, warn) for name in INPUTS}
