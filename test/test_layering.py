"""
The package's layering: every import points down a layer, and no module imports itself back.

Every module of ``hydro_rig_sim`` is parsed with :mod:`ast` (imports inside functions and
``TYPE_CHECKING`` blocks count too, since they are imports all the same). :data:`LAYERS` lists
the layers, lowest first; a module belongs to the entry (package or module) with the longest
prefix that names it. A module may import lower layers and its own entry, never a higher layer
nor (except in the lowest and the highest layer) a sibling entry of its own layer: the node
shell (``ros``) and the bag tools (``bags``) do not know each other. The import graph between
modules has no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys
from typing import Dict, Iterable, List, Set, Tuple

import pytest

PACKAGE = 'hydro_rig_sim'
ROOT = Path(__file__).resolve().parents[1]

#: Lowest first. Names are relative to the package ('' is the package itself).
LAYERS: Tuple[Tuple[str, ...], ...] = (
    ('', 'units', 'numba_cache', 'constants', 'errors', 'bounds', 'yaml_files', 'extras',
     'random_streams'),
    ('model',),
    ('sensors', 'faults', 'parameter_files'),
    ('scenarios',),
    ('emulator', 'lockstep_barrier'),
    ('run',),
    ('simulation', 'analysis', 'plotting'),
    ('interface',),
    ('rosbag',),
    ('ros', 'bags'),
    ('calibration',),
    ('cli', 'bags.__main__', '__main__', 'testing', 'resonance', 'friction_figures'),
)


def module_files(root: Path = ROOT) -> Dict[str, Tuple[Path, bool]]:
    """Return {dotted module name: (file, is_package)} for every module of the package."""
    modules = {}
    for path in sorted((root / PACKAGE).rglob('*.py')):
        parts = list(path.relative_to(root).with_suffix('').parts)
        is_package = parts[-1] == '__init__'
        if is_package:
            parts = parts[:-1]
        modules['.'.join(parts)] = (path, is_package)
    return modules


def imported_names(tree: ast.AST, name: str, is_package: bool) -> Iterable[str]:
    """Yield every dotted name an import statement anywhere in ``tree`` may refer to."""
    here = name.split('.') if is_package else name.split('.')[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                module = '.'.join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ''
            yield module
            for alias in node.names:                 # "from pkg import submodule"
                yield f'{module}.{alias.name}'


def import_graph(root: Path = ROOT) -> Dict[str, Set[str]]:
    """Return {module: modules of the package it imports}."""
    modules = module_files(root)
    graph = {}
    for name, (path, is_package) in modules.items():
        tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
        graph[name] = {target for target in imported_names(tree, name, is_package)
                       if target in modules and target != name}
    return graph


def entry_of(module: str) -> Tuple[int, str]:
    """Return (index in LAYERS, entry) of the longest entry naming ``module``."""
    relative = module[len(PACKAGE) + 1:] if module != PACKAGE else ''
    best, best_entry = None, None
    for index, layer in enumerate(LAYERS):
        for prefix in layer:
            matches = (relative == prefix or relative.startswith(prefix + '.')
                       if prefix else relative == '')
            if matches and (best_entry is None or len(prefix) > len(best_entry)):
                best, best_entry = index, prefix
    if best is None:
        raise LookupError(f'{module}: in no layer of LAYERS (add it)')
    return best, best_entry


def layer_of(module: str) -> int:
    """Return the index in LAYERS of ``module``."""
    return entry_of(module)[0]


def wrong_way(source: str, target: str) -> bool:
    """Tell whether ``source`` importing ``target`` goes up a layer or sideways to a sibling."""
    if source.startswith(target + '.'):        # a package's __init__ is its submodules' parent
        return False
    (low, low_entry), (high, high_entry) = entry_of(source), entry_of(target)
    if high != low:
        return high > low
    return low_entry != high_entry and 0 < low < len(LAYERS) - 1


def upward_imports(graph: Dict[str, Set[str]]) -> List[str]:
    """Return 'a -> b' for every import up a layer or between siblings of one layer."""
    return sorted(f'{source} -> {target}' for source, targets in graph.items()
                  for target in targets if wrong_way(source, target))


def cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Return the strongly connected components of more than one module (Tarjan)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    found: List[List[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_every_module_has_a_layer():
    for module in module_files():
        layer_of(module)


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_imports_point_down():
    assert upward_imports(import_graph()) == []


def test_the_interface_and_the_bag_code_load_no_rclpy():
    """The interface tables, rosbag2 I/O and the offline bags import message packages only."""
    modules = ['interface.topics', 'interface.messages', 'interface.diagnostics',
               'rosbag.writer', 'rosbag.mcap_bulk', 'rosbag.recovery', 'bags.offline',
               'bags.parquet', 'bags.dataset']
    code = ('import sys\n' + ''.join(f'import {PACKAGE}.{m}\n' for m in modules)
            + "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'"
            + f" or m.split('.')[:2] == ['{PACKAGE}', 'ros']))")
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[]'


def test_the_check_catches_an_upward_import_and_a_cycle(tmp_path):
    """A planted upward import (model -> ros), a sideways one and a cycle are all reported."""
    package = tmp_path / PACKAGE
    for folder in ('model', 'ros', 'bags'):
        (package / folder).mkdir(parents=True)
        (package / folder / '__init__.py').write_text('')
    (package / '__init__.py').write_text('')
    (package / 'model' / 'plant.py').write_text(
        'def f():\n    from hydro_rig_sim.ros.node import Node\n')
    (package / 'ros' / 'node.py').write_text('from . import app\n')
    (package / 'ros' / 'app.py').write_text('from .node import x\n')
    (package / 'bags' / 'offline.py').write_text('import hydro_rig_sim.ros.app\n')
    graph = import_graph(tmp_path)
    assert upward_imports(graph) == ['hydro_rig_sim.bags.offline -> hydro_rig_sim.ros.app',
                                     'hydro_rig_sim.model.plant -> hydro_rig_sim.ros.node']
    assert cycles(graph) == [['hydro_rig_sim.ros.app', 'hydro_rig_sim.ros.node']]


def test_a_module_outside_the_layers_is_refused():
    with pytest.raises(LookupError, match='in no layer'):
        layer_of(f'{PACKAGE}.unheard_of')
