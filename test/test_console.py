"""
The rig console (ros/console*.py) operated by a Python Foxglove WebSocket client.

In-process: own rclpy Context, the node, a SingleThreadedExecutor spun by the waits (the
console's work runs in the executor thread), ticks with ``node.step(n)`` or the lockstep
console.  The client (``ConsoleClient``) speaks ``foxglove.sdk.v1`` with ``websockets``:
client publish, parameters, services and playback control, each frame built here from the
protocol's layout.  Every wait is a condition with a timeout.
"""

import asyncio
import json
import struct

from console_rig import listening, NS, PAUSE, PLAY, Rig
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.errors import ParameterError
from hydro_rig_sim.ros.lifecycle import HydroRigLifecycleNode
from hydro_rig_sim.ros.node import HydroRigNode
from processes import free_port
import pytest
import rclpy
import rclpy.executors
from rclpy.parameter import Parameter


@pytest.fixture
def rig():
    """Return a rig on the wall clock with a console, ticked with step."""
    r = Rig()
    yield r
    r.close()


def test_server_info_offers_the_console_capabilities_and_services(rig):
    c = rig.client()
    caps = set(c.server_info['capabilities'])
    assert {'clientPublish', 'parameters', 'parametersSubscribe', 'services', 'time',
            'playbackControl'} <= caps
    assert set(c.server_info['supportedEncodings']) == {'json', 'cdr'}
    assert set(c.services) == {'reset', 'step', 'inject_fault', 'clear_faults'}
    fault_schema = json.loads(c.services['inject_fault']['request']['schema'])
    assert {'id', 'target', 'kind', 'start'} <= set(fault_schema['required'])


def test_published_prv_command_takes_the_ros_path_and_p_prv_follows(rig):
    node = rig.node
    c = rig.client(subscribe=[f'{NS}/ground_truth/p_prv'])
    json_ch = c.advertise('prv/command', 'json')
    c.publish(json_ch, json.dumps({'data': 4.0e5}).encode())
    rig.wait(c, lambda: node.command('prv') == 4.0e5, 'the JSON command in force')
    node.step(3000)     # 3 s of the rig: the PRV outlet settles at its setpoint
    topic = f'{NS}/ground_truth/p_prv'
    rig.wait(c, lambda: c.messages[topic] and c.messages[topic][-1][0] ==
             node.stamp_ns(node.tick_count), 'the last P_PRV sample')
    p_prv = c.decoded(topic, 'sensor_msgs/msg/FluidPressure')[-1][1].fluid_pressure
    assert p_prv - ATMOSPHERIC_PRESSURE == pytest.approx(4.0e5, rel=0.02)
    # CDR (a std_msgs/Float64 of the resolved topic name) takes the same path.
    cdr_ch = c.advertise(f'{NS}/prv/command', 'cdr')
    c.publish(cdr_ch, b'\x00\x01\x00\x00' + struct.pack('<d', 2.5e5))
    rig.wait(c, lambda: node.command('prv') == 2.5e5, 'the CDR command in force')
    # Out of range is clamped and counted; NaN and broken JSON are refused and counted.
    high = node.config.rig.p_prv_max
    before = node.command_counts['prv']
    c.publish(json_ch, b'{"data": 1e12}')
    rig.wait(c, lambda: node.command('prv') == high, 'the clamped command')
    c.publish(json_ch, b'{"data": NaN}')
    c.publish(json_ch, b'{"data": ')
    c.publish(cdr_ch, b'\x00\x01')
    rig.wait(c, lambda: node.command_counts['prv']['refused'] == before['refused'] + 3,
             'three refusals counted')
    assert node.command_counts['prv']['clamped'] == before['clamped'] + 1
    assert node.command('prv') == high          # the last valid command stays
    snapshot = node.diagnostics_snapshot()      # counted in the diagnostics window too
    assert snapshot.commands_refused_window >= 3 and snapshot.commands_clamped_window >= 1


