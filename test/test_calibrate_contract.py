"""
The contract of ``hydro_rig calibrate``: exit 2, exit 3, --out first, live flows aligned.

Exit 2 for a request that cannot work, exit 3 (file written, headed "not trusted") for a fit
that cannot be trusted, --out checked before any work, and live recordings whose unstamped
flows arrive in bursts aligned like offline bags.
"""

import dataclasses
from pathlib import Path

from hydro_rig_sim.bags import write_offline_bag
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.calibration.replay import difference_noise, Replayer
from hydro_rig_sim.cli import main
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.parameter_files import load_parameters
from hydro_rig_sim.rosbag.writer import jazzy_typestore, TopicSpec
from hydro_rig_sim.sensors import default_sensor_parameters
import numpy as np
import pytest
from test_calibrate import assert_one_line_error, copy_bag, run_cli

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
LAB = load_parameters(str(Path(__file__).resolve().parents[1] / 'config' / 'lab.yaml'))


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Write the tested case's bag and a lab-preset bag (air, dynamic PRV), sensor noise on."""
    root = tmp_path_factory.mktemp('contract')
    write_offline_bag(root / 'rig', 'paper', duration=1.15, seed=4, parameters=TRUTH)
    lab = {k: v for k, v in LAB.as_dict().items() if v != getattr(DEFAULTS, k)}
    write_offline_bag(root / 'lab', 'lab', duration=1.25, seed=3, parameters=lab)
    return root


@pytest.mark.parametrize('fit, needle', [
    ('tau_prv', 'use --supply command'),
    ('prv_mass', 'prv_model: 1'),
    ('dt', 'integration step'),
    ('air_polytropic_index', 'air_fraction 0'),
    ('tau_spool', 'BDCV command changes'),
    ('prv_model', 'selects a model'),
    ('c1,E_max', 'determines only a combination'),
])
def test_a_parameter_that_cannot_affect_the_replay_is_refused(bags, capsys, tmp_path, fit,
                                                              needle):
    out = tmp_path / 'o.yaml'
    code, _, err = run_cli(capsys, bags / 'rig', '--fit', fit, '--window', '0.85:1.149',
                           '--out', out)
    assert_one_line_error(code, err, needle)
    assert not out.exists()


def test_supply_command_needs_the_recorded_setpoint(bags, capsys, tmp_path):
    code, _, err = run_cli(capsys, bags / 'rig', '--fit', 'tau_prv', '--supply', 'command',
                           '--out', tmp_path / 'o.yaml')
    assert_one_line_error(code, err, 'no prv/command')


def test_unwritable_out_is_refused_before_the_bag_is_read(capsys, tmp_path):
    """The --out check comes first: the (missing) bag is not even opened."""
    blocker = tmp_path / 'file'
    blocker.write_text('')
    for out, needle in ((tmp_path, 'is a directory'),
                        (blocker / 'o.yaml', 'folder does not exist')):
        code, _, err = run_cli(capsys, tmp_path / 'no_bag', '--fit', 'E_max', '--out', out)
        assert_one_line_error(code, err, f'--out {out}: {needle}')


def test_structurally_wrong_model_is_not_trusted_and_names_the_signals(bags, capsys,
                                                                       tmp_path):
    """Lab-preset data (air, dynamic PRV) fitted with the default model: exit 3."""
    out = tmp_path / 'o.yaml'
    code, text, err = run_cli(capsys, bags / 'lab', '--fit', 'E_max', '--window', '1.0:1.2',
                              '--out', out)
    assert code == 3, text + err
    reason = next(line for line in text.splitlines() if line.startswith('NOT TRUSTED: '))
    assert 'model structure does not fit' in reason
    assert any(f'{s} ' in reason for s in ('p_a', 'p_b', 'q_a', 'q_b')), reason
    head = out.read_text().splitlines()[0]
    assert head.startswith('# not trusted: ') and 'model structure' in head
    assert load_parameters(str(out)).E_max > 0       # still a usable parameter file


