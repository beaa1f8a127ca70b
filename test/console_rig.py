"""
The Foxglove console client and rig of the console tests (test_console*.py).

``ConsoleClient`` speaks ``foxglove.sdk.v1`` with ``websockets`` (test_live_view's
FoxgloveClient plus client publish, parameters, services and playback control, each frame
built here from the protocol's layout); ``Rig`` is one node with a console on a free port,
its own rclpy Context and a SingleThreadedExecutor spun by the waits (test_live_view_node's
Rig adds a probe node to it).
"""

import asyncio
import json
import socket
import struct

from hydro_rig_sim.ros.node import HydroRigNode
from processes import free_port
import rclpy
from rclpy.executors import SingleThreadedExecutor
from test_live_view import FoxgloveClient

NS = '/rig1'
PLAY, PAUSE = 0, 1


class ConsoleClient(FoxgloveClient):
    """FoxgloveClient plus the console's requests and their answers."""

    def __init__(self, port, subscribe=(), host='127.0.0.1'):
        """Connect and record statuses, parameters, services and playback states."""
        self.statuses, self.param_msgs, self.services = [], [], {}
        self.responses, self.failures, self.playback = {}, {}, []
        self._next_channel = 0
        self._next_call = 0
        super().__init__(port, subscribe=subscribe, host=host)

    async def _on_text(self, ws, msg):
        op = msg['op']
        if op == 'status':
            self.statuses.append(msg)
        elif op == 'parameterValues':
            self.param_msgs.append(msg)
        elif op == 'advertiseServices':
            self.services.update({s['name']: s for s in msg['services']})
        elif op == 'serviceCallFailure':
            self.failures[msg['callId']] = msg['message']
        else:
            await super()._on_text(ws, msg)

    def _on_binary(self, frame):
        if frame[0] == 3:      # service call response: service id, call id, encoding, payload
            _, call_id, n = struct.unpack_from('<III', frame, 1)
            self.responses[call_id] = json.loads(bytes(frame[13 + n:]))
        elif frame[0] == 5:    # playback state: status, time, speed, did_seek, request id
            status, time_ns, speed, did_seek, n = struct.unpack_from('<BQfBI', frame, 1)
            self.playback.append({'status': status, 'time': time_ns, 'speed': speed,
                                  'did_seek': bool(did_seek),
                                  'request_id': bytes(frame[19:19 + n]).decode()})
        else:
            super()._on_binary(frame)

    def send(self, frame):
        """Send one text (dict) or binary frame from the test thread."""
        self.wait_for(lambda: self._ws is not None, what='the connection')
        data = json.dumps(frame) if isinstance(frame, dict) else frame
        asyncio.run_coroutine_threadsafe(self._ws.send(data), self._loop).result(10)

    def advertise(self, topic, encoding='json', schema_name='std_msgs/msg/Float64'):
        """Advertise a client channel; return its id."""
        self._next_channel += 1
        self.send({'op': 'advertise', 'channels': [{
            'id': self._next_channel, 'topic': topic, 'encoding': encoding,
            'schemaName': schema_name}]})
        return self._next_channel

    def publish(self, channel_id, payload):
        """Send one message on a client channel."""
        self.send(b'\x01' + struct.pack('<I', channel_id) + payload)

    def call(self, service, request, encoding='json'):
        """Call a service by name; return the call id."""
        self.wait_for(lambda: service in self.services, what=f'service {service}')
        self._next_call += 1
        body = request if isinstance(request, bytes) else json.dumps(request).encode()
        self.send(b'\x02' + struct.pack('<III', self.services[service]['id'], self._next_call,
                                        len(encoding)) + encoding.encode() + body)
        return self._next_call

    def control(self, command, speed=1.0, seek_ns=None, request_id='r'):
        """Send a playback control request."""
        rid = request_id.encode()
        self.send(b'\x03' + struct.pack('<BfBQI', command, speed, seek_ns is not None,
                                        seek_ns or 0, len(rid)) + rid)

    def params_with_id(self, request_id):
        """Return {name: value} of the parameterValues answering ``request_id`` (or None)."""
        for msg in self.param_msgs:
            if msg.get('id') == request_id:
                return {p['name']: p.get('value') for p in msg['parameters']}
        return None


def listening(port):
    """Tell whether something accepts TCP connections on 127.0.0.1:port."""
    with socket.socket() as s:
        return s.connect_ex(('127.0.0.1', port)) == 0


class Rig:
    """One node with a console on a free port, one executor, one client."""

    def __init__(self, *params, cls=HydroRigNode):
        """Create the context and the node (namespace /rig1)."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.port = free_port()
        args = ['--ros-args', '-r', f'__ns:={NS}', '-p', f'foxglove.port:={self.port}']
        for p in params:
            args += ['-p', p]
        self.node = cls(context=self.ctx, cli_args=args)
        self.executor.add_node(self.node)
        self.clients = []

    def spin(self):
        """Run the executor's ready work once (the console's jobs, timers)."""
        self.executor.spin_once(timeout_sec=0.01)

    def client(self, subscribe=()):
        """Return a connected ConsoleClient that has the services."""
        c = ConsoleClient(self.port, subscribe=subscribe)
        self.clients.append(c)
        c.wait_for(lambda: len(c.services) == 4, what='the console services')
        return c

    def wait(self, client, condition, what, timeout=20.0):
        """Wait for ``condition`` while spinning the executor."""
        client.wait_for(condition, timeout=timeout, what=what, poke=self.spin)

    def answer(self, client, call_id):
        """Wait for and return the response of ``call_id``."""
        self.wait(client, lambda: call_id in client.responses or call_id in client.failures,
                  f'the answer to call {call_id}')
        if call_id in client.failures:
            return {'failure': client.failures[call_id]}
        return client.responses[call_id]

    def close(self):
        """Close the clients, destroy the node, shut the context down."""
        for c in self.clients:
            c.close()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
