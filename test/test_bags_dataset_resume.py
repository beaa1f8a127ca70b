"""
--resume on dataset directories changed between runs (hypothesis).

A random first run, random damage to the directory (index, records, outputs, leftovers), a
random second definition with --resume. The outcome is either exactly the cases asked, with
index, records and outputs agreeing, or a one-line refusal that left the directory as it was.
"""

import csv
import os
from pathlib import Path
import shutil
import tempfile

from hydro_rig_sim.bags.dataset import build_cases, run_dataset
from hydro_rig_sim.errors import BagError
from hypothesis import example, given, HealthCheck, settings, strategies as st
import pyarrow.parquet as pq
import pytest
from rosbags.rosbag2 import Reader
import yaml

definitions = st.fixed_dictionaries({
    'seeds': st.lists(st.integers(0, 4), min_size=1, max_size=3, unique=True),
    'sweep': st.sampled_from([None, {'beta': [0.3]}, {'beta': [0.3, 0.6]}]),
    'duration': st.sampled_from([0.01, 0.02]),
    'sample_rate_hz': st.sampled_from([1000.0, 500.0]),
    'fmt': st.sampled_from(['bag', 'parquet']),
})

DAMAGE = ('truncate index.yaml', 'garbage index.csv', 'delete index', 'delete a record',
          'truncate a record', 'delete an output', 'truncate an output file',
          'leftover partial', 'stale record of another case')


def _run(out, d, resume=False):
    return run_dataset(out, ['paper'], d['sweep'], d['seeds'], duration=d['duration'],
                       sample_rate_hz=d['sample_rate_hz'], fmt=d['fmt'], jobs=1,
                       progress=False, resume=resume)


def _asked(d):
    return build_cases(['paper'], d['sweep'], d['seeds'], duration=d['duration'],
                       sample_rate_hz=d['sample_rate_hz'], fmt=d['fmt'])


