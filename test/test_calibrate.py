"""hydro_rig calibrate: parameter recovery from a bag, the recording's time base, bad input."""

import dataclasses
import math
import shutil

from hydro_rig_sim.bags import BagWriter, write_offline_bag
from hydro_rig_sim.calibration.fit import check_names
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.calibration.replay import Replayer
from hydro_rig_sim.cli import main
from hydro_rig_sim.cli.calibrate import parse_bdcv, parse_window
from hydro_rig_sim.errors import HydroRigError, ParameterError
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.parameter_files import load_parameters
from hydro_rig_sim.rosbag.writer import jazzy_typestore, TopicSpec
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import yaml

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
FLUID_PRESSURE = 'sensor_msgs/msg/FluidPressure'
AMBIENT_KEY = 'hydro_rig_sim.ambient_pressure_pa'    # doc/calibration.md


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Write the recovery bag (paper scenario, E_max x 0.5, lambda_A x 1.3, sensor noise on)."""
    root = tmp_path_factory.mktemp('calibrate')
    write_offline_bag(root / 'rig', 'paper', duration=1.15, seed=0, parameters=TRUTH)
    write_offline_bag(root / 'tiny', 'paper', duration=0.03, seed=0)
    return root


def run_cli(capsys, *argv):
    code = main(['calibrate', *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, needle):
    assert code == 2
    assert err.startswith('hydro_rig: error: ') and err.count('\n') == 1, err
    assert needle in err, err


def copy_bag(src, dst, *, bag_time=None, stamp_offset_ns=0, drop=(), extra=()):
    """
    Rewrite a bag with live-recording features.

    Bag time = bag_time(topic, stamp) (default: unchanged; None drops the message), header
    stamps shifted by stamp_offset_ns, the messages with index in drop of each pressure topic
    left out,
    extra = [(TopicSpec, [(bag_ns, msg)])] added.
    """
    from rosbags.rosbag2 import Reader

    ts = jazzy_typestore()
    with Reader(src) as reader, BagWriter(dst) as out:
        conns = [c for c in reader.connections if c.topic != '/clock']
        for c in conns:
            out.add_topic(TopicSpec(c.topic, c.msgtype))
        for spec, _ in extra:
            out.add_topic(spec)
        seen = {}
        for conn, bag_ns, raw in reader.messages(connections=conns):
            index = seen[conn.topic] = seen.get(conn.topic, -1) + 1
            data = raw
            if conn.msgtype == FLUID_PRESSURE and index in drop:
                continue
            if conn.msgtype in (FLUID_PRESSURE, 'sensor_msgs/msg/JointState'):
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec + stamp_offset_ns
                stamp = dataclasses.replace(msg.header.stamp, sec=ns // 10 ** 9,
                                            nanosec=ns % 10 ** 9)
                msg = dataclasses.replace(msg, header=dataclasses.replace(msg.header,
                                                                          stamp=stamp))
                data = bytes(ts.serialize_cdr(msg, conn.msgtype))
            when = bag_ns if bag_time is None else bag_time(conn.topic, bag_ns)
            if when is not None:            # None: the message was lost
                out.write(conn.topic, when, data)
        for spec, messages in extra:
            for bag_ns, msg in messages:
                out.write(spec.name, bag_ns, bytes(ts.serialize_cdr(msg, spec.msgtype)))


@pytest.mark.parametrize('seed', [0, 1])
def test_recovers_e_max_and_lambda_a_trusted_on_several_seeds(bags, capsys, tmp_path, seed):
    bag = bags / 'rig' if seed == 0 else bags / f'rig{seed}'
    if seed:
        write_offline_bag(bag, 'paper', duration=1.15, seed=seed, parameters=TRUTH)
    rec = load_recording(bag)
    # The window holds the first impact (the recorded piston reaches the cap inside it).
    out = tmp_path / 'fitted.yaml'
    code, text, err = run_cli(capsys, bag, '--fit', 'E_max,lambda_A',
                              '--window', '0.85:1.149', '--out', out)
    assert code == 0, text + err                  # trusted, from the defaults
    fitted = load_parameters(str(out))            # usable by --params ...
    for name, true in TRUTH.items():
        assert getattr(fitted, name) == pytest.approx(true, rel=0.02), text
    ros = yaml.safe_load(out.read_text())         # ... and a ROS 2 parameter file
    assert set(ros['/**']['ros__parameters']) == {'plant.E_max', 'plant.lambda_A'}
    assert 'not trusted' not in out.read_text()
    # The reported 1-sigma covers the actual error (within 3 sigma).
    for name, true in TRUTH.items():
        line = next(line for line in text.splitlines() if line.strip().startswith(name + ' ='))
        sigma = float(line.split('+-')[1].split()[0])
        assert abs(getattr(fitted, name) - true) < 3 * sigma, line
    assert 'x = L, v = 0 assumed' not in text     # the offline bag has ground_truth/piston
    assert rec.piston is not None and rec.piston[0] == pytest.approx(DEFAULTS.L, abs=1e-6)


def test_residual_falls_to_the_sensor_noise_with_the_true_parameters(bags):
    rec = load_recording(bags / 'rig')
    sim = Replayer(rec).simulate(DEFAULTS.replace(**TRUTH))
    sigma = 0.0025 * 61e5     # default pressure transmitter: 0.25 % of its 61 bar span
    before_impact = slice(100, 850)
    for sig in ('p_a', 'p_b'):
        err = sim[sig][before_impact] - rec.signals[sig][before_impact]
        assert abs(np.mean(err)) < 0.2 * sigma
        assert np.std(err) < 1.5 * sigma
    wrong = Replayer(rec).simulate(DEFAULTS)
    assert np.std(wrong['p_a'][850:] - rec.signals['p_a'][850:]) > 10 * sigma


def test_live_time_base_header_stamps_not_receive_time(bags, tmp_path):
    """A live recording: bag time = receive time (late, jittered), stamps = node clock, losses."""
    rng = np.random.default_rng(3)
    epoch = 1_765_000_000 * 10 ** 9
    jitter = {}

    def receive_time(topic, bag_ns):
        if bag_ns not in jitter:       # one tick's messages travel together: 0.3-0.7 ms late
            jitter[bag_ns] = int(rng.integers(300_000, 700_000))
        spread = int(rng.integers(0, 50_000))          # and a few tens of us apart
        return epoch + 5 * 10 ** 9 + bag_ns + jitter[bag_ns] + spread

    copy_bag(bags / 'rig', tmp_path / 'live', bag_time=receive_time, stamp_offset_ns=epoch,
             drop={500, 501, 777})
    offline, live = load_recording(bags / 'rig'), load_recording(tmp_path / 'live')
    assert live.n == offline.n and live.period == pytest.approx(1e-3)
    for sig in ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b'):
        same = np.isfinite(live.signals[sig])
        assert np.array_equal(live.signals[sig][same], offline.signals[sig][same]), sig
    assert np.isnan(live.signals['p_a'][[500, 501, 777]]).all()
    # Flows have no header: paired through receive order, none lost where p_a was.
    assert np.isfinite(live.signals['q_a']).all() and np.isfinite(live.signals['q_b']).all()


def test_output_keeps_the_starting_parameters(bags, capsys, tmp_path):
    start = tmp_path / 'start.yaml'
    start.write_text('m: 25.0\nc4: 650.0\n')
    out = tmp_path / 'fitted.yaml'
    code, text, err = run_cli(capsys, bags / 'tiny', '--fit', 'c4', '--params', start,
                              '--out', out)
    # 30 samples of a piston at rest cannot identify the viscous friction: not trusted, and
    # the file is still written, headed so.
    assert code == 3, text + err
    assert out.read_text().startswith('# not trusted: ')
    assert any(line.startswith('NOT TRUSTED: ') and 'identify c4' in line
               for line in text.splitlines()), text
    ros = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    assert set(ros) == {'plant.m', 'plant.c4'} and ros['plant.m'] == 25.0
    assert load_parameters(str(out)).m == 25.0


def test_recorded_bdcv_commands_drive_the_replay(tmp_path):
    write_offline_bag(tmp_path / 'rev', 'reversal', duration=1.5, seed=1)
    ts = jazzy_typestore()
    float64 = ts.types['std_msgs/msg/Float64']
    # The reversal scenario's BDCV profile as a controller would have published it.
    # The node computes tick k + 1 right after publishing tick k: a command received 0.5 ms
    # before 0.5 s is first used on (0.5, 0.501] s, where the emulator's scenario switches.
    commands = [(int(t * 1e9) - 5 * 10 ** 5, float64(data=u))
                for t, u in ((0.5, 0.0), (1.0, -1.0))]
    spec = TopicSpec('/bdcv/command', 'std_msgs/msg/Float64')
    copy_bag(tmp_path / 'rev', tmp_path / 'rev_cmd', extra=[(spec, commands)])
    with_cmd = load_recording(tmp_path / 'rev_cmd')
    assert with_cmd.bdcv[[0, 498, 499, 998, 999, 1400]].tolist() == [1, 1, 0, 0, -1, -1]
    sigma = 0.0025 * 61e5
    sim = Replayer(with_cmd).simulate(DEFAULTS)
    # The pressures trapped while the BDCV is shut depend sensitively on the instant and
    # state of the closing (a few sigma of residual from the supply's noise alone).
    followed = np.std(sim['p_a'] - with_cmd.signals['p_a'])
    assert followed < 6 * sigma
    without = load_recording(tmp_path / 'rev')     # --bdcv 1 throughout: the stroke goes on
    sim = Replayer(without).simulate(DEFAULTS)
    missed = np.std(sim['p_a'] - without.signals['p_a'])
    assert missed > 10 * sigma and missed > 3 * followed


def test_bad_input_is_one_line(bags, capsys, tmp_path):
    bag = bags / 'tiny'
    out = tmp_path / 'o.yaml'
    code, _, err = run_cli(capsys, bag, '--fit', 'E_maxx', '--out', out)
    assert_one_line_error(code, err, 'E_maxx: unknown parameter')
    code, _, err = run_cli(capsys, bag, '--fit', 'E_max', '--window', '0.01:9', '--out', out)
    assert_one_line_error(code, err, 'outside the bag')
    code, _, err = run_cli(capsys, bag, '--fit', 'E_max', '--bdcv', '2', '--out', out)
    assert_one_line_error(code, err, '--bdcv 2')
    code, _, err = run_cli(capsys, bag, '--fit', 'E_max', '--out', tmp_path / 'no' / 'o.yaml')
    assert_one_line_error(code, err, 'folder does not exist')
    code, _, err = run_cli(capsys, tmp_path, '--fit', 'E_max', '--out', out)
    assert_one_line_error(code, err, 'no metadata.yaml')
    code, _, err = run_cli(capsys, tmp_path / 'nothing', '--fit', 'E_max', '--out', out)
    assert_one_line_error(code, err, 'no such file')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'metadata.yaml').write_text('not: [a bag')
    code, _, err = run_cli(capsys, tmp_path / 'junk', '--fit', 'E_max', '--out', out)
    assert_one_line_error(code, err, 'cannot read bag')
    # A bag without sensors/p_prv.
    ts = jazzy_typestore()
    msg = ts.types[FLUID_PRESSURE](header=ts.types['std_msgs/msg/Header'](
        stamp=ts.types['builtin_interfaces/msg/Time'](sec=0, nanosec=10 ** 6), frame_id='p_a'),
        fluid_pressure=2e5, variance=0.0)
    with BagWriter(tmp_path / 'pa_only', [TopicSpec('/sensors/p_a', FLUID_PRESSURE)]) as w:
        w.write('/sensors/p_a', 10 ** 6, bytes(ts.serialize_cdr(msg, FLUID_PRESSURE)))
    code, _, err = run_cli(capsys, tmp_path / 'pa_only', '--fit', 'E_max', '--out', out)
    assert_one_line_error(code, err, 'no topic sensors/p_b in the bag')
    assert not out.exists()


def with_ambient(src, dst, value):
    """Copy the bag ``src`` to ``dst`` with the ambient pressure ``value`` (None: no such key)."""
    shutil.copytree(src, dst)
    meta = dst / 'metadata.yaml'
    doc = yaml.safe_load(meta.read_text())
    custom = doc['rosbag2_bagfile_information']['custom_data']
    if value is None:
        del custom[AMBIENT_KEY]
    else:
        custom[AMBIENT_KEY] = value
    meta.write_text(yaml.safe_dump(doc))
    return dst


@pytest.mark.parametrize('value', ['abc', '', 'nan', '1e5 Pa'])
def test_a_malformed_ambient_pressure_is_refused(bags, capsys, tmp_path, value):
    """Gauge pressures from a wrong ambient would be off throughout: exit 2, one line, no file."""
    bag = with_ambient(bags / 'tiny', tmp_path / 'bad_ambient', value)
    out = tmp_path / 'o.yaml'
    code, _, err = run_cli(capsys, bag, '--fit', 'c4', '--out', out)
    assert_one_line_error(code, err, f'{bag}: {AMBIENT_KEY} in metadata.yaml is {value!r}')
    assert not out.exists()


def test_the_ambient_pressure_makes_the_pressures_gauge(bags, tmp_path):
    """The bag's ambient is subtracted from its absolute pressures; without one, 101325 Pa."""
    written = load_recording(bags / 'tiny')             # written at 101325 Pa
    missing = load_recording(with_ambient(bags / 'tiny', tmp_path / 'none', None))
    lower = load_recording(with_ambient(bags / 'tiny', tmp_path / 'lower', '95000.0'))
    assert written.ambient == missing.ambient == 101325.0 and lower.ambient == 95000.0
    for sig in ('p_a', 'p_b', 'p_prv'):
        assert np.array_equal(missing.signals[sig], written.signals[sig], equal_nan=True)
        assert np.allclose(lower.signals[sig], written.signals[sig] + 6325.0, rtol=0,
                           atol=1e-6, equal_nan=True)
    assert np.array_equal(lower.signals['q_a'], written.signals['q_a'], equal_nan=True)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.text(max_size=12), duration=st.floats(0.002, 10.0))
