"""
Discovery time: how long a participant that starts needs to find one already running.

The old participant (a child process) holds a subscription; the new one (another child
process, started after a random pause of 0-1 s) creates a publisher on the topic and waits
until it has matched the subscription.  Printed: the time from its ``rclpy.init()`` to the
publisher's creation, and from there to the match (0 when discovery was over by then), over
``--runs`` new participants, for the old participant on Fast DDS' defaults and on the
package's profile (hydro_rig_sim/interface/fastdds_profile.xml: participant
announcements every 100 ms).  The new participant runs on Fast DDS' defaults in both cases,
so the figure is what the old participant's announcements decide (doc/recording.md).

Run it on a domain of its own (``make bench`` does; or
``python hydro_rig_sim/testing/isolated_dds.py -- python benchmarks/bench_discovery.py``).
Asserts nothing.
"""

import argparse
import os
import random
import statistics
import subprocess
import sys
import time

from hydro_rig_sim.interface.dds_profile import announcement_period_s, PROFILE_PATH, PROFILES_ENV

OLD = """
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
context = rclpy.Context()
rclpy.init(context=context)
node = Node('discovery_old', context=context)
node.create_subscription(Float64, 'discovery_probe', lambda m: None, 10)
print('ready', flush=True)
sys.stdin.read()
"""

NEW = """
import time, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
start = time.monotonic()
context = rclpy.Context()
rclpy.init(context=context)
node = Node('discovery_new', context=context)
publisher = node.create_publisher(Float64, 'discovery_probe', 10)
created = time.monotonic()
while publisher.get_subscription_count() == 0 and time.monotonic() - start < 20.0:
    time.sleep(0.001)
end = time.monotonic() if publisher.get_subscription_count() else float('nan')
print(created - start, end - created, flush=True)
"""


def measure(runs: int, profile: bool, rng: random.Random) -> list:
    """Return the discovery times [s] of ``runs`` new participants beside one old one."""
    env_old = dict(os.environ)
    env_old.pop(PROFILES_ENV, None)
    if profile:
        env_old[PROFILES_ENV] = str(PROFILE_PATH)
    env_new = dict(os.environ)
    env_new.pop(PROFILES_ENV, None)
    old = subprocess.Popen([sys.executable, '-c', OLD], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, env=env_old, text=True)
    try:
        if old.stdout.readline().strip() != 'ready':
            raise SystemExit('bench_discovery: the old participant did not start')
        times = []
        for _ in range(runs):
            time.sleep(rng.uniform(0.0, 1.0))
            out = subprocess.run([sys.executable, '-c', NEW], env=env_new, check=True,
                                 capture_output=True, text=True).stdout
            times.append(tuple(float(x) for x in out.split()))
        return times
    finally:
        old.stdin.close()
        old.wait(10)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=20, help='new participants per case')
    args = parser.parse_args(argv)
    rng = random.Random(0)
    print(f'discovery of a running participant by a new one, {args.runs} new participants '
          'per case [s]')
    for name, profile in (('Fast DDS defaults', False),
                          (f'package profile (announcements every '
                           f'{announcement_period_s() * 1e3:g} ms)', True)):
        created, matched = zip(*measure(args.runs, profile, rng))
        late = sum(not t <= 0.5 for t in matched)
        print(f'  {name:<48} created in {statistics.median(created):.3f} (median); matched '
              f'{statistics.median(matched):.3f} (median), {max(matched):.3f} (max) later; '
              f'over 0.5 s: {late} of {len(matched)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
