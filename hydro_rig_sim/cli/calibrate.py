"""
``hydro_rig calibrate BAG --fit NAME[,NAME...]``: fit model parameters to a recording.

Reads the bag (calibration/recording.py), refuses a request that cannot work (request.py,
exit 2), replays it through the compiled model (replay.py), fits the named RigParameters by
least squares (fit.py, uncertainty.py), prints the fitted values with their 1-sigma uncertainty and
the residual RMS before and after, and writes a parameter file that both ``hydro_rig simulate
--params`` and ``hydro_rig_node --ros-args --params-file`` read. Exit 0: trusted; exit 3: not
trusted (verdict.py), the file is still written, headed "not trusted" with the reason.
"""

from __future__ import annotations

import math
from pathlib import Path
import time

from hydro_rig_sim.constants import BDCV_COMMAND_RANGE
from hydro_rig_sim.errors import ParameterError, shown
from hydro_rig_sim.model import RigParameters

UNITS = {'p_a': (1e5, 'bar'), 'p_b': (1e5, 'bar'), 'q_a': (1.0 / 6e4, 'l/min'),
         'q_b': (1.0 / 6e4, 'l/min'), 'p_prv': (1e5, 'bar')}


def add_calibrate_parser(subparsers):
    """Add the ``calibrate`` subcommand to the ``hydro_rig`` parser."""
    p = subparsers.add_parser(
        'calibrate', help='fit model parameters to a recorded bag (least squares)',
        description='Drive the model with the recorded supply (or its PRV from the recorded '
                    'setpoint) and BDCV command, fit the named parameters so that the simulated '
                    'P_A, P_B (and Q_A, Q_B where recorded) match the recorded sensors. Exit 0: '
                    'trusted; 2: the request cannot work (nothing fitted); 3: not trusted (the '
                    'file is written, headed "not trusted" with the reason). See '
                    'doc/calibration.md.')
    p.add_argument('bag', metavar='BAG', help='rosbag2 directory (or its .mcap file)')
    p.add_argument('--fit', required=True, metavar='NAME[,NAME...]',
                   help='RigParameters names to fit, e.g. E_max,lambda_A')
    p.add_argument('--params', metavar='FILE',
                   help='starting parameters (flat YAML or ROS 2 params file; default: defaults)')
    p.add_argument('--out', metavar='FILE.yaml',
                   help='parameter file to write (default: <BAG>_calibrated.yaml beside the bag)')
    p.add_argument('--window', metavar='T0:T1',
                   help='fit over [T0, T1] s since the first sample (default: the whole bag); '
                        'the model always runs from the first sample')
    p.add_argument('--bdcv', default='1', metavar='VALUE',
                   help='BDCV command in [-1, 1] when the bag has no bdcv/command, and before '
                        'its first one (default +1, the experiment)')
    p.add_argument('--supply', default='recorded', choices=('recorded', 'command'),
                   help='recorded: prescribe the recorded P_PRV (smoothed) as the supply; '
                        'command: the model runs its PRV from the recorded prv/command, so '
                        'the PRV parameters can be fitted (default: recorded)')
    p.add_argument('--namespace', metavar='NS',
                   help="the rig's namespace, if the bag holds several rigs")
    p.set_defaults(func=cmd_calibrate)
    return p


def parse_bdcv(text: str) -> float:
    """Return the --bdcv value; ParameterError unless a finite number in [-1, 1]."""
    lo, hi = BDCV_COMMAND_RANGE
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(f'--bdcv {shown(text)}: must be a number in [{lo:g}, {hi:g}]')
    return value


