"""
Property (fuzz) tests of the core: model, sensors, scenario reader and CLI (hypothesis).

Each property states what any input the core accepts must give, and what any input it refuses
must give: a finite state or a clear ModelDivergedError, readings within the measuring range,
a valid scenario or a one-line ParameterError/ScenarioError, exit 0 or 2 with one line.
Seeded (``derandomize``), so a run is reproducible; the whole module runs in well under a minute.
"""

import contextlib
import dataclasses
import io
import math
from pathlib import Path
import tempfile

from hydro_rig_sim.cli import main
from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.errors import ModelDivergedError, ParameterError, ScenarioError
from hydro_rig_sim.model import Rig, RigParameters
from hydro_rig_sim.scenarios import load_scenario, Scenario
from hydro_rig_sim.sensors import (DECIMATION_MAX, default_sensor_parameters, KIND_LIMITS,
                                   SensorBank, SensorParameters)
from hypothesis import assume, given, HealthCheck, settings, strategies as st
import numpy as np
import yaml

FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
FIELDS = {f.name: f for f in dataclasses.fields(RigParameters)}
DEFAULTS = RigParameters()


def _in_bounds(low, high, ends):
    """Values within [low, high]: log-uniform for positive ranges, uniform otherwise."""
    if low > 0:
        value = st.floats(math.log(low), math.log(high)).map(math.exp)
    else:
        value = st.floats(low, high)
    return value.map(lambda v: min(max(v, low), high)).filter(
        lambda v: (v > low or ends[0] == '[') and (v < high or ends[1] == ']'))


@st.composite
def rig_parameters(draw):
    """
    Draw accepted RigParameters: each field its default or anything within its range.

    The cross-field rules (P_t, E(P) > 0, the dt limit) refuse some draws; those fall back to
    the defaults. dt is then drawn within what the stiffest mode allows.
    """
    changes = {}
    for name, f in FIELDS.items():
        if name != 'dt' and draw(st.booleans()):
            changes[name] = draw(_in_bounds(*f.metadata['bounds']))
    low, high, _ = FIELDS['dt'].metadata['bounds']
    try:
        params = DEFAULTS.replace(**changes, dt=low)
    except ParameterError:
        params = DEFAULTS
    allowed = min(high, 0.1 / params.stiffest_mode())
    return params.replace(dt=draw(st.floats(low, max(low, allowed))))


@given(params=rig_parameters(),
       commands=st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(-1.0, 1.0),
                                   st.floats(1e-4, 2e-2)), min_size=1, max_size=8))
@settings(FUZZ, max_examples=40)
def test_model_state_stays_finite_within_the_stroke_or_diverges_clearly(params, commands):
    rig = Rig(params)
    for prv_fraction, bdcv, duration in commands:
        before = rig.raw_state
        try:
            rig.advance(duration, prv_fraction * params.p_prv_max, bdcv)
        except ModelDivergedError as exc:
            assert '\n' not in str(exc)
            np.testing.assert_array_equal(rig.raw_state, before)   # state kept
            return
        y = rig.raw_state
        assert np.all(np.isfinite(y)), (params, y)
        assert 0.0 <= rig.state.x <= params.L
        assert abs(rig.state.spool) <= 1.0 + 1e-12


ANY_COMMAND = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.floats(-2.0, 2.0), st.floats(-1e7, 1e8))


@given(params=rig_parameters(), rate=st.sampled_from([100.0, 1000.0, 5000.0]),
       commands=st.lists(st.tuples(ANY_COMMAND, ANY_COMMAND), min_size=1, max_size=30))
@settings(FUZZ, max_examples=30)
def test_emulator_ticks_give_finite_samples_for_any_commands(params, rate, commands):
    """Commands as a careless client sends them (NaN, inf, out of range) never reach the state."""
    emu = RigEmulator(params, sample_rate_hz=rate, seed=1)
    sensors = default_sensor_parameters()
    for prv, bdcv in commands:
        emu.command_prv(prv)
        emu.command_bdcv(bdcv)
        assert 0.0 <= emu.prv_setpoint <= params.p_prv_max and -1.0 <= emu.bdcv_command <= 1.0
        try:
            sample = emu.tick()
        except ModelDivergedError as exc:
            assert '\n' not in str(exc)
            return
        truth = ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b', 'x', 'v', 'force')
        assert all(math.isfinite(float(sample.truth[k])) for k in truth)
        for name, reading in sample.sensors.items():
            p = sensors[name]
            assert reading is None or p.range_min <= reading <= p.range_max


@st.composite
def sensor_parameters(draw, kind):
    limits = KIND_LIMITS[kind]
    span = draw(_in_bounds(limits.min_span * 1.01, (limits.high - limits.low) * 0.99, '[]'))
    range_min = draw(st.floats(limits.low, limits.high - span))
    range_max = min(range_min + span, limits.high)
    span = range_max - range_min
    assume(span >= 1.001 * limits.min_span)   # lost to rounding far from zero: draw again
    values = {
        'decimation': draw(st.one_of(st.integers(1, 5), st.integers(1, DECIMATION_MAX))),
        'noise_sigma': draw(st.floats(0.0, 0.1 * span)),
        'bias': draw(st.floats(-span, span)),
        'quantization': draw(st.one_of(st.just(0.0),
                                       _in_bounds(span * 2.0 ** -32, span * 0.25, '[]'))),
        'range_min': range_min, 'range_max': range_max,
        'bandwidth_hz': draw(_in_bounds(*dataclasses.fields(SensorParameters)[-1]
                                        .metadata['bounds'])),
    }
    try:
        return SensorParameters.from_mapping(values, kind=kind)
    except ParameterError:   # rounding at a bound (span * 0.1 recomputed): nudge inside
        values['noise_sigma'] *= 0.999
        values['quantization'] = 0.0
        values['bias'] *= 0.999
        return SensorParameters.from_mapping(values, kind=kind)


