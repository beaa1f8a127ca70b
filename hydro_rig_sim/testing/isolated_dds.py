"""
Keep ROS 2 / Fast DDS traffic of one run on loopback and in a domain of its own.

Every process that starts rclpy must have, *before* ``rclpy.init()``:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (discovery and traffic stay on this host), and
* a ``ROS_DOMAIN_ID`` that no concurrent run on the same machine uses.

Domain ids are handed out with an exclusive, non-blocking ``flock`` on
``/tmp/hydro_rig_sim-ros-domain-<id>.lock``: the id is reserved for as long as the
file descriptor stays open (in this process, or in any process that inherited it).

Command line (used by the Makefile)::

    python -m hydro_rig_sim.testing.isolated_dds -- CMD ARGS...
    python hydro_rig_sim/testing/isolated_dds.py -- CMD ARGS...   # the same, no package import

allocates an id (unless ``ROS_DOMAIN_ID`` is already set, which is then kept), sets both
variables, prints ``DDS: loopback only, ROS_DOMAIN_ID=<id>`` to stderr and ``exec``s CMD
with the lock descriptor inherited, so the reservation lives exactly as long as CMD.

This module must not import rclpy (nor anything heavy): it runs before rclpy is loaded.
"""

from __future__ import annotations

import fcntl
import os
import sys
import tempfile

DISCOVERY_RANGE_VAR = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
DOMAIN_ID_VAR = 'ROS_DOMAIN_ID'
DISCOVERY_RANGE = 'LOCALHOST'

#: Inclusive range of domain ids handed out. 0 (the ROS default) is never used; ids above
#: 101 clash with Linux ephemeral ports for Fast DDS' port mapping.
DOMAIN_ID_MIN = 10
DOMAIN_ID_MAX = 99
#: Environment variable ``LO-HI`` that narrows the range for the Makefile's wrapper and the
#: pytest plugin (whose ``--hydro-rig-domains`` option and ``hydro_rig_domains`` ini key win).
DOMAINS_VAR = 'HYDRO_RIG_DOMAINS'

LOCK_DIR = '/tmp' if os.path.isdir('/tmp') else tempfile.gettempdir()
LOCK_PREFIX = 'hydro_rig_sim-ros-domain-'

# Descriptors returned by isolated_environment(); kept referenced for the process life.
_HELD_FDS: list[int] = []
# The id allocate_domain_id() reserved last in this process (where the next search starts).
_LAST_ALLOCATED: list[int | None] = [None]


class NoFreeDomainError(RuntimeError):
    """Every domain id in the range is locked by another run."""


def lock_path(domain_id: int) -> str:
    """Path of the lock file that reserves ``domain_id``."""
    return os.path.join(LOCK_DIR, f'{LOCK_PREFIX}{domain_id}.lock')


def allocate_domain_id(first: int = DOMAIN_ID_MIN, last: int = DOMAIN_ID_MAX) -> tuple[int, int]:
    """
    Reserve a free ROS domain id in ``[first, last]``: the next one after this process' last.

    The search starts one past the id this process reserved last and wraps around (round
    robin), so an id just released is not handed out again at once: whatever its previous
    holder left on it -- an rclpy participant of this process kept alive until garbage
    collection (a node not destroyed, a destroyed lifecycle node's state machine), a child's
    participant not gone yet -- is not seen by the next test.
    Returns ``(domain_id, fd)``; the id stays reserved while ``fd`` is open. The fd is
    not inheritable (call ``os.set_inheritable(fd, True)`` to hand it to an exec'd child).
    Raises :class:`NoFreeDomainError` if all ids are taken.
    """
    if not 1 <= first <= last <= 232:
        raise ValueError(f'invalid domain id range {first}..{last}')
    previous = _LAST_ALLOCATED[0]
    start = previous + 1 if previous is not None and first <= previous < last else first
    for domain_id in list(range(start, last + 1)) + list(range(first, start)):
        path = lock_path(domain_id)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            continue  # e.g. created by another user and not writable for us: skip it
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:  # informative only: who holds it
            os.ftruncate(fd, 0)
            os.write(fd, f'{os.getpid()}\n'.encode())
        except OSError:
            pass
        _LAST_ALLOCATED[0] = domain_id
        return domain_id, fd
    raise NoFreeDomainError(
        f'no free ROS domain id in {first}..{last} (all '
        f'{os.path.join(LOCK_DIR, LOCK_PREFIX)}*.lock are locked); set {DOMAIN_ID_VAR} explicitly'
    )


