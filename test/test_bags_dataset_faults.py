"""Datasets under faults: signals, a lost Dask scheduler or worker, two runs, no scheduler."""

import contextlib
import csv
import gc
import json
import os
import signal
import subprocess
import sys
import threading

from hydro_rig_sim.bags.dataset import DatasetInterrupted, run_dataset
from hydro_rig_sim.errors import BagError
from processes import free_port, start_dask, stop_dask
import psutil
import pytest
from rosbags.rosbag2 import Reader
from waiting import wait_until
import yaml

#: Hang detection only (a loaded two-core machine): the figures are in bench_dataset.py.
TIMEOUT = 300.0


def index_rows(out):
    with open(out / 'index.csv', newline='') as f:
        return list(csv.DictReader(f))


def assert_consistent(out, n_cases):
    """Check the index lists every case: ok rows are complete cases, the others left nothing."""
    rows = index_rows(out)
    assert [r['case_id'] for r in rows] == [f'case_{i:04d}' for i in range(n_cases)]
    assert not list(out.glob('.partial-*'))
    for row in rows:
        record_file = out / f"{row['case_id']}.json"
        if row['status'] == 'ok':
            record = json.loads(record_file.read_text())
            assert record['hash'] == row['case_hash']
            assert record['definition']['seed'] == int(row['seed'])
            with Reader(out / row['bag']) as reader:
                assert reader.message_count == int(row['messages'])
            info = yaml.safe_load((out / row['bag'] / 'metadata.yaml').read_text())
            custom = info['rosbag2_bagfile_information']['custom_data']
            assert custom['hydro_rig_sim.case_hash'] == row['case_hash']
        else:
            assert not record_file.exists() and not (out / row['bag']).exists()
    return rows


def dataset_cmd(out, seeds, *extra):
    return [sys.executable, '-m', 'hydro_rig_sim', 'simulate', '--scenario', 'paper',
            '--bag', str(out), '--seeds', seeds, *extra]


# --------------------------------------------------------------------------------------------
# signals (item 8)
# --------------------------------------------------------------------------------------------

def processes_marked(mark):
    """Return the live processes whose environment holds ``mark`` (a run and its children)."""
    found = []
    for proc in psutil.process_iter():
        try:
            if proc.environ().get('HYDRO_RIG_TEST_MARK') == mark:
                found.append(proc)
        except (psutil.Error, OSError):
            pass                                          # gone, or not ours to read
    return found


@pytest.mark.parametrize('signum, state, executor', [
    (signal.SIGINT, 'running', 'pool'), (signal.SIGTERM, 'running', 'pool'),
    (signal.SIGTERM, 'starting', 'pool'), (signal.SIGINT, 'running', 'local')])
def test_signal_stops_the_run_writes_a_true_index_and_leaves_no_process(
        tmp_path, signum, state, executor):
    out = tmp_path / 'ds'
    mark = str(tmp_path)
    extra = ['--scheduler', 'local'] if executor == 'local' else []
    proc = subprocess.Popen(dataset_cmd(out, '0-59', '--duration', '1', '--jobs', '2', *extra),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=dict(os.environ,
                                                             HYDRO_RIG_TEST_MARK=mark))
    started = out / ('case_0000.json' if state == 'running' else '.lock')
    try:
        wait_until(lambda: started.exists() or proc.poll() is not None, f'{started.name}',
                   TIMEOUT)
        if state == 'running':
            assert len(psutil.Process(proc.pid).children(recursive=True)) >= 2   # workers
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)                   # Ctrl-C reaches the whole group
        else:
            proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signum, stderr
    assert 'Traceback' not in stderr
    lines = [ln for ln in stderr.replace('\r', '\n').splitlines() if ln.startswith('hydro_rig')]
    assert len(lines) == 1 and 'interrupted by SIG' in lines[0]
    _, alive = psutil.wait_procs(processes_marked(mark), timeout=TIMEOUT)
    assert not alive, f'orphaned: {alive}'
    if not out.exists():                                  # stopped before the first case
        assert state == 'starting'
        return
    rows = assert_consistent(out, 60)
    done = [r for r in rows if r['status'] == 'ok']
    assert len(done) < 60                                 # pending cases were cancelled
    assert {r['status'] for r in rows} <= {'ok', 'interrupted'}
    if state == 'starting':
        return
    assert done
    # the next --resume runs exactly the rest
    resumed = subprocess.run(dataset_cmd(out, '0-59', '--duration', '1', '--jobs', '1',
                                         '--resume'),
                             capture_output=True, text=True, timeout=TIMEOUT * 2)
    assert resumed.returncode == 0, resumed.stderr
    assert all(r['status'] == 'ok' for r in assert_consistent(out, 60))