def parse_window(text: str | None, duration: float, period: float) -> tuple[int, int]:
    """Grid indices [k0, k1] of ``T0:T1`` (either end may be empty); ParameterError if bad."""
    if text is None:
        return 0, int(round(duration / period))
    start, sep, stop = text.partition(':')
    text = shown(text)
    try:
        t0 = float(start) if start.strip() else 0.0
        t1 = float(stop) if stop.strip() else duration
    except ValueError:
        t0 = t1 = math.nan
    if not sep or not (math.isfinite(t0) and math.isfinite(t1)):
        raise ParameterError(f'--window {text}: must be T0:T1 in seconds, e.g. 0.8:1.2')
    if not t0 < t1:
        raise ParameterError(f'--window {text}: T0 must be before T1')
    if t0 < -0.5 * period or t1 > duration + 0.5 * period:
        raise ParameterError(f'--window {text}: outside the bag (samples from 0 to '
                             f'{duration:.3f} s since the first one)')
    last = int(round(duration / period))
    return max(0, int(round(t0 / period))), min(last, int(round(t1 / period)))


def default_out(bag_dir: Path) -> Path:
    """``<bag>_calibrated.yaml`` beside the bag directory."""
    path = bag_dir.resolve()
    return path.parent / f'{path.name}_calibrated.yaml'


#: Exit status of a fit that ran but cannot be trusted.
NOT_TRUSTED = 3


def cmd_calibrate(args) -> int:
    """Run ``hydro_rig calibrate``: 0 trusted, 2 bad request, 3 not trusted."""
    from hydro_rig_sim.calibration.fit import check_names, fit
    from hydro_rig_sim.calibration.recording import load_recording
    from hydro_rig_sim.calibration.replay import initial_state, Replayer
    from hydro_rig_sim.calibration.request import (check_request, check_writable,
                                                   probe_sensitivity)
    from hydro_rig_sim.calibration.verdict import verdict
    from hydro_rig_sim.parameter_files import load_parameters

    names = check_names([n.strip() for n in args.fit.split(',') if n.strip()])
    bdcv = parse_bdcv(args.bdcv)
    base = load_parameters(args.params)
    if args.out:
        check_writable(Path(args.out))
    rec = load_recording(args.bag, args.namespace, bdcv)
    out = Path(args.out) if args.out else default_out(rec.path)
    if not args.out:
        check_writable(out)
    k0, k1 = parse_window(args.window, rec.duration, rec.period)
    if k1 <= rec.start:
        raise ParameterError(f'--window {args.window}: ends before the replay can start '
                             f'({rec.start * rec.period:.3f} s: first instant with every '
                             'needed topic recorded)')
    k0 = max(k0, rec.start)
    _, where = initial_state(rec, base)
    where = f'{where}, at {rec.start * rec.period:.3f} s'

    check_request(names, base, rec, args.supply)
    replayer = Replayer(rec, args.supply, (k0, k1))
    probe_sensitivity(names, base, replayer, k0, k1)

    used = [s for s in ('p_a', 'p_b', 'q_a', 'q_b') if s in rec.signals]
    if args.supply == 'command':
        used.append('p_prv')
        supply = f'the model\'s PRV from {rec.topics["prv"]} ({rec.prv_source})'
    else:
        supply = f'{rec.topics["p_prv"]}, smoothed (noise {replayer.supply_noise:.0f} Pa)'
    print(f'{rec.path}: {rec.n} samples every {rec.period * 1e3:g} ms; fitting '
          f'{", ".join(used)} over {k0 * rec.period:.3f}..{k1 * rec.period:.3f} s; '
          f'supply = {supply}; BDCV = {rec.bdcv_source}; start: {where}')
    t_start = time.perf_counter()
    result = fit(rec, base, names, k0, k1, args.supply, replayer)
    reasons = verdict(result, rec)
    print(format_result(result, time.perf_counter() - t_start))
    write_parameter_file(out, result, base, args, (k0 * rec.period, k1 * rec.period),
                         reasons)
    if reasons:
        print(f'NOT TRUSTED: {"; ".join(reasons)}')
    print(f'wrote {out} (use: hydro_rig simulate --params {out}, or hydro_rig_node '
          f'--ros-args --params-file {out})')
    return NOT_TRUSTED if reasons else 0


