r"""
Calibration from a live recording: E_max x 0.5 and lambda_A x 1.3 recovered (prints only).

Starts hydro_rig_node (no scenario, wall-clock pacing, the true parameters, seed 0) and
``hydro_rig record`` of the sensors, ground_truth/piston and both command topics; a controller
(this process) then shuts the BDCV, raises the PRV setpoint to 11 bar 1 s later and opens the
BDCV 0.5 s after that, repeating its commands every 50 ms. The bag is calibrated from the
defaults over [opening + 0.85 s, opening + 1.2 s] (the impact comes about 0.95 s after the
opening), as ``hydro_rig calibrate`` does: the verdict is printed (trusted, or not and why).

``--lockstep``: the node runs lockstep (``lockstep.wait_for:=[prv/command]``) and the recorder
``--use-sim-time``; the controller answers every p_a sample with the PRV setpoint (0, then 11
bar from sample 1000) and sends the BDCV commands at samples 0 (shut) and 1500 (open), and
stops answering after sample 3000. Needs ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private
ROS_DOMAIN_ID:

    .venv/bin/python hydro_rig_sim/testing/isolated_dds.py -- \
        .venv/bin/python benchmarks/bench_calibrate_live.py [--lockstep] [--keep BAG_DIR]
"""

import argparse
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from bench_record_lockstep import messages_on_disk
from hydro_rig_sim.calibration.fit import fit
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.calibration.verdict import verdict
from hydro_rig_sim.model import RigParameters
import numpy as np

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
LOCKSTEP_SAMPLES = 3000
TOPICS = ['sensors/p_a', 'sensors/p_b', 'sensors/p_prv', 'sensors/q_a', 'sensors/q_b',
          'ground_truth/piston', 'bdcv/command', 'prv/command']


def control(timeout: float = 60.0) -> None:
    """Publish the experiment's commands once the node and the recorder both listen."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('lab_controller', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        prv = node.create_publisher(Float64, 'prv/command', QoSProfile(depth=10))
        bdcv = node.create_publisher(Float64, 'bdcv/command', QoSProfile(depth=10))
        deadline = time.monotonic() + timeout
        while min(prv.get_subscription_count(), bdcv.get_subscription_count()) < 2:
            if time.monotonic() > deadline:
                raise SystemExit('node and recorder did not both subscribe in time')
            executor.spin_once(timeout_sec=0.1)
        # The experiment's timeline (wall clock: this mode runs in real time), each command
        # repeated every 50 ms as a controller's output is: a message published while a
        # reader is still matching is not delivered to it, and the node would keep the BDCV's
        # default (open) while the recorder logs it shut.
        start = time.monotonic()
        while (elapsed := time.monotonic() - start) < 2.0:
            bdcv.publish(Float64(data=0.0 if elapsed < 1.5 else 1.0))
            if elapsed >= 1.0:
                prv.publish(Float64(data=11e5))
            executor.spin_once(timeout_sec=0.05)
    finally:
        rclpy.shutdown(context=context)


def control_lockstep(bag: Path, samples: int = LOCKSTEP_SAMPLES, timeout: float = 300.0) -> None:
    """Answer each p_a sample (see the module docstring); return when the bag holds them."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float64

    context = rclpy.Context()
    rclpy.init(context=context)
    answered = [0]
    try:
        node = rclpy.create_node('lockstep_controller', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        prv = node.create_publisher(Float64, 'prv/command', 1000)     # doc/recording.md
        bdcv = node.create_publisher(Float64, 'bdcv/command', 1000)

        def on_sample(_msg):
            k = answered[0]
            if k >= samples:
                return
            if k in (0, 1500):
                bdcv.publish(Float64(data=0.0 if k == 0 else 1.0))
            prv.publish(Float64(data=0.0 if k < 1000 else 11e5))
            answered[0] += 1

        node.create_subscription(FluidPressure, 'sensors/p_a', on_sample, 1000)
        deadline = time.monotonic() + timeout
        while answered[0] < samples or messages_on_disk(bag, '/sensors/q_b') <= samples:
            if time.monotonic() > deadline:
                raise SystemExit(f'lockstep: {answered[0]} of {samples} samples answered in time')
            executor.spin_once(timeout_sec=0.05)
    finally:
        rclpy.shutdown(context=context)


def main() -> None:
    """Record, calibrate and print the recovered values."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--lockstep', action='store_true')
    parser.add_argument('--keep', help='keep the bag in this folder')
    args = parser.parse_args()
    print('lockstep' if args.lockstep else 'wall-clock pacing', 'truth', TRUTH)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(args.keep) if args.keep else Path(tmp) / 'live'
        lockstep = ['-p', 'lockstep:=true', '-p', 'lockstep.wait_for:=[prv/command]']
        node = subprocess.Popen(
            [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args', '-p', 'seed:=0']
            + [a for name, value in TRUTH.items() for a in ('-p', f'plant.{name}:={value!r}')]
            + (lockstep if args.lockstep else []),
            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        try:
            recorder = subprocess.Popen(
                [sys.executable, '-m', 'hydro_rig_sim.bags', 'record', '--out', str(bag),
                 '--wait', '60', '-q', *TOPICS]
                + (['--use-sim-time'] if args.lockstep else ['--duration', '5']))
            if args.lockstep:
                control_lockstep(bag)
                recorder.send_signal(signal.SIGINT)
            else:
                control()
            recorder.wait(120)
        finally:
            node.send_signal(signal.SIGINT)
            node.wait(30)
        rec = load_recording(bag)
        opening = int(np.flatnonzero(np.diff(rec.bdcv) > 0.5)[-1]) + 1
        k0, k1 = opening + 850, min(opening + 1200, rec.n - 1)
        lost = {s: rec.n - int(np.isfinite(v).sum()) for s, v in rec.signals.items()}
        print(f'{rec.n} samples, lost per topic {lost}, BDCV opened at '
              f'{opening * rec.period:.3f} s, window {k0 * rec.period:.3f}..'
              f'{k1 * rec.period:.3f} s')
        t0 = time.perf_counter()
        res = fit(rec, DEFAULTS, tuple(TRUTH), k0, k1)
        reasons = verdict(res, rec)
        print('trusted' if not reasons else 'NOT trusted: ' + '; '.join(reasons))
        for name, true in TRUTH.items():
            print(f'{name}: {100 * (res.values[name] / true - 1):+.2f} % '
                  f'(1 sigma {100 * res.sigma[name] / res.values[name]:.2f} %)')
        print(f'P_A residual RMS {res.rms_before["p_a"] / 1e5:.2f} -> '
              f'{res.rms_after["p_a"] / 1e5:.2f} bar; {res.evaluations} model runs, '
              f'{time.perf_counter() - t0:.1f} s')


if __name__ == '__main__':
    main()
