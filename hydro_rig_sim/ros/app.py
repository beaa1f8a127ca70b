"""
``hydro_rig_node``: command line, robust spinning and shutdown of the rig node.

* Arguments: everything after ``--ros-args`` is rclpy's; of the others only
  ``--lifecycle`` is known, anything else is a one-line error (exit 2).
* A request no callback can survive (e.g. a SetParameters value with type code 99,
  which makes rclpy's parameter service raise before any node callback runs) is
  answered with a refusal by ``guard_parameter_services`` and, as a last resort,
  caught per executor iteration by ``spin``: the node logs one line and keeps going.
* Shutdown: SIGINT and SIGTERM are handled alike, in every state (start-up and the
  kernels' compile, ready, inside a long ``step`` call, lifecycle inactive).  rclpy's
  handlers shut the context down and chain to the Python handler installed here before
  ``rclpy.init`` (``install_interrupt_handlers``), which raises KeyboardInterrupt in the
  main thread at its next bytecode, once: whatever the main thread is doing ends, and a
  second signal during the clean-up is ignored.  (rclpy alone only shuts the context down
  on SIGTERM, so a start-up compile or a step call ran on until it touched the context.)
  Then the tick thread is stopped with a bounded wait (``STOP_TIMEOUT_S``): a tick running
  for long inside the compiled model cannot hold the process (the thread is a daemon).
"""

from __future__ import annotations

import _thread
import argparse
import os
import signal
import sys
import threading
from typing import List, Optional, Sequence

from hydro_rig_sim.errors import HydroRigError, one_line, rcl_one_line
from hydro_rig_sim.interface.dds_profile import use_node_profile
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.utilities import remove_ros_args

from ._impl.rate_limit import RateLimitedLog

PROG = 'hydro_rig_node'
STOP_TIMEOUT_S = 1.0
#: Delay of the second interrupt after one was lost in a finalizer [s].
REARM_DELAY_S = 0.01
_VALID_TYPES = frozenset(v for k, v in vars(ParameterType).items()
                         if k.startswith('PARAMETER_') and isinstance(v, int))


class ArgumentError(Exception):
    """A command-line argument the node does not know."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ArgumentError(message)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Parse the non-ROS arguments (``argv`` without the program name)."""
    parser = _Parser(
        prog=PROG, usage=f'{PROG} [-h] [--lifecycle] [--ros-args -p NAME:=VALUE ...]',
        description='The hydraulic cylinder test rig as a ROS 2 node, in real time or lockstep.',
        epilog='ROS arguments follow --ros-args: -p NAME:=VALUE, --params-file FILE, '
               '-r __ns:=/NS. Every parameter with its unit and range: config/rig.yaml, or '
               '`hydro_rig params`.')
    parser.add_argument('--lifecycle', action='store_true',
                        help='run as a managed (lifecycle) node')
    return parser.parse_args(list(remove_ros_args(['prog'] + list(argv)))[1:])


def invalid_type_reason(param_msg) -> Optional[str]:
    """Return why a rcl_interfaces/Parameter message cannot be a parameter, or None."""
    code = param_msg.value.type
    if code not in _VALID_TYPES:
        return f'{param_msg.name}: invalid parameter type code {code}'
    return None


def guard_parameter_services(node) -> None:
    """Answer SetParameters requests with invalid type codes with a refusal (public API)."""
    for service in node.services:
        if service.srv_type is SetParameters:
            service.callback = _guard_set(service.callback)
        elif service.srv_type is SetParametersAtomically:
            service.callback = _guard_atomic(service.callback)


def _guard_set(original):
    def callback(request, response):
        if not any(invalid_type_reason(p) for p in request.parameters):
            return original(request, response)
        for p in request.parameters:
            reason = invalid_type_reason(p)
            if reason:
                response.results.append(SetParametersResult(successful=False, reason=reason))
            else:
                one = original(SetParameters.Request(parameters=[p]), SetParameters.Response())
                response.results.extend(one.results)
        return response
    return callback


def _guard_atomic(original):
    def callback(request, response):
        reasons = [r for r in map(invalid_type_reason, request.parameters) if r]
        if not reasons:
            return original(request, response)
        response.result = SetParametersResult(successful=False, reason='; '.join(reasons))
        return response
    return callback


def spin(executor, ok, logger) -> None:
    """Spin until ``ok()`` is false; a callback's exception is logged and spinning goes on."""
    log = RateLimitedLog(logger.error)
    while ok():
        try:
            executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:  # noqa: B902 - one bad request must not end the rig
            log(f'request failed and was dropped: {one_line(exc)}')