def parse_domain_range(text: str) -> tuple[int, int]:
    """
    Parse ``'LO-HI'`` (or one id ``'N'``) into an inclusive domain id range.

    Raises ValueError with a one-line message naming the bad text.  Ids run from 1 to 232
    (0 is the ROS default domain, which isolated runs never take).
    """
    parts = str(text).strip().split('-')
    try:
        if len(parts) == 1:
            first = last = int(parts[0])
        elif len(parts) == 2:
            first, last = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f'domain range {text!r}: expected LO-HI, e.g. 10-99') from None
    if not 1 <= first <= last <= 232:
        raise ValueError(f'domain range {text!r}: need 1 <= LO <= HI <= 232')
    return first, last


def first_domain_range(*given: tuple[str, str | None]) -> tuple[int, int]:
    """
    Return the domain id range of the first ``(where, text)`` pair with a text.

    ``given`` are tried in order (the pytest plugin's option, then its ini key), then
    ``$HYDRO_RIG_DOMAINS``; none set: DOMAIN_ID_MIN..DOMAIN_ID_MAX.  A bad text raises
    ValueError ``'<where>: <what is wrong>'``.
    """
    for where, text in (*given, (DOMAINS_VAR, os.environ.get(DOMAINS_VAR, '').strip())):
        if text:
            try:
                return parse_domain_range(text)
            except ValueError as exc:
                raise ValueError(f'{where}: {exc}') from None
    return DOMAIN_ID_MIN, DOMAIN_ID_MAX


def isolated_environment() -> tuple[int, int | None]:
    """
    Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a private ``ROS_DOMAIN_ID``.

    An already set (non-empty) ``ROS_DOMAIN_ID`` is kept; otherwise one is allocated with
    :func:`allocate_domain_id` and its lock is held until the process exits.
    Returns ``(domain_id, lock_fd_or_None)``. Call it before ``rclpy.init()``.
    """
    os.environ[DISCOVERY_RANGE_VAR] = DISCOVERY_RANGE
    existing = os.environ.get(DOMAIN_ID_VAR, '').strip()
    if existing:
        try:
            return int(existing), None
        except ValueError:
            raise ValueError(f'{DOMAIN_ID_VAR}={existing!r} is not an integer') from None
    domain_id, fd = allocate_domain_id(*first_domain_range())
    _HELD_FDS.append(fd)
    os.environ[DOMAIN_ID_VAR] = str(domain_id)
    return domain_id, fd


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] == '--':
        args = args[1:]
    if not args or args[0] in ('-h', '--help'):
        print(
            'usage: python -m hydro_rig_sim.testing.isolated_dds -- CMD [ARGS...]\n'
            'Runs CMD with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a locked, private '
            'ROS_DOMAIN_ID (an existing ROS_DOMAIN_ID is kept).',
            file=sys.stderr,
        )
        return 0 if args else 2
    try:
        domain_id, fd = isolated_environment()
    except (NoFreeDomainError, ValueError) as exc:
        print(f'DDS: {exc}', file=sys.stderr)
        return 2
    if fd is not None:
        os.set_inheritable(fd, True)
    print(f'DDS: loopback only, ROS_DOMAIN_ID={domain_id}', file=sys.stderr, flush=True)
    try:
        os.execvp(args[0], args)
    except OSError as exc:
        print(f'DDS: cannot run {args[0]!r}: {exc}', file=sys.stderr)
        return 127
    return 0  # not reached


if __name__ == '__main__':
    sys.exit(main())