def test_fuzz_argument_parsers(text, duration):
    """Any text: a valid value or a one-line ParameterError, never anything else."""
    period = 1e-3
    for parse in (lambda: parse_window(text, duration, period), lambda: parse_bdcv(text),
                  lambda: check_names(text.split(','))):
        try:
            value = parse()
        except ParameterError as err:
            assert '\n' not in str(err)
            continue
        if isinstance(value, float):
            assert -1.0 <= value <= 1.0 and math.isfinite(value)
    try:
        k0, k1 = parse_window(text, duration, period)
    except ParameterError:
        return
    assert 0 <= k0 < k1 <= round(duration / period)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(fit=st.sampled_from(['E_max', 'lambda_A,c4', 'm', 'nope', 'E_max,E_max', '', 'dt']),
       window=st.one_of(st.none(), st.text(alphabet='0123456789.:-e', max_size=8)),
       bdcv=st.sampled_from(['1', '-1', '0.5', 'nan', 'x', '3']))
def test_fuzz_cli_on_a_tiny_bag(bags, tmp_path_factory, capsys, fit, window, bdcv):
    """The whole command on a 30-sample bag: exit 0, or exit 2 with one line, no traceback."""
    capsys.readouterr()
    out = tmp_path_factory.mktemp('fuzz') / 'o.yaml'
    argv = [bags / 'tiny', '--fit', fit, '--bdcv', bdcv, '--out', out]
    if window is not None:
        argv += ['--window', window]
    try:
        code, text, err = run_cli(capsys, *argv)
    except SystemExit as exc:     # argparse: a window starting with '-' reads as an option
        assert exc.code == 2
        return
    except HydroRigError as exc:  # pragma: no cover - main() must turn these into exit 2
        raise AssertionError(f'escaped: {exc}') from None
    if code in (0, 3):       # trusted, or not trusted with the file headed so
        assert load_parameters(str(out)) is not None and 'fitted' in text
        assert out.read_text().startswith('# not trusted: ') == (code == 3)
    else:
        assert_one_line_error(code, err, '')
