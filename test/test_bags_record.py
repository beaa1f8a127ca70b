"""
Live recording from the rig node running as a separate process.

The node (``python -m hydro_rig_sim.ros.app``) runs the paper scenario with publish_clock and
real_time_factor 1; conftest gives this session its own ROS_DOMAIN_ID on loopback. Waiting is
always "until a condition holds, with a timeout", never a fixed sleep.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from hydro_rig_sim.bags.offline import write_offline_bag
from hydro_rig_sim.bags.recorder import Recorder
from hydro_rig_sim.interface.topics import TOPICS
from hydro_rig_sim.rosbag.recovery import read_mcap_messages, recover_bag
from hydro_rig_sim.rosbag.writer import canonical_cdr
from hydro_rig_sim.testing.process import stop_process
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64
from waiting import wait_until
import yaml

TS = get_typestore(Stores.ROS2_JAZZY)
SEED = 5
PERIOD_NS = 1_000_000
STAMPED = ('sensor_msgs/msg/FluidPressure', 'sensor_msgs/msg/JointState')
ALL_PUBLISHED = {'/' + t.name.lstrip('/'): t.type for t in TOPICS
                 if t.direction == 'pub' and t.group != 'faults'}   # faults: only with faults
FLOAT64_TRUTH = [t for t, msgtype in ALL_PUBLISHED.items()
                 if t.startswith('/ground_truth/') and msgtype == 'std_msgs/msg/Float64']


def wait_for(cond, timeout, what):
    wait_until(cond, what, timeout)


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    log = tmp_path_factory.mktemp('node') / 'node.log'
    with open(log, 'wb') as out:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
             '-p', 'publish_clock:=true', '-p', 'real_time_factor:=1.0',
             '-p', 'scenario:=paper', '-p', f'seed:={SEED}'],
            stdout=out, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: b'ready' in log.read_bytes() or proc.poll() is not None, 60,
                 'the rig node to start')
        assert proc.poll() is None, log.read_text()
        yield proc
    finally:
        stop_process(proc, signal.SIGINT, timeout=10)


def _read(path):
    """{topic: [(bag_time, raw)]} and connections, via rosbags."""
    out = {}
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, bytes(raw)))
    return out, conns


def _stamp(msgtype, raw):
    msg = TS.deserialize_cdr(raw, msgtype)
    if msgtype == 'rosgraph_msgs/msg/Clock':
        return msg.clock.sec * 10**9 + msg.clock.nanosec
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


@pytest.fixture(scope='module')
def live_bag(node, tmp_path_factory):
    out = tmp_path_factory.mktemp('live') / 'live_sim'
    environ = dict(os.environ)
    rec = Recorder(out, duration=2.0, wait=30.0, use_sim_time=True, progress=None)
    result = rec.run()
    # its Fast DDS profile is selected for its own participant only: a process started from
    # here later must not inherit it as the user's own
    assert dict(os.environ) == environ
    return out, result


@pytest.fixture(scope='module')
def offline_bag(live_bag, tmp_path_factory):
    """Return the offline bag of the live run's scenario and seed, to past its last sample."""
    path, _ = live_bag
    msgs, conns = _read(path)
    last = max(_stamp(conns[t].msgtype, raw) for t, v in msgs.items()
               if t.startswith('/ground_truth/') and conns[t].msgtype in STAMPED for _, raw in v)
    # 0.1 s more: a Float64 topic's subscription, read after a stamped one at the stop, may
    # hold a later tick
    out = tmp_path_factory.mktemp('offline') / 'offline'
    return write_offline_bag(out, 'paper', duration=last / 1e9 + 0.1, seed=SEED,
                             clock=False).path


def _consecutive_in(live, offline):
    """Tell whether the messages ``live`` are one run of consecutive messages of ``offline``."""
    starts = [i for i, raw in enumerate(offline) if raw == live[0]]
    return any(offline[i:i + len(live)] == live for i in starts)


