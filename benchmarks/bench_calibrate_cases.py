"""
The calibration cases of issue 15, each run through ``hydro_rig calibrate``: a markdown table.

Each row: the case, the exit status (0 trusted, 2 refused, 3 not trusted), and for each
fitted parameter its error against the truth and the reported 1 sigma (or the reason). The
table in doc/calibration.md is this script's output.

    python benchmarks/bench_calibrate_cases.py
"""

import contextlib
import io
from pathlib import Path
import tempfile

from hydro_rig_sim.bags import write_offline_bag
from hydro_rig_sim.cli import main
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.parameter_files import load_parameters
from hydro_rig_sim.rosbag.writer import BagWriter, jazzy_typestore, TopicSpec
from hydro_rig_sim.sensors import default_sensor_parameters

D = RigParameters.defaults()
TESTED = {'E_max': 0.5 * D.E_max, 'lambda_A': 1.3 * D.lambda_A}
ROOT = Path(__file__).resolve().parents[1]


def with_prv_command(src: Path, dst: Path, setpoint: float) -> None:
    """Copy a bag and add the PRV setpoint as a recorded prv/command (before the first tick)."""
    from rosbags.rosbag2 import Reader

    ts = jazzy_typestore()
    with Reader(src) as reader, BagWriter(dst) as out:
        conns = list(reader.connections)
        for c in conns:
            out.add_topic(TopicSpec(c.topic, c.msgtype))
        out.add_topic(TopicSpec('/prv/command', 'std_msgs/msg/Float64'))
        out.write('/prv/command', 0, bytes(ts.serialize_cdr(
            ts.types['std_msgs/msg/Float64'](data=setpoint), 'std_msgs/msg/Float64')))
        for conn, bag_ns, raw in reader.messages(connections=conns):
            out.write(conn.topic, bag_ns, raw)


def run(bag: Path, truth: dict, fit: str, *extra) -> str:
    """Run the CLI on one case; return the table cells after the case name."""
    out = bag.parent / f'{bag.name}_{fit.replace(",", "_")}.yaml'
    text, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(err):
        code = main(['calibrate', str(bag), '--fit', fit, '--out', str(out), *extra])
    if code == 2:
        return f'2 | {err.getvalue().strip().removeprefix("hydro_rig: error: ")}'
    fitted = load_parameters(str(out))
    cells = []
    for name in fit.split(','):
        line = next(x for x in text.getvalue().splitlines() if x.strip().startswith(name + ' ='))
        sigma = float(line.split('+-')[1].split()[0])
        true = truth.get(name, getattr(D, name))
        value = getattr(fitted, name)
        cells.append(f'{name} {100 * (value / true - 1):+.2f} % (sigma {100 * sigma / true:.2g} '
                     f'%, {abs(value - true) / sigma:.1f} sigma off)')
    reason = next((x[len('NOT TRUSTED: '):] for x in text.getvalue().splitlines()
                   if x.startswith('NOT TRUSTED: ')), '')
    return f'{code} | {"; ".join(cells)}{" - " + reason if reason else ""}'


