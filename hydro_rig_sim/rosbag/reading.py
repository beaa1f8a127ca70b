"""Reading a finished bag: the directory a bag argument names, the ambient of its pressures."""

from __future__ import annotations

import math
from pathlib import Path

from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.errors import BagError, one_line

#: The custom-data key of ``metadata.yaml`` that holds the ambient pressure [Pa] the bag's
#: absolute pressures (FluidPressure) were written with.
AMBIENT_KEY = 'hydro_rig_sim.ambient_pressure_pa'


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


def ambient_pressure(bag_dir: Path) -> float:
    """
    Return the ambient pressure [Pa] the absolute pressures of the bag in ``bag_dir`` hold.

    AMBIENT_KEY of the custom data in its ``metadata.yaml``; ATMOSPHERIC_PRESSURE if there is
    no such key. A value that is not a finite number is a BagError naming the bag and the key:
    gauge pressures taken with a wrong ambient would be off by the difference throughout.
    """
    import yaml
    from hydro_rig_sim.yaml_files import load_text

    try:
        info = load_text((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        custom = info.get('custom_data') or {}
    except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError) as err:
        raise BagError(f'{bag_dir}: cannot read metadata.yaml ({one_line(err)})') from None
    if not isinstance(custom, dict):
        raise BagError(f'{bag_dir}: custom_data in metadata.yaml is not a mapping')
    if AMBIENT_KEY not in custom:
        return ATMOSPHERIC_PRESSURE
    text = custom[AMBIENT_KEY]
    try:
        value = math.nan if isinstance(text, bool) else float(text)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        raise BagError(f'{bag_dir}: {AMBIENT_KEY} in metadata.yaml is {text!r}, not a '
                       'number of Pa')
    return value