def test_records_every_topic_of_the_node(live_bag):
    path, result = live_bag
    assert result.stopped_by == 'duration'
    msgs, conns = _read(path)
    assert {t: c.msgtype for t, c in conns.items()} == ALL_PUBLISHED
    for topic in ALL_PUBLISHED:
        if topic != '/diagnostics':
            assert len(msgs[topic]) > 1500, topic      # 2 s at 1 kHz, minus discovery skew
    assert 1 <= len(msgs['/diagnostics']) <= 3


def test_nothing_lost_and_bag_time_is_sim_time(live_bag, offline_bag):
    path, _ = live_bag
    msgs, conns = _read(path)
    for topic, items in msgs.items():
        msgtype = conns[topic].msgtype
        if msgtype not in STAMPED and msgtype != 'rosgraph_msgs/msg/Clock':
            continue
        stamps = [_stamp(msgtype, raw) for _, raw in items]
        # every published sample between the first and the last one is there, in order
        assert stamps == list(range(stamps[0], stamps[-1] + 1, PERIOD_NS)), topic
        # bag time = the recorder's /clock time at reception: simulation time (seconds from
        # 0, not the wall clock's epoch), never decreasing. How far it trails the stamp is a
        # latency figure, left to the benchmarks.
        times = [t for t, _ in items]
        assert times == sorted(times) and times[-1] < 3600 * 10**9, topic
    # Float64 topics have no stamp, their values tell the tick: each ground-truth one holds a
    # run of consecutive samples of the offline run of the same seed. (Counting them against
    # a stamped topic of the group cannot show this: the recorder, started after the rig,
    # gets each topic from the moment its own subscription matched, and on a loaded machine
    # /ground_truth/q_a matched 147 ms before /ground_truth/p_a.)
    omsgs, _ = _read(offline_bag)
    for topic in FLOAT64_TRUTH:
        assert _consecutive_in([raw for _, raw in msgs[topic]],
                               [raw for _, raw in omsgs[topic]]), topic


