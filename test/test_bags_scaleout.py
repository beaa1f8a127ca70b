"""Datasets on Dask (a scheduler and a worker started here on loopback), resume, Parquet."""

import csv
import subprocess
import sys

from hydro_rig_sim.bags.dataset import run_dataset
from hydro_rig_sim.emulator import make_emulator
from hydro_rig_sim.errors import BagError
import numpy as np
from processes import start_dask, stop_dask
import pyarrow.parquet as pq
import pytest
from rosbags.rosbag2 import Reader


def _index(out):
    with open(out / 'index.csv') as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def dask_cluster(tmp_path_factory):
    """`dask scheduler` + one `dask worker` as subprocesses, loopback only."""
    from distributed import Client

    address, procs = start_dask(tmp_path_factory.mktemp('dask'))
    try:
        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=120)
        yield address
    finally:
        stop_dask(procs)


def test_sweep_through_a_dask_scheduler_and_resume(dask_cluster, tmp_path):
    out = tmp_path / 'ds'
    res = run_dataset(out, ['paper'], {'beta': [0.3, 0.6]}, [0, 1], duration=0.1,
                      scheduler=dask_cluster, progress=False)
    rows = _index(out)
    assert [r['case_id'] for r in rows] == [f'case_{i:04d}' for i in range(4)]
    assert all(r['status'] == 'ok' for r in rows) and not res.failed
    for r in rows:
        with Reader(out / r['bag']) as reader:
            assert reader.message_count == int(r['messages']) == 100 * 12
    # resume: case 1 unfinished (no metadata.yaml), case 2 replaced by a file: both are not
    # complete cases, so both are run again; case 0 and 3 are kept
    (out / 'case_0001' / 'metadata.yaml').unlink()
    blocked = out / 'case_0002'
    for item in blocked.iterdir():
        item.unlink()
    blocked.rmdir()
    blocked.write_text('not a bag')
    stamp = (out / 'case_0000' / 'case_0000_0.mcap').stat().st_mtime_ns
    res = run_dataset(out, ['paper'], {'beta': [0.3, 0.6]}, [0, 1], duration=0.1,
                      scheduler=dask_cluster, progress=False, resume=True)
    rows = {r['case_id']: r for r in _index(out)}
    assert (out / 'case_0000' / 'case_0000_0.mcap').stat().st_mtime_ns == stamp   # skipped
    assert not res.failed and all(r['status'] == 'ok' for r in rows.values())
    for case_id in ('case_0001', 'case_0002'):
        with Reader(out / case_id) as reader:
            assert reader.message_count == 100 * 12


def test_local_cluster_parquet_dataset(tmp_path):
    out = tmp_path / 'pq'
    run_dataset(out, ['paper'], None, [0, 1], duration=0.2, fmt='parquet', scheduler='local',
                jobs=1, progress=False)
    index = pq.read_table(out / 'index.parquet').to_pylist()
    assert [r['bag'] for r in index] == ['case_0000.parquet', 'case_0001.parquet']
    assert all(r['status'] == 'ok' for r in index)
    table = pq.read_table(out / 'case_0001.parquet')
    cols = table.column_names
    assert cols[:9] == ['t', 'x', 'v', 'p_a', 'p_b', 'q_a', 'q_b', 'p_prv', 'u_bdcv']
    assert {f'sensor_{n}' for n in ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b')} <= set(cols)
    assert table.num_rows == 201
    # the same numbers as the emulator's ticks with seed 1
    emu = make_emulator('paper', 1)
    ticks = [emu.tick() for _ in range(200)]
    data = table.to_pydict()
    assert data['sensor_q_a'][0] is None and data['prv_setpoint'][0] is None
    assert data['sensor_q_a'][1:] == [s.sensors['q_a'] for s in ticks]
    assert np.array_equal(data['p_a'][1:], [s.truth['p_a'] for s in ticks])
    assert data['t'][200] == pytest.approx(0.2) and data['x'][0] == 0.2


def test_bad_scheduler_and_format_are_one_line_errors(tmp_path):
    with pytest.raises(BagError, match='--format'):
        run_dataset(tmp_path / 'a', fmt='csv', progress=False)
    with pytest.raises(BagError, match='--scheduler'):
        run_dataset(tmp_path / 'b', duration=0.01, scheduler='nowhere:1', progress=False)


def test_cli_parquet_dataset_and_bad_scheduler(tmp_path):
    out = tmp_path / 'cli_pq'
    cmd = [sys.executable, '-m', 'hydro_rig_sim', 'simulate', '--scenario', 'paper',
           '--duration', '0.05', '--bag', str(out), '--format', 'parquet', '--seeds', '0,1']
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert pq.read_table(out / 'case_0001.parquet').num_rows == 51
    assert [r['status'] for r in _index(out)] == ['ok', 'ok']
    bad = subprocess.run(cmd[:-4] + ['--bag', str(tmp_path / 'x'), '--scheduler', 'nowhere'],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.count('\n') == 1
    assert bad.stderr.startswith('hydro_rig: error: --scheduler')
