"""
The PRV loop as the lockstep tests' controllers see it (test_lockstep_start, test_lockstep_node).

``PrvListener`` keeps every sensors/p_prv and ground_truth/p_prv sample as (stamp [ns],
absolute pressure [Pa]) and every /clock [ns], through reliable readers of depth 1000; a
controller subclasses it and answers each sample in ``on_sample``.
"""

from hydro_rig_sim.interface.messages import ns_from_stamp
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class PrvListener(Node):
    """A node that records the PRV outlet pressure (sensor and truth) and /clock."""

    def __init__(self, name, context):
        """Create the node ``name`` on ``context`` and its three subscriptions."""
        super().__init__(name, context=context)
        self.samples, self.truth, self.clock = [], [], []
        self.create_subscription(FluidPressure, 'sensors/p_prv', self._on_p_prv, RELIABLE)
        self.create_subscription(FluidPressure, 'ground_truth/p_prv',
                                 lambda m: self.truth.append((ns_from_stamp(m.header.stamp),
                                                              m.fluid_pressure)), RELIABLE)
        self.create_subscription(Clock, '/clock',
                                 lambda m: self.clock.append(ns_from_stamp(m.clock)), RELIABLE)

    def _on_p_prv(self, msg):
        self.samples.append((ns_from_stamp(msg.header.stamp), msg.fluid_pressure))
        self.on_sample(msg)

    def on_sample(self, msg):
        """Answer one sensors/p_prv sample, already appended to ``samples`` (here: nothing)."""
