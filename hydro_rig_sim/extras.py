"""
Optional features and the pip extras that bring them (setup.py's ``extras_require``).

A feature whose extra is not installed fails in one line naming the extra, e.g.
``Parquet output needs pyarrow, which is not installed: pip install "hydro_rig_sim[parquet]"``,
never with an import traceback.  Call :func:`require` before the feature does any work, so
that nothing is written when it cannot run.
"""

from __future__ import annotations

import importlib.util

from hydro_rig_sim.errors import HydroRigError

#: feature -> (extra, top-level modules it imports, what the message calls it).
FEATURES = {
    'foxglove': ('foxglove', ('foxglove',), 'The Foxglove live view (foxglove.port)'),
    'dask': ('dask', ('dask', 'distributed'), 'Running a dataset on Dask (--scheduler)'),
    'parquet': ('parquet', ('pyarrow',), 'Parquet output (--format parquet)'),
}


class MissingExtraError(HydroRigError):
    """An optional feature was asked for, but its pip extra is not installed."""


def require(feature: str) -> None:
    """Raise :class:`MissingExtraError` (one line) if ``feature``'s extra is not installed."""
    extra, modules, title = FEATURES[feature]
    for module in modules:
        if importlib.util.find_spec(module) is None:
            raise MissingExtraError(f'{title} needs {module}, which is not installed: '
                                    f'pip install "hydro_rig_sim[{extra}]"')