def test_sigterm_while_a_worker_is_spawned_waits_for_the_spawn(tmp_path, monkeypatch, capfd):
    """
    SIGTERM between starting a pool worker and handing it its start-up data: no traceback.

    The signal is sent at that moment of the first spawn (after multiprocessing's
    spawnv_passfds). Raised there, it left that worker to die on "EOFError: Ran out of input"
    with a traceback on the shared stderr (seen on a fresh-clone CI run).
    """
    import multiprocessing.util

    real, spawned = multiprocessing.util.spawnv_passfds, []

    def spawn_then_sigterm(path, args, passfds):
        pid = real(path, args, passfds)
        if not spawned and any(b'spawn_main' in os.fsencode(a) for a in args):  # not the tracker
            spawned.append(pid)
            os.kill(os.getpid(), signal.SIGTERM)
        return pid

    monkeypatch.setattr(multiprocessing.util, 'spawnv_passfds', spawn_then_sigterm)
    out = tmp_path / 'ds'
    try:
        run_dataset(out, ['paper'], None, list(range(8)), duration=0.05, jobs=2,
                    progress=False)
    except DatasetInterrupted as err:
        signum = err.signum
    else:
        pytest.fail('the run was not interrupted')
    assert signum == signal.SIGTERM and spawned
    gc.collect()          # an interrupted spawn's pipe to its worker closes with its Popen
    with contextlib.suppress(psutil.NoSuchProcess):
        psutil.Process(spawned[0]).wait(60)             # the worker that was being spawned
    assert 'Traceback' not in capfd.readouterr().err
    if out.exists():
        assert_consistent(out, 8)


# --------------------------------------------------------------------------------------------
# two runs on one directory (item 10), unreachable scheduler (item 13)
# --------------------------------------------------------------------------------------------

def test_a_second_run_on_a_directory_in_use_is_refused(tmp_path):
    out = tmp_path / 'ds'
    first = subprocess.Popen(dataset_cmd(out, '0-29', '--duration', '1', '--jobs', '1',
                                         '--resume'),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: (out / 'case_0000.json').exists() or first.poll() is not None,
                   'the first run under way', TIMEOUT)
        second = subprocess.run(dataset_cmd(out, '0-29', '--duration', '1', '--jobs', '1',
                                            '--resume'),
                                capture_output=True, text=True, timeout=TIMEOUT)
        _, stderr = first.communicate(timeout=TIMEOUT * 2)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 2
    assert second.stderr.count('\n') == 1 and 'in use by another dataset run' in second.stderr
    assert f'pid {first.pid}' in second.stderr
    assert first.returncode == 0, stderr                  # nothing of it was deleted
    assert all(r['status'] == 'ok' for r in assert_consistent(out, 30))


