"""The offline CLI as a user runs it: outputs, and one-line errors for bad input."""
import csv
import subprocess
import sys

from hydro_rig_sim.model import RigParameters
import numpy as np
import pytest
import yaml


def run(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'hydro_rig_sim', *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def assert_one_line_error(result, needle):
    """Exit status 2, the message on one stderr line, no traceback."""
    assert result.returncode == 2, result.stdout
    assert needle in result.stderr
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr


def test_simulate_writes_csv_and_plot(tmp_path):
    out_csv, out_png = tmp_path / 'out.csv', tmp_path / 'out.png'
    result = run('simulate', '--scenario', 'paper', '--duration', '1.5', '--rate', '500',
                 '--csv', str(out_csv), '--plot', str(out_png))
    assert result.returncode == 0, result.stderr
    assert 'first impact at the cap: t = 0.92' in result.stdout
    with open(out_csv) as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ['t', 'x', 'v', 'p_a', 'p_b', 'q_a', 'q_b', 'p_prv', 'u_bdcv']
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (751, 9)
    assert np.allclose(np.diff(data[:, 0]), 1 / 500)
    assert data[0, 1] == pytest.approx(0.2) and data[-1, 1] == 0.0       # stroke L -> 0
    assert np.all(data[:, 7] <= 1.1e6 + 1)                                 # P_PRV, Pa gauge
    assert out_png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_params_prints_paper_symbols_as_yaml(tmp_path):
    result = run('params')
    assert result.returncode == 0
    printed = yaml.safe_load(result.stdout)
    for symbol in ('m', 'L', 'B_A', 'B_B', 'A_i', 'l_A', 'l_B', 'c4', 'c5', 'c6', 'lambda_A',
                   'lambda_B', 'g', 'rho', 'E_max', 'P_max', 'c1', 'c2', 'c3', 'alpha', 'beta',
                   'P_t'):
        assert symbol in printed
    assert printed == RigParameters.defaults().as_dict()
    custom = tmp_path / 'p.yaml'
    custom.write_text('m: 25.0\nbeta: 0.3\n')
    printed = yaml.safe_load(run('params', '--params', str(custom)).stdout)
    assert printed['m'] == 25.0 and printed['beta'] == 0.3 and printed['L'] == 0.2


def test_params_reads_the_ros_parameter_file():
    result = run('params', '--params', 'config/rig.yaml')
    assert result.returncode == 0, result.stderr
    assert yaml.safe_load(result.stdout) == RigParameters.defaults().as_dict()


@pytest.mark.parametrize('content, needle', [
    ('m: [1, 2', 'malformed YAML'),
    ('m: -20', 'm: must be within [0.1, 1e+04] kg (got -20)'),
    ('L: 0', 'L: must be within [0.01, 10] m (got 0)'),
    ('beta: 2', 'beta: must be within [0, 1]'),
    ('B_B: -0.001', 'B_B: must be within'),
    # the field out of range is named, with short numbers (was: 'dt' and a 300-digit number)
    ('m: 1.0e-300', 'm: must be within [0.1, 1e+04] kg (got 1e-300)'),
    ('tau_prv: 5.0e-324', 'tau_prv: must be within [0.0001, 10] s'),
    ('tau_spool: 5.0e-324', 'tau_spool: must be within [0.0001, 10] s'),
    ('spool_closed: 5.0e-324', 'spool_closed: must be within [1e-06, 0.5]'),
    ('p_prv_max: 5.0e-324', 'p_prv_max: must be within [1e+04, 1e+08] Pa'),
    ('m: 100000000000000000000000000000000000000000000000000000000000000000000000000000000',
     'integer beyond'),
    ('c3: 0.9', 'E(P): bulk modulus'),
    ('mass: 3', 'mass: unknown parameter'),
    ('- 1\n- 2', 'must be a mapping'),
])
def test_bad_parameter_file_is_one_line_error(tmp_path, content, needle):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    assert_one_line_error(run('simulate', '--params', str(path)), needle)


@pytest.mark.parametrize('args, needle', [
    (['simulate', '--scenario', 'no_such_scenario'], 'no such built-in scenario'),
    (['simulate', '--params', '/nonexistent/p.yaml'], 'cannot read'),
    (['simulate', '--csv', '/nonexistent/dir/out.csv'], 'folder does not exist'),
    (['simulate', '--rate', '0'], '--rate: must be within [1, 1e+05] Hz'),
    (['simulate', '--rate', '0', '--bag', '/nonexistent/bag'], '--rate: must be within'),
    (['simulate', '--rate', 'nan'], '--rate: must be within'),
    (['simulate', '--duration', '1e300'], 'more than'),
    (['simulate', '--duration', '-1'], '--duration: must be > 0'),
    (['simulate', '--rate', 'abc'], 'invalid float value'),   # argparse, one line too
    (['simulate', '--no-such-option'], 'unrecognized arguments'),
    (['frobnicate'], 'invalid choice'),
    (['simulate', '--csv', '/'], '/'),                          # a directory: OSError, one line
])
def test_bad_arguments_are_one_line_errors(args, needle):
    assert_one_line_error(run(*args), needle)


@pytest.mark.parametrize('content, needle', [
    ('name: x\nprv_setpoint: {points: [[0, 1e6]]}\nbdcv_command: {points: [[0, 2.0]]}',
     'outside [-1, 1]'),
    ('name: x\nprv_setpoint: {points: [[0.5, 1e6], [0.1, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}', 'increasing'),
    ('name: x\nprv_setpoint: {points: [[0, .nan]]}\nbdcv_command: {points: [[0, 1]]}', 'finite'),
    ('name: x\nbdcv_command: {points: [[0, 1]]}', 'prv_setpoint: must be a mapping'),
    ('name: x\nduration: -1\nprv_setpoint: {points: [[0, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}', 'duration'),
    ('name: x\ninitial_state: {x: 0.5}\nprv_setpoint: {points: [[0, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}', 'x: must be within'),
    # was accepted, and the summary printed NaN
    ('name: x\ninitial_state: {p_a: 1.0e12, v: 1.0e6}\nprv_setpoint: {points: [[0, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}', 'initial state v: must be within [-10, 10] m/s'),
    ('name: x\ninitial_state: {p_a: 1.0e12}\nprv_setpoint: {points: [[0, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}',
     'initial state p_a: must be within [P_v=-1e+05, P_max=2.8e+07]'),
    ('name: x\ninitial_state: {q_a: 1.0}\nprv_setpoint: {points: [[0, 0]]}\n'
     'bdcv_command: {points: [[0, 1]]}', 'initial state q_a: must be within'),
    # was a 3000-line recursion traceback
    ('[' * 5000 + ']' * 5000, 'nested more than 32 levels deep'),
    ('a:\n' + ''.join('  ' * i + '- \n' for i in range(1, 60)), 'nested more than'),
])
def test_bad_scenario_file_is_one_line_error(tmp_path, content, needle):
    path = tmp_path / 'scenario.yaml'
    path.write_text(content)
    assert_one_line_error(run('simulate', '--scenario', str(path)), needle)


def test_csv_run_imports_no_bag_library(tmp_path):
    """Run simulate --csv without rosbags/mcap (and rclpy) ever being imported."""
    out = str(tmp_path / 'o.csv')
    code = ('import sys\n'
            'from hydro_rig_sim.cli import main\n'
            f"code = main(['simulate', '--duration', '0.2', '--csv', {out!r}])\n"
            'bad = sorted(m for m in sys.modules\n'
            "             if m.split('.')[0] in ('rosbags', 'mcap', 'rclpy'))\n"
            'print(code, bad)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == '0 []'
    assert len((tmp_path / 'o.csv').read_text().splitlines()) == 1 + 201   # header, 0..0.2 s