@given(data=st.data(), rate=st.floats(1.0, 1e5), seed=st.integers(0, 2 ** 31 - 1))
@settings(FUZZ, max_examples=80)
def test_sensor_readings_are_finite_and_within_range(data, rate, seed):
    names = {'p_a': 'pressure', 'q_a': 'flow', 'x': 'signal'}
    params = {n: data.draw(sensor_parameters(kind), label=n) for n, kind in names.items()}
    bank = SensorBank(params, rate, seed)
    truth = st.floats(-1e12, 1e12)
    for k in range(40):
        inputs = {n: data.draw(truth) for n in names}
        for name, reading in bank.sample(k, inputs).items():
            p = params[name]
            if k % p.decimation:
                assert reading is None
            else:
                assert math.isfinite(reading) and p.range_min <= reading <= p.range_max
        assert all(math.isfinite(bank.variance(n)) for n in names)


SCALARS = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True),
                    st.text(max_size=8))
TREES = st.recursive(SCALARS, lambda c: st.one_of(st.lists(c, max_size=4),
                                                  st.dictionaries(st.text(max_size=6), c,
                                                                  max_size=4)),
                     max_leaves=20)
VALID = {'name': 'f', 'duration': 1.0, 'initial_state': {'x': 0.1},
         'prv_setpoint': {'interpolation': 'linear', 'points': [[0.0, 1e6], [0.5, 5e5]]},
         'bdcv_command': {'points': [[0.0, 1.0], [0.7, -1.0]]}}


@st.composite
def scenario_documents(draw):
    """Random structures, or a valid scenario with random parts replaced, as YAML text."""
    if draw(st.booleans()):
        return yaml.safe_dump(draw(TREES))
    doc = yaml.safe_load(yaml.safe_dump(VALID))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from([('name',), ('duration',), ('initial_state',),
                                     ('initial_state', 'x'), ('initial_state', 'p_a'),
                                     ('prv_setpoint',), ('prv_setpoint', 'points'),
                                     ('prv_setpoint', 'interpolation'), ('bdcv_command',),
                                     ('bdcv_command', 'points'), ('extra',)]))
        node = doc
        for key in path[:-1]:
            node = node.setdefault(key, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node[path[-1]] = draw(TREES)
    return yaml.safe_dump(doc)


@given(text=st.one_of(scenario_documents(), st.text(max_size=60)))
@settings(FUZZ, max_examples=200)
def test_scenario_reader_gives_a_scenario_or_a_one_line_error(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 's.yaml'
        path.write_text(text)
        try:
            scenario = load_scenario(str(path))
        except (ParameterError, ScenarioError) as exc:
            assert '\n' not in str(exc) and str(exc)
            return
    assert isinstance(scenario, Scenario)
    assert scenario.duration > 0 and math.isfinite(scenario.duration)
    for t in (0.0, scenario.duration / 2, scenario.duration):
        p, u = scenario.commands(np.array([t]))
        assert np.isfinite(p).all() and np.isfinite(u).all()


OPTION_VALUES = {
    '--scenario': ['paper', 'reversal', 'nope', '/nonexistent.yaml', ''],
    '--duration': ['0.05', '0.2', '-1', '0', 'nan', 'inf', '1e300', 'x'],
    '--rate': ['500', '1000', '0', '-5', 'nan', '1e9', 'abc', '1e5'],
    '--params': ['config/rig.yaml', '/nonexistent.yaml', '/dev/null', '/'],
    '--csv': ['{tmp}/o.csv', '/nonexistent/dir/o.csv', '{tmp}'],
    '--plot': ['{tmp}/o.png', '/nonexistent/o.png'],
    '--bag': ['{tmp}/bag', '/proc/nope/bag', '{tmp}'],
    '--seed': ['0', '-1', 'x', '3'],
    '--namespace': ['/', 'rig1', '/a b'],
    '--no-clock': [None], '--no-ground-truth': [None], '--bogus': [None, 'x'],
}


@st.composite
def argvs(draw):
    command = draw(st.sampled_from(['simulate', 'simulate', 'simulate', 'params', 'plot',
                                    'record', 'frobnicate', '--help', '']))
    argv = [command] if command else []
    if command == 'plot':
        argv.append(draw(st.sampled_from(['/nonexistent.csv', '{tmp}', '{tmp}/x.mcap'])))
    if command == 'record':
        argv += ['--recover', draw(st.sampled_from(['{tmp}', '/nonexistent', '{tmp}/bag']))]
    if draw(st.booleans()):
        argv.append(draw(st.sampled_from(['stray', '-x', '--', '1'])))
    options = draw(st.lists(st.sampled_from(sorted(OPTION_VALUES)), max_size=4, unique=True))
    for option in options:
        value = draw(st.sampled_from(OPTION_VALUES[option]))
        argv += [option] if value is None else [option, value]
    if command == 'simulate' and '--duration' not in options:
        argv += ['--duration', '0.1']
    return argv


@given(argv=argvs())
@settings(FUZZ, max_examples=60)
def test_cli_exits_0_or_2_with_one_line_never_a_traceback(argv):
    with tempfile.TemporaryDirectory() as tmp:
        args = [a.replace('{tmp}', tmp) for a in argv]
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(args)
            except SystemExit as exc:     # argparse: --help (0) or a usage error (2)
                code = exc.code
    assert code in (0, 2), (args, code, err.getvalue())
    if code == 2:
        lines = err.getvalue().splitlines()
        assert len(lines) == 1 and lines[0].startswith('hydro_rig: error: '), (args, lines)
    else:
        assert 'error' not in err.getvalue(), (args, err.getvalue())