def _snapshot(out):
    return {str(p.relative_to(out)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(out.rglob('*')) if p.is_file() and p.name != '.lock'}


def _damage(out, kind, pick):
    records = sorted(out.glob('case_*.json'))
    record = records[pick % len(records)]
    outputs = [p for p in out.iterdir() if p.name in (record.stem, f'{record.stem}.parquet')]
    if not outputs and kind in ('delete an output', 'truncate an output file'):
        return
    output = outputs[0] if outputs else None
    if kind == 'truncate index.yaml' and (out / 'index.yaml').exists():
        text = (out / 'index.yaml').read_text()
        (out / 'index.yaml').write_text(text[:len(text) // 2])
    elif kind == 'garbage index.csv':
        (out / 'index.csv').write_text('case_id,status\ncase_0000,ok\ncase_0099,ok\n')
    elif kind == 'delete index':
        (out / 'index.csv').unlink(missing_ok=True)
        (out / 'index.yaml').unlink(missing_ok=True)
    elif kind == 'delete a record':
        record.unlink()
    elif kind == 'truncate a record':
        record.write_text(record.read_text()[:40])
    elif kind == 'delete an output':
        shutil.rmtree(output) if output.is_dir() else output.unlink()
    elif kind == 'truncate an output file':
        target = max(output.iterdir(), key=lambda p: p.stat().st_size) if output.is_dir() \
            else output
        os.truncate(target, target.stat().st_size // 2)
    elif kind == 'leftover partial':
        (out / '.partial-0123' / record.stem).mkdir(parents=True, exist_ok=True)
    elif kind == 'stale record of another case':     # a complete case of another dataset
        other = record.with_name('case_0042.json')
        if record != other:                           # (pick may hit the stale one itself)
            shutil.copy(record, other)


def _check_exact(out, d, res):
    asked = _asked(d)
    rows = list(csv.DictReader(open(out / 'index.csv', newline='')))
    index = yaml.safe_load((out / 'index.yaml').read_text())['cases']
    assert [r['case_id'] for r in rows] == [c.case_id for c in asked]
    assert [r['case_hash'] for r in rows] == [c.case_hash for c in asked]
    assert [r['definition'] for r in index] == [c.definition for c in asked]
    assert all(r['status'] == 'ok' for r in rows) and not res.failed
    expected = {'.lock', 'index.csv', 'index.yaml'} | ({'index.parquet'} if d['fmt'] ==
                                                       'parquet' else set())
    expected |= {c.bag_name for c in asked} | {f'{c.case_id}.json' for c in asked}
    assert {p.name for p in out.iterdir()} == expected
    ticks = round(d['duration'] * d['sample_rate_hz'])
    for case in asked:                       # what the outputs themselves say
        if d['fmt'] == 'bag':
            meta = yaml.safe_load((out / case.bag_name / 'metadata.yaml').read_text())
            custom = meta['rosbag2_bagfile_information']['custom_data']
            assert custom['hydro_rig_sim.case_hash'] == case.case_hash
            assert int(custom['hydro_rig_sim.seed']) == case.seed
            with Reader(out / case.bag_name) as reader:
                assert reader.message_count == ticks * 12
        else:
            table = pq.read_table(out / case.bag_name)
            assert table.schema.metadata[b'hydro_rig_sim.case_hash'] == case.case_hash.encode()
            assert table.num_rows == ticks + 1


ONE = {'seeds': [0], 'sweep': None, 'duration': 0.01, 'sample_rate_hz': 1000.0}


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@example(first={**ONE, 'fmt': 'parquet'}, second={**ONE, 'fmt': 'bag'}, same=False,
         damage=['delete a record'], pick=0)          # no index.parquet of the first run
@example(first={**ONE, 'fmt': 'bag'}, second={**ONE, 'fmt': 'bag'}, same=True, pick=1,
         damage=['stale record of another case'] * 2)
@given(first=definitions, second=definitions, same=st.booleans(),
       damage=st.lists(st.sampled_from(DAMAGE), max_size=3), pick=st.integers(0, 10))
def test_resume_runs_exactly_the_asked_cases_or_refuses_in_one_line(
        first, second, same, damage, pick):
    second = first if same else second
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'ds'
        _check_exact(out, first, _run(out, first))
        for kind in damage:
            if list(out.glob('case_*.json')):
                _damage(out, kind, pick)
        before = _snapshot(out)
        first_cases = {c.case_id: c.definition for c in _asked(first)}
        try:
            res = _run(out, second, resume=True)
        except BagError as err:
            text = str(err)
            assert text.startswith('--resume: ') and '\n' not in text
            assert _snapshot(out) == before              # a refusal touches nothing
            assert not same or 'stale record of another case' in damage
            return
        _check_exact(out, second, res)
        untouched = not damage
        differs = any(first_cases.get(c.case_id, c.definition) != c.definition
                      for c in _asked(second))
        assert not (untouched and differs), 'a case of another definition was kept or lost'


def test_other_seeds_a_changed_duration_or_sweep_are_refused(tmp_path):
    out = tmp_path / 'ds'
    d = {'seeds': [0, 1, 2, 3], 'sweep': None, 'duration': 0.01, 'sample_rate_hz': 1000.0,
         'fmt': 'bag'}
    _run(out, d)
    for change, why in (({'seeds': [10, 11, 12, 13]}, 'seed=0 on disk, 10 asked'),
                        ({'duration': 0.02}, 'duration_s=0.01 on disk, 0.02 asked'),
                        ({'sweep': {'beta': [0.3]}}, 'parameters=')):
        with pytest.raises(BagError, match=f'case_0000 is a different case: {why}'):
            _run(out, {**d, **change}, resume=True)
    with pytest.raises(BagError, match='holds case_0003, which is not among the 3 cases'):
        _run(out, {**d, 'seeds': [0, 1, 2]}, resume=True)


def test_a_truncated_index_is_rebuilt_from_the_records(tmp_path):
    out = tmp_path / 'ds'
    d = {'seeds': [0, 1, 2, 3], 'sweep': None, 'duration': 0.01, 'sample_rate_hz': 1000.0,
         'fmt': 'bag'}
    _run(out, d)
    (out / 'index.yaml').write_text('cases:\n- case_id: case_0000\n  seed: 10\n  status: ok\n- ca')
    (out / 'case_0002.json').unlink()                    # and one case is not complete
    res = _run(out, d, resume=True)
    _check_exact(out, d, res)
    assert [r['seed'] for r in yaml.safe_load((out / 'index.yaml').read_text())['cases']] == [
        0, 1, 2, 3]


def test_an_edited_scenario_file_is_refused_on_resume(tmp_path):
    from hydro_rig_sim.scenarios import scenario as scenario_module

    source = Path(scenario_module.__file__).with_name('paper.yaml').read_text()
    path = tmp_path / 'my.yaml'
    path.write_text(source)
    out = tmp_path / 'ds'
    run_dataset(out, [str(path)], None, [0, 1], duration=0.01, jobs=1, progress=False)
    path.write_text(source.replace('[[0.0, 1.1e6]]', '[[0.0, 1.0e6]]'))
    with pytest.raises(BagError, match='case_0000 is a different case: scenario_sha256='):
        run_dataset(out, [str(path)], None, [0, 1], duration=0.01, jobs=1, progress=False,
                    resume=True)
    path.write_text(source)                              # back as it was: nothing to run
    res = run_dataset(out, [str(path)], None, [0, 1], duration=0.01, jobs=1, progress=False,
                      resume=True)
    assert [r['status'] for r in res.rows] == ['ok', 'ok']
