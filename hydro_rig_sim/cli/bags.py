"""
argparse wiring for the bag commands of ``hydro_rig`` (called from hydro_rig_sim/cli/__init__.py).

* ``add_record_parser(subparsers)``: ``hydro_rig record [--out DIR] [--duration S] [TOPIC ...]``
* ``add_plot_parser(subparsers)``: ``hydro_rig plot BAG_OR_CSV [--out FILE.png] [--topics ...]``
* ``add_dataset_arguments(parser)``  -> ``--bag/--sweep/--seeds/--jobs/...`` on ``simulate``;
  ``simulate_to_bags(args, params)`` runs them (``args.bag`` set).

Handlers raise ``BagError`` (a ``HydroRigError``) for user errors: the main CLI prints it as
one line and exits non-zero.
"""

from __future__ import annotations

from pathlib import Path
import shlex
import sys
import time

from hydro_rig_sim import extras
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.errors import BagError


# --------------------------------------------------------------------------------------------
# record
# --------------------------------------------------------------------------------------------

def add_record_parser(subparsers):
    p = subparsers.add_parser(
        'record', help="record the rig node's topics into a rosbag2 (MCAP) bag",
        description='Record topics of the hydro_rig node into a new rosbag2 v9 bag (MCAP '
                    'storage). Default: every topic of the topic table in --namespace, the '
                    'command topics included. Table topics are subscribed at start-up, so a '
                    'recorder started before a lockstep rig holds every sample from sample 0 '
                    '(doc/recording.md). Ctrl-C or SIGTERM finishes the bag.')
    p.add_argument('topics', nargs='*', metavar='TOPIC',
                   help='topics to record (relative names resolve in --namespace); default: '
                        'every topic of the rig, prv/command and bdcv/command included')
    p.add_argument('--out', '-o', metavar='DIR',
                   help='new bag directory (default: rosbag2_<date>-<time>)')
    p.add_argument('--duration', '-d', type=float, metavar='S',
                   help='stop S seconds after the first message (sim seconds after the first '
                        '/clock with --use-sim-time)')
    p.add_argument('--wait', type=float, default=10.0, metavar='S',
                   help="how long to wait for a publisher of a topic outside the rig's "
                        'table (default 10)')
    p.add_argument('--use-sim-time', action='store_true',
                   help='bag time = /clock time at reception; default: receive time (system)')
    p.add_argument('--namespace', metavar='NS',
                   help="the rig node's namespace (default /)")
    p.add_argument('--queue-depth', type=int, default=10000, metavar='N',
                   help='subscription history depth per topic (default 10000)')
    p.add_argument('--quiet', '-q', action='store_true', help='no progress output')
    p.add_argument('--recover', metavar='DIR',
                   help='repair a crashed recording DIR (no metadata.yaml) and exit')
    p.set_defaults(func=cmd_record)
    return p


