#!/usr/bin/env python3
"""
Tick lag of the hydro_rig node with and without a Foxglove console attached.

Runs ``hydro_rig_node`` (``python -m hydro_rig_sim.ros.app``; 1 kHz, paper scenario, ground
truth on, wall clock) as a separate process, alternately without the console
(``foxglove.port`` 0) and with it, under two client loads (``websockets``, subprotocol
``foxglove.sdk.v1``).  Both subscribe to every channel and to parameter updates; then

* ``app``: what the Foxglove app does with the layout open, plus an operator's clicks: it
  asks for all parameters every 15 s (GET_ALL_PARAMS_PERIOD_MS of the app's WebSocket
  player), publishes a PRV command once a second and calls ``clear_faults`` every 10 s;
* ``stress``: every 0.1 s a PRV command (json) and a request for all parameters, once a
  second ``clear_faults`` (a client far busier than the app).

The issue's figure (p99 within 10 %) is taken with ``app``; ``stress`` shows the cost per
request.
The node's own figures come from its /diagnostics: the tick lag (publication time - the
tick's deadline) p99 per 1-s window (median over the measurement) and since start.

Prints both p99s and their ratio; asserts nothing.  Needs a private ROS_DOMAIN_ID
(``make bench``; by hand:
``python hydro_rig_sim/testing/isolated_dds.py -- python benchmarks/bench_console.py``).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import socket
import statistics
import struct
import subprocess
import sys
import threading

import live_node

SUBPROTOCOL = 'foxglove.sdk.v1'


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Operator:
    """An attached console: subscribes to everything, commands, asks, calls."""

    #: (command period, getParameters period, clear_faults period) [s] of each load.
    LOADS = {'app': (1.0, 15.0, 10.0), 'stress': (0.1, 0.1, 1.0)}

    def __init__(self, port: int, load: str):
        self.port, self.received, self.answers, self.error = port, 0, 0, None
        self.periods = self.LOADS[load]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self._thread.start()

    async def _main(self):
        import websockets
        try:
            async with websockets.connect(f'ws://127.0.0.1:{self.port}', max_size=None,
                                          subprotocols=[SUBPROTOCOL]) as ws:
                services = {}

                async def read():
                    async for frame in ws:
                        if isinstance(frame, bytes):
                            self.received += 1
                            self.answers += frame[0] == 3
                            continue
                        msg = json.loads(frame)
                        if msg['op'] == 'advertise':
                            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                {'id': ch['id'], 'channelId': ch['id']}
                                for ch in msg['channels']]}))
                        elif msg['op'] == 'advertiseServices':
                            services.update({s['name']: s['id'] for s in msg['services']})
                        elif msg['op'] == 'parameterValues':
                            self.answers += 1
                reader = asyncio.ensure_future(read())
                await ws.send(json.dumps({'op': 'advertise', 'channels': [{
                    'id': 1, 'topic': 'prv/command', 'encoding': 'json',
                    'schemaName': 'std_msgs/msg/Float64'}]}))
                await ws.send(json.dumps({'op': 'subscribeParameterUpdates',
                                          'parameterNames': ['ambient_pressure']}))
                i, tick = 0, 0.1
                every = [round(p / tick) for p in self.periods]
                while not self._stop.is_set():
                    i += 1
                    if i % every[0] == 0:
                        await ws.send(b'\x01' + struct.pack('<I', 1) + json.dumps(
                            {'data': 2.0e5 + 1e3 * (i % 50)}).encode())
                    if i % every[1] == 1 or every[1] == 1:
                        await ws.send(json.dumps({'op': 'getParameters', 'parameterNames': [],
                                                  'id': str(i)}))
                    if i % every[2] == 0 and 'clear_faults' in services:
                        await ws.send(b'\x02' + struct.pack('<III', services['clear_faults'],
                                                            i, 4) + b'json{}')
                    await asyncio.sleep(tick)
                reader.cancel()
        except Exception as exc:  # noqa: B902 - reported in the table
            self.error = exc

    def close(self):
        self._stop.set()
        self._thread.join(10)


def run_once(load, args) -> dict:
    """Run the node once, without a console (``load`` None) or with a client of ``load``."""
    console = load is not None
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    port = free_port() if console else 0
    cmd = [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
           '-p', 'scenario:=paper', '-p', 'publish_ground_truth:=true',
           '-p', f'foxglove.port:={port}']
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_console', context=ctx)
    diags = []

    def on_diag(msg):
        values = {kv.key: kv.value for st in msg.status for kv in st.values}
        if 'lag_p99_us_window' in values:
            diags.append(values)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    name = f'node ({"with" if console else "without"} console)'

    def spin_for(seconds):
        live_node.spin_for(executor, proc, seconds, name)
    operator = None
    try:
        live_node.wait_for_diagnostics(executor, proc, diags, 300, name)
        if console:
            operator = Operator(port, load)
        spin_for(args.warmup)
        start = len(diags)
        spin_for(args.duration)
        window = diags[start:]
    finally:
        if operator is not None:
            operator.close()
        live_node.stop(proc)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'p99_window_median_us': statistics.median(
                float(d['lag_p99_us_window']) for d in window),
            'p99_total_us': float(window[-1]['lag_p99_us_total']),
            'missed': int(window[-1]['ticks_missed']),
            'frames': operator.received if operator else 0,
            'answers': operator.answers if operator else 0,
            'error': repr(operator.error) if operator and operator.error else ''}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--duration', type=float, default=20.0, help='measurement window [s]')
    ap.add_argument('--warmup', type=float, default=3.0, help='discarded start [s]')
    ap.add_argument('--runs', type=int, default=3, help='rounds (none, app, stress) to run')
    args = ap.parse_args(argv)
    loads = (None, 'app', 'stress')
    results = {load: [] for load in loads}
    for _ in range(args.runs):          # alternated, so a drift of the VM hits all alike
        for load in loads:
            results[load].append(run_once(load, args))
    print(f'bench_console: 1 kHz node, paper scenario, {args.duration:g} s x {args.runs} '
          'run(s) each, medians')
    print(f'{"":28s} {"no console":>12s} {"console app":>12s} {"stress":>12s}')
    med = {}
    for key, label in (('p99_window_median_us', 'tick lag p99, 1-s windows'),
                       ('p99_total_us', 'tick lag p99, since start'), ('missed', 'missed ticks')):
        med[key] = [statistics.median(r[key] for r in results[load]) for load in loads]
        print(f'{label + " [us]" if key != "missed" else label:28s} '
              + ' '.join(f'{v:12.0f}' for v in med[key]))
    for load in loads[1:]:
        frames = statistics.median(r['frames'] for r in results[load])
        answers = statistics.median(r['answers'] for r in results[load])
        print(f'client {load}: {frames:.0f} frames received, {answers:.0f} answers')
        for r in results[load]:
            if r['error']:
                print(f'client {load} error: {r["error"]}')
    none, app, stress = med['p99_window_median_us']
    print(f'ratio console app / none (1-s window p99): {app / none:.3f} (issue 16: within '
          f'1.10); stress / none: {stress / none:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