def test_a_held_lock_refuses_the_run_and_it_touches_nothing(tmp_path):
    from hydro_rig_sim.bags.dataset_dir import DirectoryLock

    out = tmp_path / 'ds'
    out.mkdir()
    with DirectoryLock(out):
        with pytest.raises(BagError, match=f'pid {os.getpid()}'):
            run_dataset(out, ['paper'], None, [0], duration=0.01, jobs=1, progress=False,
                        resume=True)
    assert sorted(p.name for p in out.iterdir()) == ['.lock']
    run_dataset(out, ['paper'], None, [0], duration=0.01, jobs=1, progress=False, resume=True)
    assert_consistent(out, 1)


def test_unreachable_scheduler_creates_nothing(tmp_path):
    import dask
    import distributed  # noqa: F401 - loads its config, which dask.config.set must not replace

    out = tmp_path / 'ds'
    with dask.config.set({'distributed.comm.timeouts.connect': '1s'}):
        with pytest.raises(BagError, match='--scheduler .* cannot connect'):
            run_dataset(out, ['paper'], None, [0, 1], duration=0.01, progress=False,
                        scheduler=f'tcp://127.0.0.1:{free_port()}')
    assert not out.exists()
    run_dataset(out, ['paper'], None, [0, 1], duration=0.01, jobs=1, progress=False)
    assert_consistent(out, 2)


# --------------------------------------------------------------------------------------------
# Dask: the scheduler or a worker dies (item 9)
# --------------------------------------------------------------------------------------------

def test_killed_scheduler_marks_only_unfinished_cases_failed_and_resume_runs_them(tmp_path):
    from distributed import Client

    address, procs = start_dask(tmp_path)
    out = tmp_path / 'ds'
    try:
        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=TIMEOUT)
        run = subprocess.Popen(dataset_cmd(out, '0-39', '--duration', '1', '--scheduler',
                                           address),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_until(lambda: (out / 'case_0001.json').exists() or run.poll() is not None,
                   'two complete cases', TIMEOUT)
        procs[0].kill()                                   # the scheduler dies mid-run
        _, stderr = run.communicate(timeout=TIMEOUT)
    finally:
        stop_dask(procs)
    assert run.returncode == 2, stderr
    assert 'Traceback' not in stderr
    lines = [ln for ln in stderr.replace('\r', '\n').splitlines() if ln.startswith('hydro_rig')]
    assert len(lines) == 1 and 'case(s) failed' in lines[0], stderr
    # the worker may finish its running case after the client gave up: the disk decides
    rows = index_rows(out)
    ok = [r for r in rows if r['status'] == 'ok']
    assert len(ok) >= 2 and len(ok) < 40
    for row in ok:
        assert (out / f"{row['case_id']}.json").exists()
    lost = [r['status'] for r in rows if r['status'] != 'ok']
    assert all(s == 'failed: FutureCancelledError: scheduler-connection-lost' for s in lost)
    resumed = subprocess.run(dataset_cmd(out, '0-39', '--duration', '1', '--jobs', '2',
                                         '--resume'),
                             capture_output=True, text=True, timeout=TIMEOUT * 2)
    assert resumed.returncode == 0, resumed.stderr
    assert all(r['status'] == 'ok' for r in assert_consistent(out, 40))


def test_a_worker_killed_mid_case_is_retried_under_a_fresh_name(tmp_path):
    from distributed import Client, LocalCluster

    out = tmp_path / 'ds'
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pid = next(iter(client.run(os.getpid).values()))
        result = {}
        runner = threading.Thread(target=lambda: result.update(res=run_dataset(
            out, ['paper'], None, list(range(6)), duration=3.0, progress=False,
            scheduler=cluster.scheduler_address)))
        runner.start()
        wait_until(lambda: any(out.glob('.partial-*/case_*')) or not runner.is_alive(),
                   'a case being written', TIMEOUT)
        os.kill(pid, signal.SIGKILL)                      # the nanny starts a new worker
        runner.join(TIMEOUT)
        assert not runner.is_alive()
    assert not result['res'].failed, result['res'].failed
    assert all(r['status'] == 'ok' for r in assert_consistent(out, 6))