def cmd_record(args) -> int:
    if args.recover:
        from hydro_rig_sim.rosbag.recovery import recover_bag

        counts = recover_bag(args.recover)
        total = sum(counts.values())
        print(f'recovered {args.recover}: {total} messages on {len(counts)} topics; '
              'original kept as *.mcap.crashed')
        return 0
    from hydro_rig_sim.bags.recorder import Recorder

    if args.queue_depth < 1:
        raise BagError('--queue-depth must be >= 1')
    out = Path(args.out or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    rec = Recorder(out, args.topics, duration=args.duration, wait=args.wait,
                   namespace=args.namespace,
                   use_sim_time=args.use_sim_time, queue_depth=args.queue_depth,
                   progress=None if args.quiet else sys.stderr)
    try:
        result = rec.run()
    except BagError:
        raise
    except Exception as err:  # rclpy / DDS failures: one line, not a traceback
        raise BagError(f'record failed: {type(err).__name__}: {err}') from None
    print(f'bag {result.path}: {result.messages} messages on {len(result.counts)} topics, '
          f'{result.elapsed_s:.1f} s, {result.bytes / 1e6:.2f} MB '
          f'(stopped by {result.stopped_by})')
    return 0


# --------------------------------------------------------------------------------------------
# plot
# --------------------------------------------------------------------------------------------

def add_plot_parser(subparsers):
    p = subparsers.add_parser(
        'plot', help='plot pressures [bar] and flows [l/min] from a bag or simulate CSV',
        description='Pressures (bar gauge; bags hold absolute Pa, ambient is subtracted) and '
                    'flows (l/min) against time: P_A/P_B, Q_A/Q_B and P_PRV panels as in the '
                    "paper's Figs. 3, 4, 6 and 7; sensors and ground truth overlaid.")
    p.add_argument('source', metavar='BAG_OR_CSV', help='bag directory (or its .mcap) or CSV')
    p.add_argument('--out', '-o', metavar='FILE.png', help='default: <source>.png')
    p.add_argument('--topics', nargs='+', metavar='TOPIC',
                   help='only these topics (e.g. sensors/p_a ground_truth/p_a)')
    p.add_argument('--ambient', type=float, metavar='PA',
                   help='ambient pressure subtracted from bag pressures (default: from the bag, '
                        f'else {ATMOSPHERIC_PRESSURE:g})')
    p.add_argument('--title', help='figure title')
    p.set_defaults(func=cmd_plot)
    return p


def cmd_plot(args) -> int:
    from hydro_rig_sim.bags.plot import plot_file

    out = plot_file(args.source, args.out, args.topics, ambient=args.ambient, title=args.title)
    print(f'wrote {out}')
    return 0


# --------------------------------------------------------------------------------------------
# simulate --bag (offline bags and datasets)
# --------------------------------------------------------------------------------------------

def add_dataset_arguments(parser) -> None:
    """Add the bag/dataset options to the ``simulate`` parser."""
    g = parser.add_argument_group(
        'bags and datasets',
        'With --bag, write rosbag2 (v9, MCAP) bags with the topics the live node publishes. '
        'One scenario, no sweep, one seed: DIR is that bag. Several scenarios, any --sweep or '
        'several --seeds: DIR is a dataset (one bag per case + index.csv/index.yaml), cases '
        'run in parallel.')
    g.add_argument('--bag', metavar='DIR', help='write a bag (or a dataset) to this new directory')
    g.add_argument('--sweep', action='append', default=[], metavar='NAME=V1,V2,...',
                   help='sweep a parameter (RigParameters name, or supply = PRV setpoint Pa); '
                        'also NAME=START:STOP:N; repeatable (Cartesian product)')
    g.add_argument('--seeds', default=None, metavar='LIST',
                   help='sensor-noise seeds, e.g. 0,1,2 or 0-9 (default 0)')
    g.add_argument('--seed', type=int, default=None, help='single seed (same as --seeds N)')
    g.add_argument('--jobs', '-j', type=int, default=None, metavar='N',
                   help='parallel cases (default: number of cores)')
    g.add_argument('--no-ground-truth', action='store_true', help='sensor topics only')
    g.add_argument('--no-clock', action='store_true', help='no /clock topic')
    g.add_argument('--namespace', default='/', metavar='NS',
                   help='node namespace the topic names are resolved in (default /)')
    g.add_argument('--format', dest='dataset_format', choices=('bag', 'parquet'), default='bag',
                   help='bag: a rosbag2 MCAP bag per case (default); parquet: one Parquet '
                        'file per case (CSV columns + sensor readings) and index.parquet')
    g.add_argument('--scheduler', metavar='ADDRESS',
                   help='run the cases on Dask: tcp://HOST:PORT of a running scheduler, or '
                        'local (a LocalCluster of --jobs workers on 127.0.0.1); default: a '
                        'local process pool')
    g.add_argument('--resume', action='store_true',
                   help='DIR may exist and must hold cases of the same definition: keep the '
                        'complete ones, run the rest (failed, interrupted, missing)')


def simulate_to_bags(args, params=None) -> int:
    """Run ``simulate --bag DIR``; ``params``: the resolved RigParameters (--params)."""
    from hydro_rig_sim.bags.dataset import DatasetInterrupted, parse_seeds, run_dataset
    from hydro_rig_sim.bags.offline import write_offline_bag

    if args.seed is not None and args.seeds is not None:
        raise BagError('give --seed or --seeds, not both')
    seeds = parse_seeds(str(args.seed) if args.seed is not None else args.seeds)
    rate, scenarios, base = args.rate, list(args.scenario), _overrides(params)
    fmt, scheduler, resume = args.dataset_format, args.scheduler, args.resume
    if fmt == 'parquet':
        extras.require('parquet')
    if scheduler:
        extras.require('dask')
    single = len(scenarios) == 1 and not args.sweep and len(seeds) == 1
    if single and fmt == 'bag' and not scheduler and not resume:
        from hydro_rig_sim.emulator import make_emulator
        from hydro_rig_sim.rosbag.writer import check_output_dir
        from hydro_rig_sim.scenarios import load_scenario

        check_output_dir(Path(args.bag))
        emu = make_emulator(load_scenario(scenarios[0]), seeds[0], parameters=params,
                            sample_rate_hz=rate)
        res = write_offline_bag(args.bag, emu, args.duration, seeds[0], parameters=base,
                                ground_truth=not args.no_ground_truth, clock=not args.no_clock,
                                namespace=args.namespace)
        print(f'bag {res.path}: {res.ticks} ticks, {res.messages} messages, '
              f'{res.bytes / 1e6:.2f} MB in {res.wall_s:.2f} s '
              f'({res.duration_s / res.wall_s:.1f}x real time, {res.method} path)')
        return 0
    try:
        res = run_dataset(args.bag, scenarios, args.sweep, seeds, base=base,
                          duration=args.duration, sample_rate_hz=rate, jobs=args.jobs,
                          ground_truth=not args.no_ground_truth, clock=not args.no_clock,
                          namespace=args.namespace, command=shlex.join(sys.argv), fmt=fmt,
                          scheduler=scheduler, resume=resume)
    except DatasetInterrupted as stop:
        print(f'hydro_rig: {stop}', file=sys.stderr)
        return 128 + stop.signum
    failed = res.failed
    print(f'dataset {res.out_dir}: {len(res.rows) - len(failed)}/{len(res.rows)} bags in '
          f'{res.wall_s:.1f} s; index: {res.out_dir / "index.csv"}')
    if failed:
        print(f'hydro_rig: error: {len(failed)} case(s) failed, first: {failed[0]["case_id"]}: '
              f'{failed[0]["status"]}', file=sys.stderr)
        return 2
    return 0


def _overrides(params) -> dict:
    """Return ``{name: value}`` of the RigParameters fields that differ from the defaults."""
    if params is None:
        return {}
    from hydro_rig_sim.model import RigParameters

    default = RigParameters.defaults().as_dict()
    return {k: v for k, v in params.as_dict().items() if default.get(k) != v}
