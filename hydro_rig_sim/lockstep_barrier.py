"""
Lockstep barrier: when the rig may compute its next tick (no ROS here).

The protocol (as PX4 SITL lockstep, CARLA synchronous mode and Gazebo do it, the loop
starts with the simulator's first sample), with a non-empty ``wait_for`` list of command
topics:

1. the rig waits until discovery is complete (the ROS side checks the graph);
2. it publishes sample 0, the initial state at t = 0 (stamp 0, ``/clock`` 0): :meth:`start`;
3. it computes tick k+1 once every listed topic has delivered a message since sample k was
   published (:meth:`satisfied`), then publishes it (:meth:`published`).

Each listed topic's messages are taken in order, one per tick: the n-th message on a topic
is the command for tick n.  A controller answering every sample (one message per sample)
thus has its answer to sample k act on tick k+1, whatever the timing.  A message that
arrives before sample 0, or ahead of the rig (a second message in one window), is kept for
the next tick in order (:meth:`offer` returns False and :meth:`published` hands it back), so a
controller that publishes once before sample 0 has that message in force for tick 1 and its
answer to sample k in force for tick k+2 -- deterministically, however the messages and the
samples cross.  The ROS node and the in-process test harness share this class, so both
follow the same rule; the node adds the wall-clock guard (``lockstep.timeout``) and the
``step`` service.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Dict, Iterable, List, Tuple

from hydro_rig_sim.constants import COMMAND_TOPICS

#: The command topics a controller may be waited for (relative names, as the node uses).
LOCKSTEP_TOPICS = tuple(COMMAND_TOPICS.values())
#: Shortest lockstep timeout [s] (0 = off): a shorter guard fires on a healthy controller
#: (DDS latency, scheduling) and its check timer would spin.
LOCKSTEP_TIMEOUT_MIN = 0.01
#: Messages kept per topic ahead of the rig (beyond: the oldest is dropped and counted).
AHEAD_LIMIT = 1000


def check_wait_for(topics: Iterable[str]) -> Tuple[str, ...]:
    """Return ``topics`` as a tuple without duplicates, or raise ValueError naming a bad one."""
    result = []
    for topic in topics:
        name = str(topic).lstrip('/')
        if name not in LOCKSTEP_TOPICS:
            raise ValueError(
                f'lockstep.wait_for: {topic!r} is not a command topic '
                f'(known: {", ".join(LOCKSTEP_TOPICS)})')
        if name not in result:
            result.append(name)
    return tuple(result)


class LockstepBarrier:
    """The messages of the waited-for topics, one per tick, in order."""

    def __init__(self, wait_for: Iterable[str] = ()):
        """Wait for the command topics ``wait_for`` (validated with check_wait_for)."""
        self.topics = check_wait_for(wait_for)
        self._seen: set = set()           # topics whose message for the next tick is in
        self._ahead: Dict[str, deque] = {t: deque() for t in self.topics}
        #: True once sample 0 is published (:meth:`start`).
        self.started = False
        #: Ticks published because the wall-clock guard expired.
        self.timeouts = 0
        #: Messages dropped because a topic ran more than AHEAD_LIMIT messages ahead.
        self.dropped = 0

    def add(self, topics: Iterable[str]) -> None:
        """
        Also wait for ``topics`` from now on (the harness adds a node's topics).

        Added after sample 0, a topic counts from the next sample on: the current window
        does not wait for it (its node has not seen the last sample).
        """
        added = [t for t in check_wait_for(topics) if t not in self.topics]
        self.topics = self.topics + tuple(added)
        for topic in added:
            self._ahead[topic] = deque()
            if self.started:
                self._seen.add(topic)

    def offer(self, topic: str, message: Any = None) -> bool:
        """
        Record ``message`` on ``topic``; return True if it is for the next tick (apply it now).

        False: the topic has delivered for the next tick already; ``message`` is kept and
        handed back by :meth:`published` for a later tick.  A topic not waited for: True.
        """
        if topic not in self._ahead:
            return True
        if topic not in self._seen:
            self._seen.add(topic)
            return True
        queue = self._ahead[topic]
        if len(queue) >= AHEAD_LIMIT:
            queue.popleft()
            self.dropped += 1
        queue.append(message)
        return False

    def start(self) -> None:
        """Sample 0 is published: from now on :meth:`satisfied` can hold (tick 1)."""
        self.started = True

    def satisfied(self) -> bool:
        """Return True if sample 0 is out and every listed topic delivered for the next tick."""
        return self.started and self._seen.issuperset(self.topics)

    def missing(self) -> Tuple[str, ...]:
        """Return the listed topics that have not delivered for the next tick."""
        return tuple(t for t in self.topics if t not in self._seen)

    def ahead(self) -> int:
        """Return how many messages are kept for later ticks (all topics)."""
        return sum(len(q) for q in self._ahead.values())

    def published(self, timed_out: bool = False) -> List[Tuple[str, Any]]:
        """
        Open the window of the next tick (call right after publishing a tick).

        Returns the kept ``(topic, message)`` pairs that are now for the next tick, oldest
        per topic: apply them now.  ``timed_out``: the tick was published because the
        wall-clock guard expired.
        """
        self._seen.clear()
        self.started = True
        if timed_out:
            self.timeouts += 1
        now = [(topic, queue.popleft()) for topic, queue in self._ahead.items() if queue]
        self._seen.update(topic for topic, _ in now)
        return now