def test_residual_at_the_true_parameters_is_the_sensor_noise_before_the_impact(bags):
    """The smoothed, ramped supply leaves no residual above the noise during the stroke."""
    rec = load_recording(bags / 'rig')
    sim = Replayer(rec).simulate(DEFAULTS.replace(**TRUTH))
    for sig in ('p_a', 'p_b', 'q_a', 'q_b'):
        noise = difference_noise(rec.signals[sig])
        err = (sim[sig] - rec.signals[sig])[100:850]
        assert np.sqrt(np.mean(err ** 2)) < 1.2 * noise, sig


def test_replay_reproduces_a_noise_free_recording_at_the_true_parameters(tmp_path):
    """
    Without sensor noise the replay (fine steps over the window) is the recording.

    What is left is the quantisation of the first samples and the ramped supply: below 0.3 of
    the default sensors' noise over the window with the impact, so a fit's residual there is
    the noise of the recording, not the replay's.
    """
    sensors = default_sensor_parameters()
    quiet = {n: dataclasses.replace(s, noise_sigma=0.0) for n, s in sensors.items()}
    write_offline_bag(tmp_path / 'quiet', 'paper', duration=1.15, seed=4, parameters=TRUTH,
                      sensor_parameters=quiet)
    rec = load_recording(tmp_path / 'quiet')
    sim = Replayer(rec).simulate(DEFAULTS.replace(**TRUTH), fine_from=850)
    assert np.nanmin(sim['x'][850:]) == 0.0       # the piston reaches the cap in the window
    for sig in ('p_a', 'p_b', 'q_a', 'q_b'):
        err = (sim[sig] - rec.signals[sig])[850:1150]
        assert np.sqrt(np.mean(err ** 2)) < 0.3 * sensors[sig].noise_sigma, sig


def test_noise_estimate_from_the_recording_matches_the_sensor():
    """difference_noise recovers a white noise sigma under a smooth signal with a kink."""
    rng = np.random.default_rng(5)
    t = np.linspace(0, 1, 20000)
    signal = 1e6 * np.minimum(t, 0.4) + 3e5 * np.sin(7 * t)
    estimate = difference_noise(signal + 1.5e4 * rng.standard_normal(len(t)))
    assert estimate == pytest.approx(1.5e4, rel=0.04)