def format_result(result, seconds: float) -> str:
    """Fitted values with 1-sigma and the residual RMS before/after, as printed."""
    units = {name: unit for name, unit, *_ in RigParameters.describe()}
    lines = [f'fitted ({result.evaluations} model runs from {result.starts} start(s), '
             f'{seconds:.1f} s; {result.message}):']
    for name in result.names:
        sigma, value = result.sigma[name], result.values[name]
        rel = f'{100 * sigma / abs(value):.2g} %' if value else '-'
        lines.append(f'  {name} = {value:.6g} +- {sigma:.2g} {units[name]} (1 sigma, {rel}: '
                     f'residuals {result.sigma_fit[name]:.2g}, supply noise '
                     f'{result.sigma_supply[name]:.2g}; start {result.start[name]:.6g})')
    what = {'piston': ('the piston at the window start moved {:+.3f} mm from where the replay '
                       'brought it (position +- {:.3f} mm)', 1e-3),
            'level': ('the supply level over the window {:+.3f} +- {:.3f} kPa', 1e3)}
    for name, (change, sigma) in result.nuisance.items():
        text, scale = what[name]
        lines.append(f'  (nuisance: {text.format(change / scale, sigma / scale)})')
    lines.append(f"  (supply noise: effect of the recorded P_PRV's noise, sigma "
                 f'{result.supply_noise:.0f} Pa, on the fit; residual correlation: HAC '
                 f'bandwidth {result.lag} samples, {result.effective_samples:.0f} effective)')
    if len(result.names) > 1:
        pairs = [f'{a}/{b} {result.correlation[i, j]:+.2f}'
                 for i, a in enumerate(result.names) for j, b in enumerate(result.names) if j > i]
        lines.append('  correlation: ' + ', '.join(pairs))
    lines.append('residual RMS (simulated - recorded), before -> after (sensor noise sigma '
                 'estimated from the recording):')
    for sig, before in result.rms_before.items():
        scale, unit = UNITS[sig]
        lines.append(f'  {sig}: {before / scale:.4g} -> {result.rms_after[sig] / scale:.4g} '
                     f'{unit} (noise {result.noise[sig] / scale:.3g} {unit}: '
                     f'{result.rms_after[sig] / result.noise[sig]:.2f} sigma)')
    lines.append(f'  all, normalised per signal: {result.cost_before:.4g} -> '
                 f'{result.cost_after:.4g}')
    return '\n'.join(lines)


def write_parameter_file(out: Path, result, base: RigParameters, args, window,
                         reasons=()) -> None:
    """
    Write the result as a ROS 2 parameter file (``/**: ros__parameters: plant.<name>``).

    It holds the fitted parameters and every parameter of ``--params`` that differs from the
    defaults, so that it alone reproduces the calibrated model.
    """
    from hydro_rig_sim.parameter_files import yaml_float

    defaults = RigParameters.defaults()
    units = {name: unit for name, unit, *_ in RigParameters.describe()}
    when = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    lines = ([f'# not trusted: {"; ".join(reasons)}'] if reasons else []) + [
             f'# hydro_rig calibrate {args.bag} --fit {",".join(result.names)}'
             f'{" --params " + args.params if args.params else ""} --supply '
             f'{args.supply}: window {window[0]:.3f}..{window[1]:.3f} s, {when}',
             '# usable as: hydro_rig simulate --params FILE; hydro_rig_node --ros-args '
             '--params-file FILE',
             f'# residual RMS, normalised per signal: {result.cost_before:.4g} -> '
             f'{result.cost_after:.4g}',
             '/**:', '  ros__parameters:']
    for name, value in result.params.as_dict().items():
        if name in result.names:
            note = (f'{"fitted" if not reasons else "fitted, NOT TRUSTED"}, +- '
                    f'{result.sigma[name]:.3g} {units[name]} (1 sigma), start '
                    f'{result.start[name]:.6g}')
        elif value != getattr(defaults, name):
            note = f'from --params {args.params} [{units[name]}]'
        else:
            continue
        lines.append(f'    plant.{name}: {yaml_float(value)}  # {note}')
    try:
        out.write_text('\n'.join(lines) + '\n')
    except OSError as err:
        raise ParameterError(f'--out {out}: cannot write ({err.strerror})') from None
