"""config/rig.yaml and the parameter table (params.py) against the core's defaults."""
from pathlib import Path

from hydro_rig_sim.errors import ParameterError
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.ros import params as P
from hydro_rig_sim.ros.node import HydroRigNode
from hydro_rig_sim.sensors import default_sensor_parameters, SensorParameters
import pytest
import rclpy
import yaml

REPO = Path(__file__).resolve().parents[1]
RIG_YAML = REPO / 'config' / 'rig.yaml'


def _flatten(tree, prefix=''):
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


@pytest.fixture(scope='module')
def rig_yaml():
    data = yaml.safe_load(RIG_YAML.read_text())
    assert list(data) == ['/**'] and list(data['/**']) == ['ros__parameters']
    return _flatten(data['/**']['ros__parameters'])


def test_rig_yaml_plant_values_equal_the_core_defaults(rig_yaml):
    defaults = RigParameters.defaults().as_dict()
    plant = {k[len('plant.'):]: v for k, v in rig_yaml.items() if k.startswith('plant.')}
    assert plant.keys() == defaults.keys()
    for name, value in defaults.items():
        assert isinstance(plant[name], float), f'plant.{name} must be written as a double'
        assert plant[name] == value, f'plant.{name}: rig.yaml {plant[name]!r} != default {value!r}'


def test_rig_yaml_sensor_values_equal_the_sensor_defaults(rig_yaml):
    for sensor, sp in default_sensor_parameters().items():
        for field, value in sp.as_dict().items():
            written = rig_yaml[f'sensors.{sensor}.{field}']
            assert type(written) is type(value) and written == value, f'sensors.{sensor}.{field}'


def test_rig_yaml_lists_exactly_the_declared_parameters_at_their_defaults(rig_yaml):
    # An empty array cannot be written in a parameter file (it has no type): commented out.
    specs = {s.name: s for s in P.parameter_specs() if s.default != []}
    assert rig_yaml.keys() == specs.keys()
    for name, spec in specs.items():
        assert rig_yaml[name] == spec.default and type(rig_yaml[name]) is type(spec.default), name


def test_every_parameter_in_rig_yaml_is_commented_with_its_unit():
    """Regenerate with: python -m hydro_rig_sim.ros.params > config/rig.yaml."""
    text = RIG_YAML.read_text()
    assert yaml.safe_load(text) == yaml.safe_load(P.render_parameter_file())
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith('#') and not line.rstrip().endswith(':'):
            assert '  # ' in line and '[' in line.split('  # ', 1)[1], f'no unit comment: {line}'


def test_descriptors_have_units_ranges_and_read_only_geometry():
    live = {entry[0]: entry[4] for entry in RigParameters.describe()}
    for spec in P.parameter_specs():
        d = P.descriptor(spec)
        assert '[' in d.description and ']' in d.description, spec.name   # unit in brackets
        if spec.group == 'plant':
            assert d.read_only == (not live[spec.field]), spec.name
        if spec.group == 'sensor':
            assert not d.read_only
        if spec.range is not None:
            lo, hi = spec.range
            assert lo <= spec.default <= hi, spec.name
    assert P.descriptor(next(s for s in P.parameter_specs() if s.name == 'plant.L')).read_only


def test_ros_ranges_never_refuse_what_the_core_accepts():
    """A ROS range endpoint must be accepted or be a value the core rejects anyway."""
    base = RigParameters.defaults()
    for spec in P.parameter_specs():
        if spec.group != 'plant' or spec.range is None:
            continue
        for edge in spec.range:
            if abs(edge) == float('inf'):
                continue
            outside = edge - 1e-9 * max(1.0, abs(edge)) if edge == spec.range[0] \
                else edge + 1e-9 * max(1.0, abs(edge))
            with pytest.raises(ParameterError):
                base.replace(**{spec.field: outside})


def test_prefixed_core_errors_name_the_ros_parameter():
    with pytest.raises(ParameterError, match=r'^plant\.m: must be > 0'):
        P.rig_parameters({'plant.m': -1.0})
    with pytest.raises(ParameterError, match=r'^sensors\.q_b\.noise_sigma:'):
        P.sensor_parameters('q_b', {'noise_sigma': -1.0})
    with pytest.raises(ParameterError, match=r'^sample_rate_hz:'):
        P.period_ns(3000.0)
    assert P.period_ns(1000.0) == 1_000_000 and P.period_ns(250.0) == 4_000_000
    assert isinstance(P.sensor_parameters('p_a', {'decimation': 3}), SensorParameters)


def test_parameter_file_loads_through_rcl_into_the_node():
    """The rcl YAML parser (not PyYAML) reads rig.yaml; a namespaced node gets it via '/**'."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = None
    try:
        node = HydroRigNode(context=ctx, cli_args=[
            '--ros-args', '--params-file', str(RIG_YAML), '-r', '__ns:=/rig7'])
        for spec in P.parameter_specs():
            value = node.get_parameter(spec.name).value
            assert value == spec.default and type(value) is type(spec.default), spec.name
        assert node.emulator.rig.params == RigParameters.defaults()
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