def test_live_flows_in_bursts_are_aligned_by_order(bags, tmp_path):
    """
    A live recording: receive time = stamp + jitter, flows delivered in bursts.

    Some flow messages are received up to 99 ticks late, some up to 31 early (their p_a held
    back): pairing each with the p_a received before it puts it on the wrong tick.
    """
    rng = np.random.default_rng(11)
    epoch = 1_765_000_000 * 10 ** 9
    period = 10 ** 6

    def receive_time(topic, bag_ns):
        """Hold back some 100-tick blocks of flows and 32-tick blocks of p_a, then release."""
        tick = bag_ns // period
        hold = 1
        if topic.startswith('/sensors/q_') and tick // 100 % 4 == 1:
            hold = 100
        elif topic.endswith('p_a') and tick // 32 % 5 == 2:
            hold = 32
        release = (tick // hold + 1) * hold * period
        if hold == 1:
            return epoch + bag_ns + 400_000 + int(rng.integers(0, 50_000))
        return epoch + release + 300_000 + (tick % hold) * 200    # in order, before the next

    copy_bag(bags / 'rig', tmp_path / 'live', bag_time=receive_time, stamp_offset_ns=epoch)
    offline, live = load_recording(bags / 'rig'), load_recording(tmp_path / 'live')
    for sig in ('q_a', 'q_b'):
        assert np.array_equal(live.signals[sig], offline.signals[sig]), sig


def test_a_lost_flow_message_shifts_the_rest_by_one(bags, tmp_path):
    """Order alone cannot see a lost message; the running median of receive times does."""
    from rosbags.rosbag2 import Reader

    dropped = 600
    with Reader(bags / 'rig') as reader:
        conns = [c for c in reader.connections if c.topic == '/sensors/q_a']
        count = sum(1 for _ in reader.messages(connections=conns))
    assert count > dropped
    seen = {'n': -1}

    def keep(topic, bag_ns):
        if topic == '/sensors/q_a':
            seen['n'] += 1
            if seen['n'] == dropped:
                return None
        return bag_ns + 300_000

    copy_bag(bags / 'rig', tmp_path / 'lossy', bag_time=keep)
    offline, lossy = load_recording(bags / 'rig'), load_recording(tmp_path / 'lossy')
    got, want = lossy.signals['q_a'], offline.signals['q_a']
    assert np.isnan(got[dropped])
    assert np.array_equal(got[:dropped - 200], want[:dropped - 200])
    assert np.array_equal(got[dropped + 200:], want[dropped + 200:])


def test_supply_command_runs_the_prv_from_the_recorded_setpoint(bags, tmp_path):
    """With prv/command recorded, the replay's own lag PRV reproduces the recorded P_PRV."""
    ts = jazzy_typestore()
    float64 = ts.types['std_msgs/msg/Float64']
    spec = TopicSpec('/prv/command', 'std_msgs/msg/Float64')
    copy_bag(bags / 'rig', tmp_path / 'cmd', extra=[(spec, [(0, float64(data=1.1e6))])])
    rec = load_recording(tmp_path / 'cmd')
    assert rec.prv_command is not None and np.all(rec.prv_command == 1.1e6)
    truth = DEFAULTS.replace(**TRUTH)
    sim = Replayer(rec, 'command').simulate(truth)
    noise = difference_noise(rec.signals['p_prv'])
    err = sim['p_prv'] - rec.signals['p_prv']
    assert np.sqrt(np.mean(err[1:] ** 2)) < 1.2 * noise
    slow = Replayer(rec, 'command').simulate(truth.replace(tau_prv=2 * truth.tau_prv))
    assert np.sqrt(np.mean((slow['p_prv'] - rec.signals['p_prv'])[1:100] ** 2)) > 5 * noise


def test_main_returns_the_not_trusted_status(bags, tmp_path):
    """Exit status 3 reaches the shell through main()."""
    out = tmp_path / 'o.yaml'
    assert main(['calibrate', str(bags / 'lab'), '--fit', 'lambda_B', '--window', '1.0:1.2',
                 '--out', str(out)]) == 3
    assert out.read_text().startswith('# not trusted: ')


def test_supply_command_sigma_covers_the_noise_of_the_initial_samples(bags, capsys, tmp_path):
    """
    --supply command: the replay starts from the first (noisy) samples; the sigma covers that.

    Their noise moves the impact instant; taken as exact it biased lambda_A by 30 of its sigma.
    """
    float64 = jazzy_typestore().types['std_msgs/msg/Float64']
    spec = TopicSpec('/prv/command', 'std_msgs/msg/Float64')
    copy_bag(bags / 'rig', tmp_path / 'cmd', extra=[(spec, [(0, float64(data=1.1e6))])])
    code, text, _ = run_cli(capsys, tmp_path / 'cmd', '--fit', 'E_max,lambda_A', '--supply',
                            'command', '--window', '0.85:1.149', '--out', tmp_path / 'f.yaml')
    assert code == 0, text
    fitted = load_parameters(str(tmp_path / 'f.yaml'))
    for name, true in TRUTH.items():
        line = next(x for x in text.splitlines() if x.strip().startswith(name + ' ='))
        sigma = float(line.split('+-')[1].split()[0])
        assert abs(getattr(fitted, name) - true) < 3 * sigma, line
        assert getattr(fitted, name) == pytest.approx(true, rel=0.02), line
