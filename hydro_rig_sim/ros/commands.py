"""
Command inputs of the node: subscriptions, refusal counters, rate-limited warnings.

One ``CommandInput`` per input (``prv``, ``bdcv``).  A message is applied to the
emulator under the node's lock; what the emulator refuses (non-finite) or clamps is
counted (total and per diagnostics window) and logged at most once a second per input,
so a flood of NaNs stays readable.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, Dict, Optional, Tuple

from hydro_rig_sim.constants import INPUTS

from .topics import COMMAND_TOPICS

LOG_PERIOD_NS = 1_000_000_000


class CommandInput:
    """Apply one input's commands to the emulator; count and report refusals."""

    def __init__(self, name: str, apply: Callable[[float], Optional[str]],
                 lock: threading.RLock, warn: Callable[[str], None]):
        """Wrap ``apply(value) -> reason or None`` (an emulator command method)."""
        self.name = name
        self.topic = COMMAND_TOPICS[name]
        self._apply = apply
        self._lock = lock
        self._warn = warn
        self.counts = {'refused': 0, 'clamped': 0}
        self.window = {'refused': 0, 'clamped': 0}
        self._last_log_ns: Optional[int] = None
        self._suppressed = 0

    def __call__(self, msg) -> None:
        """Handle one std_msgs/Float64 command."""
        with self._lock:
            reason = self._apply(msg.data)
        if reason:
            kind = 'refused' if 'rejected' in reason else 'clamped'
            self.counts[kind] += 1
            self.window[kind] += 1
            self._report(f'{self.topic}: {reason}')

    def _report(self, text: str) -> None:
        now = time.monotonic_ns()
        if self._last_log_ns is None or now - self._last_log_ns >= LOG_PERIOD_NS:
            more = f' ({self._suppressed} more since the last report)' if self._suppressed else ''
            self._warn(text + more)
            self._last_log_ns, self._suppressed = now, 0
        else:
            self._suppressed += 1

    def take_window(self) -> Tuple[int, int]:
        """Return (refused, clamped) since the last call and start a new window."""
        refused, clamped = self.window['refused'], self.window['clamped']
        self.window['refused'] -= refused
        self.window['clamped'] -= clamped
        return refused, clamped


def command_inputs(emu, lock, warn) -> Dict[str, CommandInput]:
    """Return a CommandInput per input of the emulator ``emu``."""
    apply = {'prv': emu.command_prv, 'bdcv': emu.command_bdcv}
    return {name: CommandInput(name, apply[name], lock, warn) for name in INPUTS}
