"""
Pytest plugin ``hydro_rig``: test your own ROS 2 nodes against the emulated rig.

Registered through the ``pytest11`` entry point ``hydro_rig_sim`` (setup.py), so installing
the package is enough; no conftest needed.  Fixtures:

* ``ros_domain_id``: a ROS domain id of the test's own (locked, see isolated_dds.py), taken
  from ``--hydro-rig-domains LO-HI``, else the ini key ``hydro_rig_domains = LO-HI``, else
  ``$HYDRO_RIG_DOMAINS``, else 10-99 (the range the Makefile's wrapper uses too).
* ``ros_context``: an rclpy Context initialised on that domain, discovery on localhost only;
  shut down after the test, which fails if it leaked a thread.
* ``hydro_rig``: a :class:`RigHarness` (in-process rig node in lockstep, paused at t = 0).
* ``hydro_rig_process``: ``hydro_rig_node`` in a child process on the test's domain, stopped
  with SIGINT after the test; its exit code and stderr are checked.

Both rig fixtures read ``@pytest.mark.hydro_rig(scenario=None, params={}, sensors={}, seed=0,
sample_rate_hz=1000.0, namespace='/', ground_truth=True)``; ``hydro_rig_process`` also reads
``lockstep=True, wait_for=(), node_params={}``.

``--hydro-rig-bags DIR`` keeps the run of every failing ``hydro_rig`` test as a rosbag2 bag
under DIR and names it in the failure report (failure_bags.py).
"""

from __future__ import annotations

import os
import threading

from hydro_rig_sim.testing.isolated_dds import (allocate_domain_id, DISCOVERY_RANGE,
                                                DISCOVERY_RANGE_VAR, first_domain_range,
                                                NoFreeDomainError)
import pytest

#: ``--hydro-rig-bags DIR`` (failure_bags.py: its option and report hook).
pytest_plugins = ('hydro_rig_sim.testing.failure_bags',)

MARKER = 'hydro_rig'
#: The marker's keyword arguments and their defaults.
MARKER_DEFAULTS = {
    'scenario': None, 'params': {}, 'sensors': {}, 'seed': 0, 'sample_rate_hz': 1000.0,
    'namespace': '/', 'ground_truth': True,
}
#: Further keyword arguments, read by hydro_rig_process only (hydro_rig: always lockstep).
PROCESS_DEFAULTS = {'lockstep': True, 'wait_for': (), 'node_params': {}}
#: Seconds a leaked thread gets to finish after the context is shut down.
THREAD_GRACE_S = 2.0


DOMAINS_OPTION = '--hydro-rig-domains'
DOMAINS_INI = 'hydro_rig_domains'


def pytest_addoption(parser):
    """Add ``--hydro-rig-domains LO-HI`` and the ini key ``hydro_rig_domains``."""
    group = parser.getgroup('hydro_rig', 'hydro_rig_sim rig fixtures')
    group.addoption(DOMAINS_OPTION, metavar='LO-HI', default=None,
                    help='ROS domain ids the hydro_rig fixtures may take (default: the ini '
                         'key hydro_rig_domains, else $HYDRO_RIG_DOMAINS, else 10-99)')
    parser.addini(DOMAINS_INI, 'ROS domain ids LO-HI the hydro_rig fixtures may take',
                  default='')


def domain_range(config) -> tuple:
    """Return the fixtures' domain id range from the option, the ini key or the default."""
    try:
        return first_domain_range((DOMAINS_OPTION, config.getoption(DOMAINS_OPTION)),
                                  (DOMAINS_INI, config.getini(DOMAINS_INI)))
    except ValueError as exc:
        raise pytest.UsageError(str(exc)) from None


def pytest_configure(config):
    """Register the ``hydro_rig`` marker and check the domain range."""
    domain_range(config)
    arguments = ', '.join(f'{k}={v!r}' for k, v in {**MARKER_DEFAULTS, **PROCESS_DEFAULTS}.items())
    config.addinivalue_line('markers', f'{MARKER}({arguments}): configure the hydro_rig / '
                            'hydro_rig_process fixtures (hydro_rig_sim)')


def marker_config(request, process: bool = False) -> dict:
    """Return the ``hydro_rig`` marker's arguments merged over the defaults."""
    known = dict(MARKER_DEFAULTS, **PROCESS_DEFAULTS)
    marker = request.node.get_closest_marker(MARKER)
    kwargs = dict(marker.kwargs) if marker is not None else {}
    if marker is not None and marker.args:
        raise pytest.UsageError(f'@pytest.mark.{MARKER}: takes keyword arguments only')
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        raise pytest.UsageError(
            f'@pytest.mark.{MARKER}: unknown argument(s) {", ".join(unknown)} '
            f'(known: {", ".join(known)})')
    config = dict(known, **kwargs)
    if not process:   # the in-process harness is always in lockstep, barrier per add_node
        del config['lockstep'], config['wait_for']
    return config


@pytest.fixture
def ros_domain_id(request):
    """Return a ROS domain id reserved for this test (lock released afterwards)."""
    first, last = domain_range(request.config)
    try:
        domain_id, fd = allocate_domain_id(first, last)
    except NoFreeDomainError as exc:
        pytest.fail(f'ros_domain_id: {exc} (widen {DOMAINS_OPTION} / {DOMAINS_INI})',
                    pytrace=False)
    try:
        yield domain_id
    finally:
        os.close(fd)


@pytest.fixture
def ros_context(ros_domain_id):
    """Return an rclpy Context on the test's own domain, discovery on localhost only."""
    import rclpy
    from rclpy.context import Context

    before = set(threading.enumerate())
    os.environ[DISCOVERY_RANGE_VAR] = DISCOVERY_RANGE   # read by rcl at init
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()
        leaked = []
        for thread in set(threading.enumerate()) - before:
            thread.join(THREAD_GRACE_S)
            if thread.is_alive():
                leaked.append(thread.name)
        if leaked:
            pytest.fail(f'ros_context: the test leaked thread(s) {", ".join(sorted(leaked))}; '
                        'shut down executors and join threads before the test ends',
                        pytrace=False)


@pytest.fixture
def hydro_rig(request, ros_context):
    """Return a RigHarness: the rig node in lockstep on ros_context, paused at t = 0."""
    from hydro_rig_sim.testing.failure_bags import remember
    from hydro_rig_sim.testing.harness import RigHarness

    harness = RigHarness(ros_context, **marker_config(request))
    remember(request, harness)   # --hydro-rig-bags keeps the run if the test fails
    try:
        yield harness
    finally:
        harness.close()


@pytest.fixture
def hydro_rig_process(request, ros_domain_id, tmp_path):
    """Return a RigProcess: hydro_rig_node in a child process on the test's domain."""
    from hydro_rig_sim.testing.process import RigProcess

    rig = RigProcess(ros_domain_id, tmp_path, **marker_config(request, process=True))
    rig.start()
    try:
        yield rig
    finally:
        rig.stop()
    rig.check()
