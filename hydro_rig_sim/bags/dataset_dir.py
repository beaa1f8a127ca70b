"""
A dataset directory on disk: case records, atomic outputs, the lock, the index.

Every finished case leaves two things in ``OUT``: its output (``case_0007/`` bag or
``case_0007.parquet``) and its record ``case_0007.json``::

    {"case_id": "case_0007", "hash": "<16 hex>", "definition": {...},
     "files": {"case_0007/metadata.yaml": 1234, ...}, "result": {"ticks": ..., ...}}

``definition`` is the canonical description of the case (scenario and the sha256 of its
file, parameters, seed, duration, rate, format, topics options) and ``hash`` the sha256 of
its canonical JSON. A worker writes the output under ``.partial-<random>/``, renames it into
place, then writes the record (tmp + rename): a record exists only for a complete output,
and a case counts as done only if its record parses, its hash matches the case asked and
every file has the recorded size. Everything else (a missing, corrupt or stale record, a
file of another size, ``.partial-*`` leftovers) is incomplete: removed and run again.

The index files (``index.csv``, ``index.yaml``, ``index.parquet``) are always rebuilt from
the records; they are never read back. ``.lock`` is held with ``fcntl.flock`` while a run
uses the directory, so a second run on it is refused.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import hashlib
import json
import os
from pathlib import Path
import re
import shutil
import uuid

from hydro_rig_sim.errors import BagError

LOCK_NAME = '.lock'
PARTIAL_PREFIX = '.partial-'
_CASE_ENTRY = re.compile(r'^(case_\d{4,})(\.json|\.parquet)?$')


def canonical_json(doc) -> str:
    """JSON with sorted keys and no blanks (floats as repr: they round-trip exactly)."""
    return json.dumps(doc, sort_keys=True, separators=(',', ':'), allow_nan=False)


def definition_hash(definition: dict) -> str:
    """Return the first 16 hex digits of the sha256 of the canonical JSON of ``definition``."""
    return hashlib.sha256(canonical_json(definition).encode()).hexdigest()[:16]


def describe_difference(old: dict, new: dict) -> str:
    """Return ``"seed=0 on disk, 10 asked"`` for the first key in which two definitions differ."""
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f'{key}={old.get(key)!r} on disk, {new.get(key)!r} asked'
    return 'same definition'


def record_path(out: Path, case_id: str) -> Path:
    """Return the path of the record of ``case_id``."""
    return Path(out) / f'{case_id}.json'


def read_record(out: Path, case_id: str) -> dict | None:
    """Return the record of a case if it parses and is self-consistent, else None."""
    try:
        doc = json.loads(record_path(out, case_id).read_text())
        ok = (isinstance(doc, dict) and doc.get('case_id') == case_id
              and isinstance(doc.get('definition'), dict)
              and doc.get('hash') == definition_hash(doc['definition'])
              and isinstance(doc.get('files'), dict) and isinstance(doc.get('result'), dict))
    except (OSError, ValueError, TypeError, RecursionError):
        return None
    return doc if ok else None


def outputs_intact(out: Path, record: dict) -> bool:
    """Return whether every file of a record exists with its recorded size."""
    try:
        return bool(record['files']) and all(
            (Path(out) / name).stat().st_size == size for name, size in record['files'].items())
    except (OSError, TypeError, ValueError):
        return False


def done_record(out: Path, case_id: str, definition: dict) -> dict | None:
    """Return the record if the case is complete with this definition, else None."""
    record = read_record(out, case_id)
    if record is None or record['definition'] != definition:
        return None
    return record if outputs_intact(out, record) else None


def partial_dir(out: Path) -> Path:
    """Create and return a new private directory in ``out`` for one attempt at a case."""
    path = Path(out) / f'{PARTIAL_PREFIX}{uuid.uuid4().hex}'
    path.mkdir()
    return path


def publish(out: Path, tmp_dir: Path, output_name: str, record: dict) -> dict:
    """
    Move a finished output from ``tmp_dir`` into ``out``, then write its record (both atomic).

    ``record`` gets ``files`` (relative name -> size). If another attempt at the same case
    published first (a retried Dask task), its complete output is kept and this one dropped.
    Returns the record that is on disk.
    """
    out = Path(out)
    src, dst = tmp_dir / output_name, out / output_name
    files = ({f'{output_name}/{p.name}': p.stat().st_size for p in sorted(src.iterdir())}
             if src.is_dir() else {output_name: src.stat().st_size})
    record = dict(record, files=files)
    earlier = done_record(out, record['case_id'], record['definition'])
    if earlier is not None:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        return earlier
    remove_case(out, record['case_id'], output_name)
    try:
        os.rename(src, dst)
    except OSError as err:
        if err.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR, errno.ENOTDIR):
            raise
        _remove(dst)                      # a stale leftover appeared meanwhile
        os.rename(src, dst)
    tmp = tmp_dir / 'record.json'
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True, allow_nan=False))
    os.replace(tmp, record_path(out, record['case_id']))
    shutil.rmtree(tmp_dir, ignore_errors=True)
    return record


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        path.unlink(missing_ok=True)


def remove_case(out: Path, case_id: str, output_name: str) -> None:
    """Remove a case's record (first) and output (bag directory or file)."""
    _remove(record_path(out, case_id))
    _remove(Path(out) / output_name)
    for stray in (case_id, f'{case_id}.parquet'):   # an output of the other format
        _remove(Path(out) / stray)


