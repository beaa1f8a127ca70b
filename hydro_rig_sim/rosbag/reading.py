"""Reading a finished bag: the directory that a bag argument names."""

from __future__ import annotations

from pathlib import Path

from hydro_rig_sim.errors import BagError


def bag_directory(path: Path | str) -> Path:
    """
    Return the bag directory that ``path`` names: the directory itself, or the one of its .mcap.

    BagError (one line) if nothing is there or it has no ``metadata.yaml`` (written only when a
    recording is finished, see :mod:`hydro_rig_sim.rosbag.writer`).
    """
    path = Path(path)
    if path.is_file() and path.suffix == '.mcap':
        path = path.parent
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if not (path / 'metadata.yaml').exists():
        raise BagError(f'{path}: no metadata.yaml (not a finished bag; a crashed recording can '
                       'be repaired with: hydro_rig record --recover DIR)')
    return path
