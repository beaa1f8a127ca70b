"""``hydro_rig plot``: bag or simulate CSV -> PNG with pressures [bar gauge] and flows [l/min]."""

import argparse
import shutil

from hydro_rig_sim.bags.offline import write_offline_bag
from hydro_rig_sim.bags.plot import load_bag, load_csv, plot_file
from hydro_rig_sim.cli.bags import add_plot_parser
from hydro_rig_sim.emulator import make_emulator
from hydro_rig_sim.errors import BagError
from hydro_rig_sim.rosbag.writer import BagWriter, TopicSpec
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('plot') / 'b'
    write_offline_bag(out, 'paper', duration=0.2, seed=2)
    return out


def test_bag_series_are_gauge_si_against_their_stamps(bag):
    data, ambient, label = load_bag(bag)
    assert ambient == 101325.0 and 'first stamp' in label
    assert set(data) == {(k, s) for k in ('sensors', 'ground_truth')
                         for s in ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b')}
    emu = make_emulator('paper', 2)
    truth = [emu.tick().truth for _ in range(200)]
    t, p_a = data[('ground_truth', 'p_a')]
    assert np.allclose(t, np.arange(200) * 1e-3)
    assert np.allclose(p_a, [tr['p_a'] for tr in truth], rtol=0, atol=1e-6)   # gauge Pa
    _, q_a = data[('ground_truth', 'q_a')]
    assert np.array_equal(q_a, [tr['q_a'] for tr in truth])


def _received_later(src, dst, start_ns=7 * 10**9, slowdown=1.3):
    """
    Copy bag ``src`` with bag times as a live recorder of a lockstep run would give them.

    Tick k's messages (stamp k*T) arrive in one burst at start + slowdown * k*T, in the
    node's publication order (/clock first), 1 us apart: bag time != stamp for every message.
    """
    with Reader(src) as reader:
        specs = [TopicSpec(c.topic, c.msgtype, tuple(c.ext.offered_qos_profiles))
                 for c in reader.connections]
        items = [(t, c.topic != '/clock', i, c.topic, bytes(raw))
                 for i, (c, t, raw) in enumerate(reader.messages())]
    items.sort()
    with BagWriter(dst, specs) as out:
        burst, n = None, 0
        for t, _, _, topic, raw in items:
            n = n + 1 if t == burst else 0
            burst = t
            out.write(topic, start_ns + round(slowdown * t) + 1000 * n, raw)
    return dst


def test_plot_places_messages_at_their_stamps_not_their_reception(bag, tmp_path):
    received = _received_later(bag, tmp_path / 'received')
    with Reader(received) as reader:                        # the bag times do differ
        times = [t for c, t, _ in reader.messages() if c.topic == '/ground_truth/p_a']
    assert times[-1] - times[0] > 1.25 * 0.199e9
    expected, _, _ = load_bag(bag)
    got, _, label = load_bag(received)
    assert 'first stamp' in label and set(got) == set(expected)
    for key, (t, values) in expected.items():
        assert np.array_equal(got[key][0], t), key          # flows too: at their tick
        assert np.array_equal(got[key][1], values), key
    assert np.allclose(got[('sensors', 'q_a')][0], np.arange(200) * 1e-3, rtol=0, atol=1e-12)


def test_plot_bag_and_csv(bag, tmp_path):
    from hydro_rig_sim.scenarios import load_scenario
    from hydro_rig_sim.simulation import simulate, write_csv

    out = plot_file(bag, tmp_path / 'bag.png')
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 20_000
    only = plot_file(bag, tmp_path / 'only.png', topics=['ground_truth/p_a', 'sensors/p_a'])
    assert only.stat().st_size > 10_000
    csv_path = tmp_path / 'sim.csv'
    write_csv(simulate(load_scenario('paper'), duration=0.2), str(csv_path))
    data = load_csv(csv_path)
    assert set(data) == {('ground_truth', s) for s in ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b')}
    png = plot_file(csv_path)                          # default: next to the CSV
    assert png == tmp_path / 'sim.png' and png.read_bytes()[:8] == PNG_MAGIC


def test_plot_cli_and_bad_input(bag, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_plot_parser(parser.add_subparsers(dest='command'))
    args = parser.parse_args(['plot', str(bag), '--out', str(tmp_path / 'c.png'),
                              '--topics', 'p_a', 'p_b'])
    assert args.func(args) == 0 and (tmp_path / 'c.png').exists()
    assert 'wrote' in capsys.readouterr().out
    with pytest.raises(BagError, match='no such file'):
        plot_file(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='metadata.yaml'):
        plot_file(tmp_path / 'empty')
    with pytest.raises(BagError, match='no pressure/flow topic'):
        plot_file(bag, topics=['/clock'])
    (tmp_path / 'bad.csv').write_text('a,b\n1,2\n')
    with pytest.raises(BagError, match='not a simulate CSV'):
        plot_file(tmp_path / 'bad.csv')
    with pytest.raises(BagError, match='folder does not exist'):
        plot_file(bag, tmp_path / 'nodir' / 'x.png')
    shutil.copytree(bag, tmp_path / 'bad_ambient')
    meta = tmp_path / 'bad_ambient' / 'metadata.yaml'
    meta.write_text(meta.read_text().replace("ambient_pressure_pa: '101325.0'",
                                             "ambient_pressure_pa: 'abc'"))
    with pytest.raises(BagError, match='bad_ambient: hydro_rig_sim.ambient_pressure_pa in '
                                       "metadata.yaml is 'abc', not a number"):
        plot_file(tmp_path / 'bad_ambient', tmp_path / 'd.png')
    assert plot_file(tmp_path / 'bad_ambient', tmp_path / 'd.png', ambient=1e5).exists()