def test_metadata_qos_hashes_and_mcap_schemas(live_bag):
    path, _ = live_bag
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [f'{path.name}_0.mcap']
    assert info['custom_data']['hydro_rig_sim.clock'] == 'sim'
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert meta['type_description_hash'] == TS.hash_rihs01(meta['type'])
        (qos,) = meta['offered_qos_profiles']          # one publisher: the node
        assert qos['reliability'] == 'reliable' and qos['durability'] == 'volatile'
        assert qos['liveliness'] == 'automatic'
    with open(path / f'{path.name}_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    assert {s.name for s in summary.schemas.values()} == set(ALL_PUBLISHED.values())
    assert all(s.encoding == 'ros2msg' and s.data for s in summary.schemas.values())
    assert sum(summary.statistics.channel_message_counts.values()) == info['message_count']
    for ch in summary.channels.values():
        assert 'offered_qos_profiles' in ch.metadata and ch.metadata['topic_type_hash']


def test_live_ground_truth_equals_offline_sample_for_sample(live_bag, offline_bag):
    """
    Check that the offline writer reproduces every recorded ground-truth message.

    Same scenario, seed and parameters; stamped messages are matched by stamp, Float64 ones
    as the same run of values.
    """
    path, _ = live_bag
    msgs, conns = _read(path)
    gt = {t: v for t, v in msgs.items() if t.startswith('/ground_truth/')}
    omsgs, oconns = _read(offline_bag)
    compared = 0
    for topic, items in gt.items():
        msgtype = conns[topic].msgtype
        if msgtype in STAMPED:
            offline = {_stamp(msgtype, raw): raw for _, raw in omsgs[topic]}
            for _, raw in items:
                assert canonical_cdr(msgtype, raw) == offline[_stamp(msgtype, raw)], topic
                compared += 1
        else:
            live = [raw for _, raw in items]
            assert _consecutive_in(live, [raw for _, raw in omsgs[topic]]), topic
            compared += len(live)
    assert compared > 6 * 1500

    def topic_meta(bag):
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        return {t['topic_metadata']['name']: t['topic_metadata']
                for t in info['topics_with_message_count']}

    live_meta, off_meta = topic_meta(path), topic_meta(offline_bag)
    for topic in off_meta:      # same types, hashes and offered QoS as the live recording
        for key in ('type', 'type_description_hash', 'offered_qos_profiles'):
            assert off_meta[topic][key] == live_meta[topic][key], (topic, key)


def test_selected_topics_receive_time(node, tmp_path):
    before = time.time_ns()
    res = Recorder(tmp_path / 'sel', ['sensors/p_a', '/clock'], duration=1.0, wait=30.0,
                   progress=None).run()
    after = time.time_ns()
    assert set(res.counts) == {'/sensors/p_a', '/clock'}
    msgs, _ = _read(tmp_path / 'sel')
    times = [t for t, _ in msgs['/sensors/p_a']]
    assert before <= times[0] <= times[-1] <= after        # receive time, system clock
    stamps = [_stamp('sensor_msgs/msg/FluidPressure', raw) for _, raw in msgs['/sensors/p_a']]
    assert stamps == list(range(stamps[0], stamps[-1] + 1, PERIOD_NS))


def _record_cmd(out, *extra):
    return [sys.executable, '-m', 'hydro_rig_sim.bags', 'record', '--out', str(out),
            '--wait', '30', *extra]


def _storage(out: Path) -> Path:
    return out / f'{out.name}_0.mcap'


def _size(path: Path) -> int:
    return path.stat().st_size if path.exists() else 0


def _record_until_signal(out, sig, started, what, *extra):
    """
    Run ``hydro_rig record`` until ``started()``, then send ``sig``: it must end cleanly.

    Return its (stdout, stderr); the exit code 0 and 'stopped by signal' are checked here.
    """
    proc = subprocess.Popen(_record_cmd(out, *extra), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        wait_for(lambda: started() or proc.poll() is not None, 60, what)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr.decode()
    assert b'stopped by signal' in stdout
    return stdout, stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_finishes_the_bag(node, tmp_path, sig):
    out = tmp_path / 'sig'
    # the first chunk reaches the file after about one second of recording
    _, stderr = _record_until_signal(out, sig, lambda: _size(_storage(out)) > 50_000,
                                     'the recorder to write its first chunk')
    assert b'recorded' in stderr                      # final progress line
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    msgs, _ = _read(out)
    assert sum(len(v) for v in msgs.values()) == info['message_count'] > 1000
    with open(_storage(out), 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == info['message_count']


def test_sigkill_leaves_readable_mcap_and_recover(node, tmp_path):
    out = tmp_path / 'killed'
    proc = subprocess.Popen(_record_cmd(out, '--quiet'), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        seen = [0]

        def messages_on_disk():
            # More than 1000 messages readable: at least one closed chunk (the file grows by
            # its header, schemas and channels first, so a size change alone is not a chunk).
            size = _size(_storage(out))
            if proc.poll() is not None or size == seen[0]:
                return proc.poll() is not None
            seen[0] = size
            return sum(1 for _ in read_mcap_messages(_storage(out))) > 1000

        wait_for(messages_on_disk, 60, 'a closed chunk of over 1000 messages in the file')
        assert proc.poll() is None, proc.communicate()
        proc.kill()                                          # SIGKILL: no cleanup at all
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / 'metadata.yaml').exists()              # never passed off as complete
    items = list(read_mcap_messages(_storage(out)))          # mcap's reader, no summary needed
    assert len(items) > 1000
    by_topic = {}
    for schema, channel, message in items:
        assert schema is not None and schema.data            # definitions are in the file
        assert channel.metadata['offered_qos_profiles']
        by_topic.setdefault(channel.topic, []).append(message)
    for topic in ('/sensors/p_a', '/ground_truth/piston'):
        msgtype = ALL_PUBLISHED[topic]
        stamps = [_stamp(msgtype, m.data) for m in by_topic[topic]]
        assert stamps == list(range(stamps[0], stamps[-1] + 1, PERIOD_NS))
    counts = recover_bag(out)
    assert sum(counts.values()) == len(items)
    msgs, _ = _read(out)
    assert {t: len(v) for t, v in msgs.items()} == counts
    assert (out / f'{out.name}_0.mcap.crashed').exists()


def test_bad_input_one_line_and_nonzero(tmp_path):
    env = dict(os.environ)
    # a topic that never appears: nothing is created
    out = tmp_path / 'never'
    cmd = [sys.executable, '-m', 'hydro_rig_sim.bags', 'record', '--out', str(out),
           '--wait', '1', '/no_such_topic']
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode != 0
    assert r.stderr.strip().count('\n') == 0 and '/no_such_topic' in r.stderr
    assert not out.exists()
    # an existing output directory
    (tmp_path / 'exists').mkdir()
    r = subprocess.run(_record_cmd(tmp_path / 'exists'), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0 and 'exists already' in r.stderr
    assert r.stderr.strip().count('\n') == 0
    assert list((tmp_path / 'exists').iterdir()) == []
    # an unwritable place
    (tmp_path / 'file').write_text('x')
    r = subprocess.run(_record_cmd(tmp_path / 'file' / 'bag'), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0 and 'not a directory' in r.stderr
    # recover on a finished bag refuses
    write_offline_bag(tmp_path / 'done', 'paper', duration=0.01)
    r = subprocess.run([sys.executable, '-m', 'hydro_rig_sim.bags', 'record', '--recover',
                        str(tmp_path / 'done')], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and 'nothing to recover' in r.stderr


def test_command_topics_by_name_and_table_topics_before_any_publisher(node, tmp_path):
    """
    Check that named command topics are recorded, subscribed before their publisher exists.

    The controller's publisher appears only after the recorder started (the recorder knows
    prv/command from the table and does not wait for it); every command it publishes, acked
    by the recorder's reliable reader, is in the bag, in order.
    """
    started = threading.Event()
    rec = Recorder(tmp_path / 'cmd', ['prv/command', 'bdcv/command'], progress=None,
                   install_signal_handlers=False)
    rec.on_started = lambda _rec: started.set()
    result = {}
    thread = threading.Thread(target=lambda: result.update(done=rec.run()))
    thread.start()
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        assert started.wait(60), 'the recorder did not start'
        controller = rclpy.create_node('controller', context=context)
        pub = controller.create_publisher(Float64, 'prv/command', 10)
        # matched: the rig's subscription and the recorder's
        wait_for(lambda: pub.get_subscription_count() >= 2, 30, 'the recorder to match')
        values = [1e5 * k for k in range(1, 8)]
        for value in values:
            pub.publish(Float64(data=value))
        assert pub.wait_for_all_acked(Duration(seconds=30))
        controller.destroy_node()
    finally:
        rec.stop()
        thread.join(60)
        context.try_shutdown()
    assert result['done'].counts == {'/prv/command': len(values)}   # bdcv: no message
    msgs, conns = _read(tmp_path / 'cmd')
    assert conns['/prv/command'].msgtype == 'std_msgs/msg/Float64'
    assert [TS.deserialize_cdr(raw, 'std_msgs/msg/Float64').data
            for _, raw in msgs['/prv/command']] == values


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_before_the_rig_exists_finishes_an_empty_bag(tmp_path, sig):
    """Subscribed at start-up, the recorder waits for the rig; a signal then ends cleanly."""
    out = tmp_path / 'empty'
    # a table topic in a namespace without a rig (/clock and /diagnostics are global: another
    # test's node may publish them)
    stdout, _ = _record_until_signal(out, sig, out.exists, 'the recorder to start',
                                     '--namespace', '/no_rig_here', '--use-sim-time',
                                     'sensors/p_a', 'prv/command')
    assert b'0 messages' in stdout
    with Reader(out) as reader:
        assert reader.message_count == 0