def test_parameters_get_set_refuse_and_subscribe(rig):
    node = rig.node
    c = rig.client()
    c.send({'op': 'getParameters', 'parameterNames': [], 'id': 'all'})
    rig.wait(c, lambda: c.params_with_id('all') is not None, 'all parameters')
    everything = c.params_with_id('all')
    assert everything['ambient_pressure'] == ATMOSPHERIC_PRESSURE
    assert 'plant.m' in everything and 'sensors.p_a.noise_sigma' in everything
    c.send({'op': 'subscribeParameterUpdates', 'parameterNames': ['ambient_pressure']})
    # Accepted: in force in the node's config.
    c.send({'op': 'setParameters', 'id': 'ok', 'parameters': [
        {'name': 'ambient_pressure', 'value': 1.0e5, 'type': 'float64'}]})
    rig.wait(c, lambda: c.params_with_id('ok') is not None, 'the set answer')
    assert c.params_with_id('ok') == {'ambient_pressure': 1.0e5}
    assert node.config.ambient_pressure == 1.0e5
    # Out of the descriptor's range, read-only, wrong type, unknown: refused, unchanged.
    for rid, name, value in (('range', 'ambient_pressure', 5.0e6),
                             ('ro', 'sample_rate_hz', 500.0),
                             ('type', 'ambient_pressure', 'high'),
                             ('unknown', 'no.such.parameter', 1.0)):
        n_status = len(c.statuses)
        c.send({'op': 'setParameters', 'id': rid, 'parameters': [{'name': name,
                                                                  'value': value}]})
        rig.wait(c, lambda: len(c.statuses) > n_status, f'the refusal of {rid}')
        assert c.statuses[-1]['level'] == 2 and name in c.statuses[-1]['message']
    assert node.config.ambient_pressure == 1.0e5 and node.config.sample_rate_hz == 1000.0
    assert 'value stays 100000.0' in ' '.join(s['message'] for s in c.statuses)
    c.send({'op': 'getParameters', 'parameterNames': ['ambient_pressure'], 'id': 'after'})
    rig.wait(c, lambda: c.params_with_id('after') is not None, 'the value after refusals')
    assert c.params_with_id('after') == {'ambient_pressure': 1.0e5}
    # A change made through ROS reaches the subscribed client.
    node.set_parameters([Parameter('ambient_pressure', Parameter.Type.DOUBLE, 9.0e4)])

    def pushed():
        return any(m.get('id') is None and {'name': 'ambient_pressure', 'value': 9.0e4,
                                            'type': 'float64'} in m['parameters']
                   for m in c.param_msgs)
    rig.wait(c, pushed, 'the ROS change pushed to the subscriber')


def test_requests_are_answered_while_the_tick_thread_runs(rig):
    """With the real-time thread running, console jobs wait for its kick after a tick."""
    node = rig.node
    node.start()
    try:
        c = rig.client()
        assert rig.answer(c, c.call('clear_faults', {}))['success'] is True
        c.send({'op': 'getParameters', 'parameterNames': ['ambient_pressure'], 'id': 'rt'})
        rig.wait(c, lambda: c.params_with_id('rt') is not None, 'the parameters')
        assert c.params_with_id('rt') == {'ambient_pressure': ATMOSPHERIC_PRESSURE}
    finally:
        node.stop()
    assert node.tick_count > 0