def fail(exc: BaseException, code: int = 2) -> int:
    """Print a one-line error on stderr (no traceback); return the exit code."""
    text = rcl_one_line(exc)
    if type(exc).__name__ == 'UnknownROSArgsError':
        text = f'unknown ROS arguments {text}'
    print(f'{PROG}: error: {text}', file=sys.stderr)
    return code


class _InterruptOnce:
    """
    Signal handler: raise KeyboardInterrupt the first time, ignore later signals.

    A signal handled while the main thread runs a finalizer (a weakref callback, ``__del__``:
    numba has many) raises inside it, where Python prints "Exception ignored" and drops the
    exception.  ``unraisable`` (sys.unraisablehook) catches exactly that case: it prints
    nothing and has the main thread interrupted again, once the finalizer has ended.
    """

    def __init__(self):
        self.fired = False
        self._rearmed = False
        self._in_hook = False
        self._previous_hook = sys.unraisablehook

    def __call__(self, signum, frame):
        if not self.fired or self._rearmed:
            self.fired, self._rearmed = True, False
            raise KeyboardInterrupt(signal.Signals(signum).name)

    def unraisable(self, info):
        if self.fired and isinstance(info.exc_value, KeyboardInterrupt):
            self._in_hook = True
            try:
                timer = threading.Timer(REARM_DELAY_S, self._interrupt_again)
                timer.daemon = True
                timer.start()
            finally:
                self._in_hook = False
            return
        self._previous_hook(info)

    def _interrupt_again(self):
        """In the timer thread: interrupt the main thread once it has left the hook."""
        while self._in_hook:
            threading.Event().wait(REARM_DELAY_S)
        self._rearmed = True
        _thread.interrupt_main()


def install_interrupt_handlers() -> _InterruptOnce:
    """Make SIGINT and SIGTERM raise KeyboardInterrupt once in the main thread (see above)."""
    handler = _InterruptOnce()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, handler)
    sys.unraisablehook = handler.unraisable
    return handler


def run(args: Optional[List[str]] = None) -> int:
    """Run ``hydro_rig_node [--lifecycle] [--ros-args ...]`` until Ctrl-C / SIGTERM."""
    argv = sys.argv[1:] if args is None else list(args)
    handler = None
    if threading.current_thread() is threading.main_thread():
        handler = install_interrupt_handlers()   # before rclpy.init: its handlers chain here
    try:
        return _run(argv)
    except KeyboardInterrupt:             # a signal before spinning (start-up, compile)
        rclpy.try_shutdown()
        return 0
    except Exception:  # noqa: B902 - see below
        # rclpy's handler shuts the context down from its own thread, so a call into rcl in
        # the moment before the KeyboardInterrupt is raised fails ('context is invalid'):
        # after a signal that is the interrupt too, not an error.
        if handler is not None and handler.fired:
            rclpy.try_shutdown()
            return 0
        raise


def _run(argv: List[str]) -> int:
    try:
        options = parse_args(argv)
    except Exception as exc:  # noqa: B902 - ArgumentError, or rcl refuses the ROS arguments
        return fail(exc)
    dds_profile = use_node_profile()     # before rclpy.init(): Fast DDS reads it then
    try:
        rclpy.init(args=[PROG] + argv)
    except Exception as exc:  # noqa: B902 - malformed --ros-args
        return fail(exc)
    from .node import HydroRigNode
    node = None
    executor = SingleThreadedExecutor()
    try:
        if options.lifecycle:
            from .lifecycle import HydroRigLifecycleNode
            node = HydroRigLifecycleNode()
        else:
            node = HydroRigNode()
            node.start()
        node.get_logger().info(dds_profile)
        node.on_fatal = lambda exc: rclpy.try_shutdown()
        guard_parameter_services(node)
        executor.add_node(node)
        spin(executor, rclpy.ok, node.get_logger())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except HydroRigError as exc:   # bad parameter, missing extra at start-up
        if not rclpy.ok():         # ... or a failure of the shutdown a signal began
            return 0
        return fail(exc)
    finally:
        if node is not None:
            node.stop(STOP_TIMEOUT_S)
            executor.shutdown(timeout_sec=STOP_TIMEOUT_S)
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and node.tick_error is not None:   # the tick loop died
        return fail(node.tick_error, 1)
    return 0


def main(args: Optional[List[str]] = None) -> int:
    """
    Entry point ``hydro_rig_node``: :func:`run` with ``sys.argv`` (or ``args``); ends the process.

    By the time run() returns the node, its executor and the ROS context are shut down and the
    node has left the graph; what would remain is the interpreter's own finalization (numba,
    LLVM, rclpy and numpy module teardown: 1-2 s on a loaded 2-core machine, most of the time
    from a signal to the exit).  So the process ends right here, with stdio flushed.
    """
    code = run(args)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == '__main__':
    sys.exit(main())
