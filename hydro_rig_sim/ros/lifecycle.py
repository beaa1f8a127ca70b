"""
The rig node as a managed (lifecycle) node: ``hydro_rig_node --lifecycle``.

The standard ROS 2 state machine, as a real rig driver would be managed:

* constructed (unconfigured): parameters declared and validated, live-settable;
  no emulator, no topics.
* configure: emulator, lifecycle publishers (inactive), command subscriptions and the
  reset service are created; a bad parameter (e.g. a scenario that does not load)
  fails the transition with one logged line.
* activate: publishers enabled, the real-time tick thread starts.
* deactivate: the tick thread stops (no ticking, no samples while inactive); in lockstep
  the ``step`` service answers success=false while inactive.
* cleanup: everything configure created is destroyed (back to unconfigured).
* shutdown: as cleanup, from any primary state.

A transition that is not valid from the current state (e.g. activate while unconfigured) is
answered success=false with one WARN line (rclpy's service raised instead, and the request
went unanswered).

Time keeps counting across deactivate/activate (the tick counter continues); the
emulator restarts from its initial state after cleanup + configure.
"""

from __future__ import annotations

from hydro_rig_sim.errors import ParameterError, rcl_one_line
from hydro_rig_sim.interface.topics import msg_class, qos_profile, TOPICS_BY_NAME
from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from .node import HydroRigNode, NODE_NAME


class HydroRigLifecycleNode(HydroRigNode, LifecycleNode):
    """The rig emulator as an rclpy LifecycleNode (see the module docstring)."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        """Declare the parameters only; ``configure`` builds the rest."""
        super().__init__(node_name, configure=False, **kwargs)
        for service in self.services:
            if service.srv_type is ChangeState:
                service.callback = self._answering_invalid(service.callback)

    def _answering_invalid(self, original):
        """Wrap the change_state callback: an invalid transition gets success=false."""
        def callback(request, response):
            try:
                return original(request, response)
            except Exception as exc:  # noqa: B902 - rclpy raises RCLError for an invalid id
                reason = rcl_one_line(exc)
                self.get_logger().warning(
                    f'transition {request.transition.id} {request.transition.label!r} '
                    f'refused: not valid from the current state ({reason})')
                response.success = False
                return response
        return callback

    def _make_publisher(self, topic: str):
        from rclpy.qos_overriding_options import QoSOverridingOptions

        spec = TOPICS_BY_NAME[topic]
        pub = self.create_lifecycle_publisher(
            msg_class(spec.type), spec.name, qos_profile(spec.qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
        if self.running:                  # created live (ground truth on) while active
            pub.on_activate(None)
        return pub

    _destroy_publisher = LifecycleNode.destroy_lifecycle_publisher

    @property
    def configured(self) -> bool:
        """Tell whether the emulator and the interface exist (inactive or active)."""
        return self._emu is not None

    @property
    def active(self) -> bool:
        """Tell whether the node is in the active state (it may tick)."""
        return self._active

    def step(self, n: int = 1) -> None:
        """Run n ticks now; only while active (and the tick thread is not running)."""
        if not self._active:
            raise RuntimeError('step() while the node is not active')
        super().step(n)

    _active = False

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the emulator and the (inactive) interface."""
        try:
            self._build()
        except ParameterError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            self._teardown()
            return TransitionCallbackReturn.FAILURE
        self.lockstep.pause()           # inactive: the step service refuses until activate
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Enable the publishers and start ticking in real time."""
        result = super().on_activate(state)
        self._active = True
        self.start()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop ticking, then disable the publishers."""
        self._active = False
        self.stop()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy what configure created."""
        result = super().on_cleanup(state)
        self._teardown()
        return result

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop and destroy everything (from any primary state)."""
        self._active = False
        self.stop()
        result = super().on_shutdown(state)
        self._teardown()
        return result