def main_cases() -> None:
    """Write the bags, run the cases, print the table."""
    lab = load_parameters(str(ROOT / 'config' / 'lab.yaml'))
    lab_changes = {k: v for k, v in lab.as_dict().items() if v != getattr(D, k)}
    noisy = {n: s.__class__(**{**s.__dict__, 'noise_sigma': 5 * s.noise_sigma})
             for n, s in default_sensor_parameters().items()}
    win = ('--window', '0.85:1.149')
    print('| case | exit | result |\n|---|---|---|')
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def bag(name, scenario='paper', duration=1.15, seed=0, **kw):
            path = tmp / name
            if not path.exists():
                write_offline_bag(path, scenario, duration=duration, seed=seed, **kw)
            return path

        def table_print(row):
            print(f'| {row[0]} | {row[1]} |', flush=True)

        for seed in (0, 1, 2):
            table_print((f'tested case (E_max x0.5, lambda_A x1.3), seed {seed}',
                         run(bag(f't{seed}', seed=seed, parameters=TESTED), TESTED,
                             'E_max,lambda_A', *win)))
        table_print(('tested case, seed 0, the default window (the whole recording)',
                     run(bag('t0', parameters=TESTED), TESTED, 'E_max,lambda_A')))
        c4 = {'c4': 1.5 * D.c4}
        table_print(('c4 x1.5, fitted over the stroke (0.2..0.9 s)',
                     run(bag('c4', parameters=c4), c4, 'c4', '--window', '0.2:0.9')))
        table_print(('c4 x1.5, the default window (the whole recording)',
                     run(bag('c4', parameters=c4), c4, 'c4')))
        c45 = {'c4': 1.5 * D.c4, 'c5': 1.5 * D.c5}
        table_print(('c4 and c5 x1.5 (0.2..0.9 s)',
                     run(bag('c45', parameters=c45), c45, 'c4,c5', '--window', '0.2:0.9')))
        tau = {'tau_prv': 2 * D.tau_prv}
        table_print(('tau_prv x2, --supply recorded',
                     run(bag('tau', parameters=tau), tau, 'tau_prv', *win)))
        with_prv_command(bag('tau', parameters=tau), tmp / 'tau_cmd', 1.1e6)
        table_print(('tau_prv x2, --supply command (prv/command recorded)',
                     run(tmp / 'tau_cmd', tau, 'tau_prv', '--supply', 'command',
                         '--window', '0.0:0.3')))
        with_prv_command(bag('t0', parameters=TESTED), tmp / 't0_cmd', 1.1e6)
        table_print(('tested case, seed 0, --supply command (prv/command recorded)',
                     run(tmp / 't0_cmd', TESTED, 'E_max,lambda_A', '--supply', 'command', *win)))
        table_print(('lab preset data (air, dynamic PRV), default model',
                     run(bag('lab', 'lab', duration=1.3, seed=3, parameters=lab_changes),
                         lab_changes, 'E_max', '--window', '1.0:1.299')))
        damped = {**lab_changes, 'prv_damping': 1.5 * lab.prv_damping}
        with_prv_command(bag('damp', 'lab', duration=1.3, seed=5, parameters=damped),
                         tmp / 'damp_cmd', 1.0e6)
        for window in ('1.0:1.299', '0.0:0.5'):
            table_print((f'lab preset, prv_damping x1.5, --supply command, --params lab.yaml, '
                         f'window {window} s',
                         run(tmp / 'damp_cmd', {'prv_damping': damped['prv_damping']},
                             'prv_damping', '--supply', 'command', '--window', window,
                             '--params', str(ROOT / 'config' / 'lab.yaml'))))
        for seed in (0, 1):
            table_print((f'tested case, sensor noise x5, seed {seed}',
                         run(bag(f'n{seed}', seed=seed, parameters=TESTED,
                                 sensor_parameters=noisy), TESTED, 'E_max,lambda_A', *win)))
        truth_file = tmp / 'truth.yaml'
        truth_file.write_text(''.join(f'{k}: {v!r}\n' for k, v in TESTED.items()))
        table_print(('--fit E_max from the true values, window 0.85..1.149 s',
                     run(bag('t0', parameters=TESTED), TESTED, 'E_max', *win,
                         '--params', str(truth_file))))
        for name in ('prv_mass', 'dt', 'air_polytropic_index', 'c1,E_max'):
            table_print((f'--fit {name}',
                         run(bag('t0', parameters=TESTED), TESTED, name, *win)))
        table_print(('reversal bag, no bdcv/command recorded (+1 assumed), lambda_A',
                     run(bag('rev', 'reversal', duration=1.5, seed=1), {}, 'lambda_A',
                         '--window', '0.3:1.4')))


if __name__ == '__main__':
    main_cases()
