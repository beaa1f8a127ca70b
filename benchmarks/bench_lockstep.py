"""
Lockstep speed: ticks per wall second with a purely reactive Python controller.

The controller only answers every sample (no start-up code): the rig starts the loop with
sample 0 once discovery is complete (doc/lockstep.md).

* in-process: RigHarness (what the ``hydro_rig`` fixture gives), the controller node in the
  same executor; also where the time per tick goes (rig tick = emulator + publishing, the
  rest = executor waits and callbacks);
* over DDS: ``hydro_rig_node -p lockstep:=true -p lockstep.wait_for:=[prv/command]`` in a
  child process, the controller in this one.

Prints medians of several runs; asserts nothing (targets: >= 2000 and >= 1000 ticks/s).
The over-DDS figure is timed from the 100th sample on (discovery and the settle window are
start-up, not speed).
"""

import argparse
import statistics
import sys
import tempfile
import time

from hydro_rig_sim.testing.isolated_dds import (allocate_domain_id, DISCOVERY_RANGE,
                                                DISCOVERY_RANGE_VAR)
from live_node import proc_cpu_s


def _controller_class():
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float64

    class Controller(Node):
        """P control of P_PRV, one command per p_prv sample; nothing else."""

        def __init__(self, context):
            super().__init__('bench_controller', context=context)
            self.samples = 0
            self.pub = self.create_publisher(Float64, 'prv/command', 10)
            self.create_subscription(FluidPressure, 'sensors/p_prv', self.on_sample,
                                     QoSProfile(depth=100,
                                                reliability=ReliabilityPolicy.RELIABLE))

        def on_sample(self, msg):
            self.samples += 1
            self.pub.publish(Float64(data=1.1e6 + 0.5 * (1.1e6 - msg.fluid_pressure + 101325)))

    return Controller


def bench_in_process(context, ticks, runs, executor='events'):
    """Return (ticks/s per run, share of the time in the rig's tick, CPU s per tick)."""
    from hydro_rig_sim.testing.harness import RigHarness

    controller_class = _controller_class()
    rates, shares, cpu = [], [], []
    for _ in range(runs + 1):            # the first run warms up (JIT, discovery)
        harness = RigHarness(context, scenario='paper', executor=executor)
        controller = controller_class(context)
        lockstep = harness.node.lockstep     # the harness calls its tick() once a tick
        spent = [0.0]
        tick = lockstep.tick

        def timed_tick():
            start = time.perf_counter()
            result = tick()
            spent[0] += time.perf_counter() - start
            return result
        lockstep.tick = timed_tick
        harness.add_node(controller, wait_for=['prv/command'])
        harness.start()                  # discovery and sample 0: start-up, not speed
        start, cpu_start = time.perf_counter(), time.process_time()
        harness.step(ticks)
        elapsed = time.perf_counter() - start
        cpu.append((time.process_time() - cpu_start) / ticks)
        harness.close()
        controller.destroy_node()
        rates.append(ticks / elapsed)
        shares.append(spent[0] / elapsed)
    return rates[1:], shares[1:], cpu[1:]


def bench_dds(context, domain_id, ticks, runs):
    """Return (ticks/s per run, CPU s per tick of both processes per run), node in a child."""
    from rclpy.executors import SingleThreadedExecutor

    from hydro_rig_sim.testing.process import RigProcess

    controller_class = _controller_class()
    rates, cpu = [], []
    for run in range(runs):
        with tempfile.TemporaryDirectory() as workdir:
            rig = RigProcess(domain_id, workdir, scenario='paper', wait_for=['prv/command'])
            rig.start()
            controller = controller_class(context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(controller)
            deadline = time.monotonic() + 60
            while controller.samples < 100 and time.monotonic() < deadline:   # warm-up
                executor.spin_once(timeout_sec=0.05)
            start, first = time.perf_counter(), controller.samples
            cpu_start = time.process_time() + proc_cpu_s(rig.process.pid)
            while controller.samples < first + ticks and time.monotonic() < deadline + 120:
                executor.spin_once(timeout_sec=0.05)
            elapsed = time.perf_counter() - start
            done = controller.samples - first
            cpu.append((time.process_time() + proc_cpu_s(rig.process.pid) - cpu_start) / done)
            rates.append(done / elapsed)
            executor.remove_node(controller)
            executor.shutdown()
            controller.destroy_node()
            rig.stop()
            rig.check()
    return rates, cpu


def main(argv=None):
    """Run both benchmarks and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--ticks', type=int, default=3000, help='ticks per run (default 3000)')
    parser.add_argument('--runs', type=int, default=5, help='runs per figure (default 5)')
    args = parser.parse_args(argv)
    if args.ticks < 100 or args.runs < 1:
        parser.error('--ticks must be >= 100 and --runs >= 1')
    import os

    import rclpy
    from rclpy.context import Context

    os.environ[DISCOVERY_RANGE_VAR] = DISCOVERY_RANGE
    domain_id, fd = allocate_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        for executor in ('events', 'single'):
            rates, shares, cpu = bench_in_process(context, args.ticks, args.runs, executor)
            print(f'lockstep in-process (RigHarness, {executor} executor, Python controller, '
                  f'{args.ticks} ticks x {args.runs}): median {statistics.median(rates):.0f} '
                  f'ticks/s (runs: {", ".join(f"{r:.0f}" for r in rates)}; target >= 2000); '
                  f'CPU {1e6 * statistics.median(cpu):.0f} us per tick (all threads; '
                  f'{1 / statistics.median(cpu):.0f} ticks per CPU second); rig tick '
                  f'(emulator + publish) {100 * statistics.median(shares):.0f} % of the wall '
                  f'time, executor waits and callbacks the rest', flush=True)
        dds, cpu = bench_dds(context, domain_id, args.ticks, max(3, args.runs // 2))
        print(f'lockstep over DDS (hydro_rig_node in a child process, controller here, '
              f'{args.ticks} ticks x {len(dds)}): median {statistics.median(dds):.0f} ticks/s '
              f'(runs: {", ".join(f"{r:.0f}" for r in dds)}; target >= 1000); CPU '
              f'{1e6 * statistics.median(cpu):.0f} us per tick (both processes; '
              f'{1 / statistics.median(cpu):.0f} ticks per CPU second)')
    finally:
        context.try_shutdown()
        os.close(fd)
    return 0


if __name__ == '__main__':
    sys.exit(main())