def test_deferred_jobs_run_only_when_kicked():
    from hydro_rig_sim.ros.console import ExecutorQueue
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('queue_test', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        queue = ExecutorQueue(node, warn=lambda text: None)
        ran = []
        queue.deferred = lambda: True           # a tick thread runs: wait for its kick
        assert queue.post(lambda: ran.append(1))
        executor.spin_once(timeout_sec=0.05)
        assert ran == []
        queue.kick()
        executor.spin_once(timeout_sec=1.0)
        assert ran == [1]
        queue.deferred = lambda: False          # no tick thread: the post wakes it
        queue.post(lambda: ran.append(2))
        executor.spin_once(timeout_sec=1.0)
        assert ran == [1, 2]
        queue.close()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_reset_service_answers_and_resets(rig):
    node = rig.node
    node.apply_command('prv', 3.0e5)
    node.step(200)
    c = rig.client()
    answer = rig.answer(c, c.call('reset', {}))
    assert answer['success'] is True and 'reset to the initial state' in answer['message']
    assert node.command('prv') == node.emulator.prv_setpoint == 0.0
    assert node.emulator.index == 0
    # Not JSON, wrong encoding, unknown field: answered, nothing reset.
    assert rig.answer(c, c.call('reset', b'{oops'))['failure'].count('not JSON') == 1
    # (the SDK itself refuses an encoding the service does not declare)
    assert 'encoding' in rig.answer(c, c.call('reset', {}, encoding='cdr'))['failure'].lower()
    assert rig.answer(c, c.call('reset', {'now': True}))['success'] is False


def _step_received(rig, c, topics, n, chunk=50):
    """
    Step ``n`` ticks in chunks, each received on every topic before the next.

    The SDK drops what a slow client's queue cannot hold, so the test never runs further
    ahead of its client than one chunk.
    """
    node = rig.node
    while n > 0:
        k = min(chunk, n)
        node.step(k)
        n -= k
        last = node.stamp_ns(node.tick_count)
        rig.wait(c, lambda: all(c.messages[t] and c.messages[t][-1][0] == last
                                for t in topics), f'the sample of tick {node.tick_count}')


@pytest.fixture
def every_tick_rig():
    """Return a rig whose console sends every tick (foxglove.rate_hz = the sample rate)."""
    r = Rig('foxglove.rate_hz:=1000.0')
    yield r
    r.close()


def test_injected_sensor_fault_is_labelled_and_acts_on_the_sensor(every_tick_rig):
    rig = every_tick_rig
    node = rig.node
    topics = [f'{NS}/ground_truth/faults', f'{NS}/sensors/p_b', f'{NS}/ground_truth/p_b']
    samples = topics[1:]
    c = rig.client(subscribe=topics)
    assert f'{NS}/ground_truth/faults' in c.channels
    # The subscriptions are live once a sample reaches the client on both sensor topics.
    rig.wait(c, lambda: (node.step(1) or True) and all(c.messages[t] for t in samples),
             'the first samples on the subscribed topics')
    _step_received(rig, c, samples, 100)
    start = node.tick_count
    bias = 2.0e5
    answer = rig.answer(c, c.call('inject_fault', {
        'id': 'pb_bias', 'target': 'p_b', 'kind': 'bias', 'start': 0.05, 'duration': 0.5,
        'magnitude': bias}))
    t_on = start / node.config.sample_rate_hz + 0.05     # rig time of the onset
    assert answer['success'] is True and f'from t={t_on:.6f} s' in answer['message']
    onset = node.stamp_ns(start + 50)      # 0.05 s after the injection
    _step_received(rig, c, samples, 350)   # the fault acts from onset on
    last = node.stamp_ns(node.tick_count)
    labels = c.decoded(topics[0], 'diagnostic_msgs/msg/DiagnosticArray')
    states = [(t, s.name, s.level, s.message) for t, m in labels for s in m.status]
    assert any(name == 'pb_bias' and level == b'\x01' and msg == 'active'
               and t == onset for t, name, level, msg in states)
    sensed = dict(c.decoded(topics[1], 'sensor_msgs/msg/FluidPressure'))
    truth = dict(c.decoded(topics[2], 'sensor_msgs/msg/FluidPressure'))
    before = [sensed[t].fluid_pressure - truth[t].fluid_pressure for t in sensed
              if t < onset and t in truth]
    during = [sensed[t].fluid_pressure - truth[t].fluid_pressure for t in sensed
              if t >= onset + 10_000_000 and t in truth]
    assert len(before) >= 100 and len(during) >= 250
    # sensed - truth is the sensor's white noise (sigma 15 250 Pa) plus the bias: each mean
    # lies within 5 standard errors of 0 and of the bias (quantisation is far smaller).
    sigma = node.config.sensors['p_b'].noise_sigma
    assert abs(sum(before) / len(before)) < 5 * sigma / len(before) ** 0.5
    assert abs(sum(during) / len(during) - bias) < 5 * sigma / len(during) ** 0.5
    # clear_faults ends it now: the label turns inactive, the sensor is healthy again.
    answer = rig.answer(c, c.call('clear_faults', {}))
    assert answer['success'] is True and 'pb_bias' in answer['message']
    node.step(100)
    rig.wait(c, lambda: any(s.name == 'pb_bias' and s.message == 'inactive' and t > last
                            for t, m in c.decoded(topics[0],
                                                  'diagnostic_msgs/msg/DiagnosticArray')
                            for s in m.status), 'the inactive label')


@pytest.mark.parametrize('fault, field', [
    ({'id': 'x', 'target': 'p_b', 'kind': 'bias', 'start': 0}, 'faults[x].magnitude'),
    ({'id': 'x', 'target': 'p_b', 'kind': 'bias', 'start': -1, 'magnitude': 1},
     'faults[x].start'),
    ({'id': 'x', 'target': 'nowhere', 'kind': 'bias', 'start': 0, 'magnitude': 1},
     'faults[x].target'),
    ({'id': 'x', 'target': 'p_b', 'kind': 'bias', 'start': 0, 'magnitude': 1e400},
     'faults[x].magnitude'),
    ({'id': 'x', 'target': 'p_b', 'kind': 'bias', 'start': 0, 'magnitude': 1, 'x': 1},
     'faults[x]: unknown field'),
    ({'id': '1x', 'target': 'p_b', 'kind': 'bias', 'start': 0, 'magnitude': 1},
     'inject_fault[0].id')])
def test_invalid_fault_is_refused_naming_the_field(rig, fault, field):
    c = rig.client()
    answer = rig.answer(c, c.call('inject_fault', fault))
    assert answer['success'] is False and field in answer['message'], answer
    assert rig.node.emulator.injected_faults == ()


def test_wall_clock_rig_reports_live_playback_and_refuses_step(rig):
    c = rig.client()
    rig.node.step(10)
    c.control(PAUSE, request_id='p')
    rig.wait(c, lambda: c.playback, 'the playback state')
    state = c.playback[-1]
    assert state['status'] == PLAY and state['request_id'] == 'p'    # live: still playing
    assert state['time'] == rig.node.stamp_ns(10)
    # the status message is a frame of its own: it may arrive after the playback state
    rig.wait(c, lambda: any('live' in s['message'] for s in c.statuses), "the 'live' status")
    answer = rig.answer(c, c.call('step', {}))
    assert answer['success'] is False and 'not in lockstep mode' in answer['message']


def test_lockstep_rig_plays_pauses_steps_and_seeks():
    r = Rig('lockstep:=true')
    try:
        node = r.node
        node.start()                       # lockstep: waits for step calls (no barrier)
        c = r.client()
        c.control(PLAY, speed=20.0, request_id='play')
        r.wait(c, lambda: node.tick_count >= 200, 'ticks at 20x')
        assert c.playback[-1]['status'] == PLAY and c.playback[-1]['request_id'] == 'play'
        c.control(PAUSE, request_id='pause')
        r.wait(c, lambda: c.playback and c.playback[-1]['request_id'] == 'pause', 'the pause')
        held = node.tick_count
        assert c.playback[-1]['status'] == PAUSE
        assert c.playback[-1]['time'] == node.stamp_ns(held)
        for _ in range(50):                # the executor runs: nothing advances while held
            r.spin()
        assert node.tick_count == held
        answer = r.answer(c, c.call('step', {'ticks': 5}))
        assert answer['success'] is True and node.tick_count == held + 5
        assert f'to tick {held + 5}' in answer['message']
        answer = r.answer(c, c.call('step', {}))            # lockstep.steps_per_call = 1
        assert node.tick_count == held + 6
        target = node.stamp_ns(held + 16)
        c.control(PAUSE, seek_ns=target, request_id='seek')
        r.wait(c, lambda: c.playback[-1]['request_id'] == 'seek', 'the seek')
        assert node.tick_count == held + 16 and c.playback[-1]['did_seek']
        c.control(PAUSE, seek_ns=0, request_id='back')
        r.wait(c, lambda: c.playback[-1]['request_id'] == 'back', 'the refused seek')
        assert node.tick_count == held + 16
        assert 'cannot go back in time' in c.statuses[-1]['message']
        assert r.answer(c, c.call('step', {'ticks': 0}))['success'] is False
    finally:
        r.close()


def test_lifecycle_cleanup_stops_the_server_and_configure_serves_again():
    r = Rig(cls=HydroRigLifecycleNode)
    try:
        node = r.node
        assert not listening(r.port)       # unconfigured: no server
        for _ in range(2):
            node.trigger_configure()
            assert listening(r.port)
            c = r.client()                 # the console answers after each configure
            assert r.answer(c, c.call('reset', {}))['success'] is True
            c.close()
            r.clients.remove(c)
            node.trigger_cleanup()
            assert not listening(r.port)   # cleanup freed the port
        # A cleanup while clients' requests wait for the executor (this thread, not spinning):
        # it completes and frees the port (the waiting requests are refused, not awaited).
        node.trigger_configure()
        c = r.client()
        for i in range(5):
            c.send({'op': 'getParameters', 'parameterNames': [], 'id': f'pending{i}'})
        c.call('reset', {})
        node.trigger_cleanup()
        assert not listening(r.port)
        node.trigger_configure()
        node.trigger_shutdown()
        assert not listening(r.port)
    finally:
        r.close()


def test_twenty_thousand_invalid_client_messages_log_a_few_lines(rig, capfd):
    c = rig.client()
    channel = c.advertise('prv/command', 'json')
    before = rig.node.command_counts['prv']['refused']
    frames = [b'\x01' + struct.pack('<I', channel) + b'{broken'] * 10_000
    frames += [b'\x01' + struct.pack('<I', 999) + b'{}'] * 5_000      # unknown channel
    frames += ['{"op": "nonsense"}'] * 5_000                           # SDK: invalid message
    t0 = _now()

    async def flood(batch):
        for frame in batch:
            await c._ws.send(frame)
    # In batches, each closed by a request the console answers: a client that writes faster
    # than the server reads gets its connection reset by the SDK (its queue is bounded).
    for i in range(0, len(frames), 500):
        asyncio.run_coroutine_threadsafe(flood(frames[i:i + 500]), c._loop).result(120)
        rid = f'flood{i}'
        c.send({'op': 'getParameters', 'parameterNames': ['seed'], 'id': rid})
        rig.wait(c, lambda: c.params_with_id(rid) is not None, 'the console to keep up',
                 timeout=120)
    rig.wait(c, lambda: rig.node.command_counts['prv']['refused'] == before + 10_000,
             'the refusals counted', timeout=120)
    elapsed = _now() - t0
    lines = [ln for ln in capfd.readouterr().err.splitlines()
             if 'Foxglove' in ln or 'prv/command' in ln]
    # One line a second per source (refusals, console, SDK): a bound, not a timing figure.
    assert 1 <= len(lines) <= 3 * (elapsed + 2), lines[:10]


def _now():
    import time
    return time.monotonic()


def test_client_commands_pass_the_lockstep_barrier():
    r = Rig('lockstep:=true', 'lockstep.wait_for:=[prv/command]')
    try:
        node = r.node
        node.start()
        c = r.client()
        channel = c.advertise('prv/command', 'json')
        for i in range(1, 7):              # one client message per tick, as a controller
            c.publish(channel, json.dumps({'data': 1.0e5 * i}).encode())
            r.wait(c, lambda i=i: node.command('prv') == 1.0e5 * i or
                   node.emulator.prv_setpoint == 1.0e5 * i, f'command {i} handled')
        r.wait(c, lambda: node.tick_count >= 5, 'the barrier advanced by client commands')
        assert node.tick_count <= 6                 # never more ticks than messages
    finally:
        r.close()


def test_a_host_that_is_not_loopback_needs_allow_remote():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        args = ['--ros-args', '-p', f'foxglove.port:={free_port()}',
                '-p', 'foxglove.host:=0.0.0.0']
        with pytest.raises(ParameterError, match=r"^foxglove\.host: '0\.0\.0\.0' is not a "
                                                 r'loopback address.*allow_remote'):
            HydroRigNode(context=ctx, cli_args=args)
        node = HydroRigNode(context=ctx, cli_args=args + ['-p', 'foxglove.allow_remote:=true'])
        try:
            assert node.config.foxglove_host == '0.0.0.0'
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
