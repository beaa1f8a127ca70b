"""
The Fast DDS profile of the rig's processes: writer heartbeats and participant announcements.

``hydro_rig_node`` publishes every sample topic reliable with a 1000-sample history, so a
reliable reader stalled for up to about a second still gets every sample.  The writer can
only resend what a reader asks for, and a reader asks (ACKNACK) when it sees a HEARTBEAT;
Fast DDS' periodic heartbeat is 3 s by default, longer than the history lasts at 1 kHz.
Measured with ``test/test_record_stalls.py`` (three 150 ms SIGSTOPs of the recorder and three
of the node in a 6 s recording): with the 3 s default 3 of 10 runs lost 1-22 samples on one
topic; with 50 ms heartbeats none of 45.

A participant that starts beside one already running finds it by the old one's periodic
announcement, every 3 s by default (``benchmarks/bench_discovery.py`` prints how long that
takes).  The profile's participants announce every 100 ms, so a lockstep rig started after
``hydro_rig record`` sees the recorder's subscriptions inside its discovery settle window
(``hydro_rig_sim/ros/lockstep.py``) and sample 0 reaches the recorder.

``use_node_profile`` points Fast DDS at ``fastdds_profile.xml`` (a default participant profile
and a default DataWriter profile, timing only) through ``FASTRTPS_DEFAULT_PROFILES_FILE``,
before the first participant: the node calls it, the recorder uses :func:`node_profile`.
A profile file of the user's own is left alone, as is any other RMW implementation.
"""

from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
from typing import Iterator, MutableMapping, Optional
import xml.etree.ElementTree as ET

#: The environment variable Fast DDS 2.x reads its XML profiles from.
PROFILES_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: The profile shipped with the package (package data).
PROFILE_PATH = Path(__file__).with_name('fastdds_profile.xml')
#: RMW implementations built on Fast DDS ('' = the default, rmw_fastrtps_cpp).
FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
_NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def _default_period_s(path: Path, kind: str, period: str) -> float:
    """Return the period [s] at ``period`` (a path below the element) of the default ``kind``."""
    element = next(e for e in ET.parse(path).getroot().findall(f'{_NS}{kind}')
                   if e.get('is_default_profile') == 'true')
    found = element.find('/'.join(f'{_NS}{part}' for part in period.split('/')))
    return int(found.find(f'{_NS}sec').text) + int(found.find(f'{_NS}nanosec').text) * 1e-9


def heartbeat_period_s(path: Path = PROFILE_PATH) -> float:
    """Return the heartbeat period [s] of the default DataWriter profile in ``path``."""
    return _default_period_s(path, 'data_writer', 'times/heartbeatPeriod')


def announcement_period_s(path: Path = PROFILE_PATH) -> float:
    """Return the participant announcement period [s] of the default participant profile."""
    return _default_period_s(path, 'participant',
                             'rtps/builtin/discovery_config/leaseAnnouncement')


def use_node_profile(environ: Optional[MutableMapping[str, str]] = None) -> str:
    """Select the package's Fast DDS profile in ``environ`` (os.environ); say what was chosen."""
    env = os.environ if environ is None else environ
    rmw = env.get('RMW_IMPLEMENTATION', '').strip()
    if rmw not in FASTDDS_RMWS:
        return f'{rmw}: no Fast DDS profile'
    own = env.get(PROFILES_ENV, '')
    if own:
        return f'Fast DDS profiles from {PROFILES_ENV}={own} (yours)'
    if not PROFILE_PATH.is_file():      # an install without the package data
        return f'Fast DDS default writer heartbeat (no {PROFILE_PATH.name} in the package)'
    env[PROFILES_ENV] = str(PROFILE_PATH)
    return (f'Fast DDS writer heartbeat {heartbeat_period_s() * 1e3:g} ms, participant '
            f'announcements every {announcement_period_s() * 1e3:g} ms ({PROFILE_PATH})')


@contextmanager
def node_profile(environ: Optional[MutableMapping[str, str]] = None) -> Iterator[str]:
    """
    Select the profile (:func:`use_node_profile`) while the block runs; restore it after.

    For a participant created inside a process that goes on (``hydro_rig record`` run from a
    test): Fast DDS reads the variable when the process creates its first participant
    (rmw_fastrtps creates it with the first node), and the process's later children must not
    inherit it as if it were the user's own.
    """
    env = os.environ if environ is None else environ
    before = env.get(PROFILES_ENV)
    try:
        yield use_node_profile(env)
    finally:
        if before is None:
            env.pop(PROFILES_ENV, None)
        else:
            env[PROFILES_ENV] = before