def remove_partials(out: Path) -> None:
    """Remove the ``.partial-*`` attempts (only call it with the lock held)."""
    for entry in Path(out).glob(f'{PARTIAL_PREFIX}*'):
        _remove(entry)


def case_entries(out: Path) -> set[str]:
    """Return the case ids that have any entry (record, bag, Parquet file) in ``out``."""
    matches = (_CASE_ENTRY.match(entry.name) for entry in Path(out).iterdir())
    return {m.group(1) for m in matches if m}


def plan_resume(out: Path, cases: list) -> dict[str, dict]:
    """Return the rows of the complete cases; refuse a directory holding other cases."""
    asked = {c.case_id for c in cases}
    extra = sorted(case_entries(out) - asked)
    if extra:
        raise BagError(f'--resume: {out} holds {extra[0]}, which is not among the {len(cases)}'
                       ' cases asked (a different dataset); use a new directory')
    rows = {}
    for case in cases:
        record = read_record(out, case.case_id)
        if record is not None and record['definition'] != case.definition:
            raise BagError(f'--resume: {out / case.case_id} is a different case: '
                           f'{describe_difference(record["definition"], case.definition)}; '
                           'use a new directory')
        if record is not None and outputs_intact(out, record):
            rows[case.case_id] = case.row('ok', record['result'])
    for case in cases:                    # accepted: clear what is not complete
        if case.case_id not in rows:
            remove_case(out, case.case_id, case.bag_name)
    remove_partials(out)
    return rows


def reconcile(out: Path, cases: list, rows: dict, interrupted: bool) -> list[dict]:
    """Return the index rows as the disk has them: ok = a complete record, else removed."""
    remove_partials(out)
    ordered = []
    for case in cases:
        record = done_record(out, case.case_id, case.definition)
        if record is not None:
            ordered.append(case.row('ok', record['result']))
            continue
        remove_case(out, case.case_id, case.bag_name)
        row = rows.get(case.case_id)
        if row is None or row['status'] == 'ok':
            row = case.row('interrupted' if interrupted else 'failed: output missing')
        ordered.append(row)
    return ordered


class DirectoryLock:
    """``fcntl.flock`` on ``OUT/.lock`` for the duration of a run (refuses a second run)."""

    def __init__(self, out: Path):
        """Prepare the lock of dataset directory ``out`` (not taken yet)."""
        self.path = Path(out) / LOCK_NAME
        self._fd = None

    def __enter__(self):
        """Take the lock or raise a one-line ``BagError`` naming the holder's pid."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 32).decode(errors='replace').strip() or '?'
            os.close(fd)
            raise BagError(f'{self.path.parent} is in use by another dataset run (pid {holder});'
                           ' wait for it to end or use another directory') from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc):
        """Release the lock (the lock file stays; it holds no state)."""
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def write_index(out: Path, rows: list[dict], columns: list[str], header: dict,
                parquet: bool) -> None:
    """Write index.csv, index.yaml (``header`` + ``cases``) and index.parquet atomically."""
    import yaml

    out = Path(out)
    tmp = out / 'index.csv.tmp'
    with tmp.open('w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction='ignore')
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, out / 'index.csv')
    tmp = out / 'index.yaml.tmp'
    tmp.write_text(yaml.safe_dump({**header, 'cases': rows}, sort_keys=False))
    os.replace(tmp, out / 'index.yaml')
    if parquet:
        from .parquet import write_parquet_index

        write_parquet_index(out / 'index.parquet',
                            [{k: v for k, v in r.items() if k != 'definition'} for r in rows],
                            columns)
    else:             # an earlier --format parquet run's (resumed: none of its cases complete)
        (out / 'index.parquet').unlink(missing_ok=True)
