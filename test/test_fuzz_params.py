"""
Start-up parameters: empty arrays and misspelt names are one-line errors with exit 2.

Issue 17, item 5: ``-p "lockstep.wait_for:=[]"`` (also ``status_period:=[]``, or ``[]`` in a
params file) ended in a 17-line ValueError traceback, exit 1.  Issue 13, section 4: a
misspelt name suggests at most three close names instead of listing all of them.
"""
import subprocess

from hydro_rig_sim.errors import MAX_SUGGESTIONS, ParameterError, unknown_name
from hydro_rig_sim.parameter_files import load_parameters
from hydro_rig_sim.ros.node import HydroRigNode
from hydro_rig_sim.ros.params import parameter_specs
from hypothesis import given, settings, strategies as st
from processes import node_cmd
import pytest
import rclpy

NAMES = [s.name for s in parameter_specs()]


def _one_line(proc):
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stdout + proc.stderr
    assert 'Traceback' not in lines[0]
    return lines[0]


@pytest.mark.parametrize('name, kind', [('lockstep.wait_for', 'string array'),
                                        ('status_period', 'double'), ('seed', 'integer'),
                                        ('scenario', 'string')])
def test_an_empty_array_value_exits_2_naming_the_parameter(tmp_path, name, kind):
    line = _one_line(subprocess.run(node_cmd() + ['--ros-args', '-p', f'{name}:=[]'],
                                    capture_output=True, text=True, timeout=120))
    assert line.startswith(f'hydro_rig_node: error: {name}: must be of type {kind}'), line
    path = tmp_path / 'params.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    {name}: []\n')
    line = _one_line(subprocess.run(node_cmd() + ['--ros-args', '--params-file', str(path)],
                                    capture_output=True, text=True, timeout=120))
    assert f'{name}: must be of type {kind}' in line and 'empty array' in line, line


def test_an_empty_array_in_process_is_a_parameter_error():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(ParameterError, match=r'^lockstep\.wait_for: must be of type string '
                                                 r'array \(an empty array'):
            HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', 'lockstep.wait_for:=[]'])
        with pytest.raises(ParameterError, match='an empty array'):
            HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', 'no_such_name:=[]'])
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('given, expected', [
    ('smaple_rate_hz', ['sample_rate_hz']),
    ('plant.mm', ['plant.m']),
    ('foxglove.prot', ['foxglove.port']),
    ('sensors.p_a.noise_sigm', ['sensors.p_a.noise_sigma']),
])
def test_a_misspelt_node_parameter_suggests_at_most_three_close_names(given, expected):
    line = _one_line(subprocess.run(node_cmd() + ['--ros-args', '-p', f'{given}:=1.0'],
                                    capture_output=True, text=True, timeout=120))
    hint = line.split('did you mean ', 1)[1].rstrip('?')
    suggested = hint.replace(' or ', ', ').split(', ')
    assert suggested[0] == expected[0] and len(suggested) <= MAX_SUGGESTIONS, line
    assert set(suggested) <= set(NAMES)


def test_the_cli_params_file_suggests_close_names(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_text('E_maxx: 1.0e9\n')
    with pytest.raises(ParameterError, match=r'^E_maxx: unknown parameter; did you mean E_max'):
        load_parameters(str(path))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.text(min_size=1, max_size=40), st.lists(st.sampled_from(NAMES), min_size=1))
def test_unknown_name_messages_are_one_line_with_at_most_three_known_names(name, known):
    text = unknown_name(name, known)
    assert '\n' not in ParameterError(text).args[0]
    if 'did you mean' in text:
        hint = text.rsplit('did you mean ', 1)[1][:-1]
        listed = hint.replace(' or ', ', ').split(', ')
        assert 1 <= len(listed) <= MAX_SUGGESTIONS and set(listed) <= set(known)
    else:
        assert 'no known name is close' in text
