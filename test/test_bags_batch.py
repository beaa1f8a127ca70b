"""
Batch path of the offline bag writer against the tick path, and three independent readers.

The tick path (the emulator's tick loop, rosbags' Writer.write message by message) is the
reference: the batch path must give the same messages, the same MCAP file byte for byte and
the same metadata.yaml. Read back with rosbags, the ``mcap`` library and the Foxglove
app's reader ``@mcap/core`` (node, installed by ``make venv`` into .venv/mcap-js).
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

from hydro_rig_sim.bags.offline import write_offline_bag
from hydro_rig_sim.emulator import make_emulator
from hydro_rig_sim.errors import BagError
from hydro_rig_sim.sensors import default_sensor_parameters
from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)
ROOT = Path(__file__).resolve().parents[1]
NODE_MODULES = Path(sys.prefix) / 'mcap-js' / 'node_modules'


def _pair(tmp_path, name='case', **kwargs):
    out = {}
    for method in ('tick', 'batch'):
        path = tmp_path / method / name
        res = write_offline_bag(path, method=method, **kwargs)
        assert res.method == method
        out[method] = (path, res)
    return out


def _messages(path):
    with Reader(path) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


@pytest.fixture(scope='module')
def paper(tmp_path_factory):
    # 1.6 s: two chunks (the first one closed at 1 MiB), impact included.
    return _pair(tmp_path_factory.mktemp('batch'), emulator_factory_or_scenario='paper',
                 duration=1.6, seed=11)


def test_batch_bag_is_byte_identical_to_tick_bag(paper):
    (tick, _), (batch, _) = paper['tick'], paper['batch']
    for name in ('case_0.mcap', 'metadata.yaml'):
        assert (batch / name).read_bytes() == (tick / name).read_bytes(), name


def test_batch_equals_tick_message_for_message(paper):
    (tick, rt), (batch, rb) = paper['tick'], paper['batch']
    a, b = _messages(tick), _messages(batch)
    assert len(a) == len(b) == 1600 * 12 and rt.counts == rb.counts
    for (topic_a, t_a, d_a), (topic_b, t_b, d_b) in zip(a, b):
        assert (topic_a, t_a, d_a) == (topic_b, t_b, d_b)
    # and the decoded values are what the serializer of the node would write
    with Reader(batch) as reader:
        conn = next(c for c in reader.connections if c.topic == '/ground_truth/piston')
        for _c, t, data in reader.messages(connections=[conn]):
            msg = TS.deserialize_cdr(data, conn.msgtype)
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
            assert 0.0 <= msg.position[0] <= 0.2


def test_decimated_sensors_namespace_no_clock(tmp_path):
    sensors = dict(default_sensor_parameters())
    sensors['p_a'] = sensors['p_a'].replace(decimation=3)
    sensors['q_b'] = sensors['q_b'].replace(decimation=7)
    pair = _pair(tmp_path, emulator_factory_or_scenario='reversal', duration=0.4, seed=3,
                 sensor_parameters=sensors, namespace='/rig2', clock=False)
    (tick, rt), (batch, rb) = pair['tick'], pair['batch']
    assert (batch / 'case_0.mcap').read_bytes() == (tick / 'case_0.mcap').read_bytes()
    assert rb.counts['/rig2/sensors/p_a'] == 400 // 3 and rb.counts['/rig2/sensors/q_b'] == 57
    assert '/clock' not in rb.counts and rb.counts == rt.counts


def test_auto_chooses_batch_and_falls_back_to_ticks(tmp_path):
    assert write_offline_bag(tmp_path / 'a', 'paper', 0.05).method == 'batch'
    res = write_offline_bag(tmp_path / 'b', 'paper', 1.05, diagnostics=True)
    assert res.method == 'tick' and res.counts['/diagnostics'] == 1
    emu = make_emulator('paper')
    emu.tick()                                   # not fresh any more
    assert write_offline_bag(tmp_path / 'c', emu, 0.05).method == 'tick'
    with pytest.raises(BagError, match='batch path not possible: diagnostics'):
        write_offline_bag(tmp_path / 'd', 'paper', 0.05, diagnostics=True, method='batch')
    with pytest.raises(BagError, match='method: must be'):
        write_offline_bag(tmp_path / 'e', 'paper', 0.05, method='fast')


def _js_hash(data, h=7):
    for byte in data:
        h = (h * 31 + byte) & 0xFFFFFFFF
    return h


def read_with_mcap_js(path):
    """
    Read an MCAP file with @mcap/core (the Foxglove app's reader): test/js/read_mcap.js.

    Return its JSON: per reader ('indexed', 'stream') and topic the count, first and last log
    time and the _js_hash of the message bytes; 'done' and the summary's 'statistics'.
    """
    node = shutil.which('node')
    assert node, 'node (Node.js) is needed for the @mcap/core check'
    assert NODE_MODULES.is_dir(), f'{NODE_MODULES} missing: run make venv (npm ci)'
    env = dict(os.environ, NODE_PATH=str(NODE_MODULES))
    proc = subprocess.run([node, str(ROOT / 'test' / 'js' / 'read_mcap.js'), str(path)],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _python_mcap_summary(path):
    out = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)      # seeking reader: summary + indexes
        stats = reader.get_summary().statistics
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            t = out.setdefault(channel.topic, {'count': 0, 'first': None, 'last': None,
                                               'data': []})
            t['count'] += 1
            t['first'] = t['first'] or str(message.log_time)
            t['last'] = str(message.log_time)
            t['data'].append(message.data)
    return out, stats


def test_mcap_library_reads_batch_bag(paper):
    batch, res = paper['batch']
    topics, stats = _python_mcap_summary(batch / 'case_0.mcap')
    assert {k: v['count'] for k, v in topics.items()} == res.counts
    assert stats.message_count == res.messages and stats.chunk_count == 2
    assert topics['/clock']['first'] == '1000000' and topics['/clock']['last'] == '1600000000'


def test_foxglove_mcap_core_reads_batch_bag(paper):
    """@mcap/core's indexed and streaming readers agree with the mcap library, CRCs checked."""
    batch, res = paper['batch']
    js = read_with_mcap_js(batch / 'case_0.mcap')
    py, _stats = _python_mcap_summary(batch / 'case_0.mcap')
    assert js['done'] and js['statistics']['messageCount'] == str(res.messages)
    for reader in ('indexed', 'stream'):
        assert set(js[reader]) == set(py)
        for topic, t in py.items():
            hashed = 7
            for data in t['data']:
                hashed = _js_hash(data, hashed)
            assert js[reader][topic] == {'count': t['count'], 'first': t['first'],
                                         'last': t['last'], 'hash': hashed}, (reader, topic)


def test_batch_bag_values_are_the_emulator_ticks(tmp_path):
    """Independent of both writers: decode the batch bag, compare with RigEmulator.tick()."""
    path = tmp_path / 'v'
    write_offline_bag(path, 'paper', 0.2, seed=4)
    emu = make_emulator('paper', 4)
    truth = np.array([[s.truth['p_a'], s.sensors['q_a']] for s in
                      (emu.tick() for _ in range(200))])
    with Reader(path) as reader:
        got = {}
        for conn, _t, data in reader.messages():
            msg = TS.deserialize_cdr(data, conn.msgtype)
            value = msg.fluid_pressure if hasattr(msg, 'fluid_pressure') else getattr(
                msg, 'data', None)
            got.setdefault(conn.topic, []).append(value)
    assert np.array_equal(np.array(got['/ground_truth/p_a']), truth[:, 0] + 101325.0)
    assert np.array_equal(np.array(got['/sensors/q_a']), truth[:, 1])
