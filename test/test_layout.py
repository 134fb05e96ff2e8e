"""
Package layout rules (issue 11), checked on the source tree without DDS.

Every import counts, at module level and inside functions: no import cycle
between files, ``core/`` imports nothing outside ``core/`` and no rclpy,
nothing outside ``nodes/`` imports a node module (``mjopd_ros.nodes.*``; the
worker composition ``nodes.worker`` puts the three node classes in one process,
like a component container), and no module has more than :data:`MAX_LINES` lines.

Issue 28 (item 5): no function has more than :data:`MAX_FUNCTION_LINES` lines and
no class more than :data:`MAX_CLASS_LINES`, its own docstring excluded, apart from
the :data:`EXEMPT` ones, which must still be over (so the list only shrinks).
Print today's counts with ``.venv/bin/python test/test_layout.py`` (docs/code-layout.md).
"""

import ast
from pathlib import Path
import sys

PACKAGE = 'mjopd_ros'
ROOT = Path(__file__).resolve().parent.parent / PACKAGE
MAX_LINES = 600
MAX_FUNCTION_LINES = 60
MAX_CLASS_LINES = 400
# The counts docs/code-layout.md reports: modules this close to MAX_LINES.
NEAR_LINES = (450, 500)

# Being split by their owners (issue 28): each entry must still be over its limit
# (test_exempt_definitions_are_still_over_the_limit), so remove it once it is not.
EXEMPT = frozenset()

# Modules outside core/ that core/ may import: the standard library and numerics.
CORE_THIRD_PARTY = frozenset(('numpy', 'scipy', 'numba'))
# The folders (and top-level modules) from the bottom up: each may import only its own
# layer and the layers below it (README "Code layout"); cli.args, the argparse types,
# may be imported from anywhere, and so may the package's __init__ (its version).
LAYERS = (
    ('core',),
    ('robots',),
    ('interface',),
    ('config',),
    ('bag', 'params.rcl_yaml', 'params.gains', 'params.ros2_control', 'report.tables',
     'report.robustness', 'report.settings', 'study'),
    ('params.files', 'report.figures', 'report.motion', 'report.run'),
    ('ros',),
    ('client',),
    ('graph.processes',),
    ('graph.bringup', 'graph.netns'),
    ('tuner', 'replay', 'report.evaluate', 'bench'),
    ('cli', 'demo'),
    ('nodes',),
)
ANYWHERE = frozenset((f'{PACKAGE}.cli.args', PACKAGE))
ROS_PACKAGES = frozenset((
    'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs', 'sensor_msgs',
    'trajectory_msgs', 'rosgraph_msgs', 'diagnostic_msgs', 'rosidl_runtime_py'))


def module_name(path, root=ROOT):
    """
    Return the dotted module name of a source file under ``root``.

    ``__init__.py`` names its package.
    """
    parts = list(path.relative_to(root.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def source_files(root=ROOT):
    """Return every ``.py`` file of the package, sorted."""
    return sorted(p for p in root.rglob('*.py') if '__pycache__' not in p.parts)


def _resolve(name, level, current, is_package):
    """Return the absolute module name of a (possibly relative) import."""
    if not level:
        return name
    base = current.split('.')
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (level - 1)]
    return '.'.join(base + ([name] if name else []))


def imports_of(path, root=ROOT, modules=None):
    """
    Return every module name an imported file refers to, inside functions too.

    ``from a import b`` yields ``a.b`` when ``a.b`` is a module of the package,
    else ``a``.
    """
    current = module_name(path, root)
    is_package = path.name == '__init__.py'
    if modules is None:
        modules = {module_name(p, root) for p in source_files(root)}
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module or '', node.level, current, is_package)
            for alias in node.names:
                candidate = f'{base}.{alias.name}'
                found.add(candidate if candidate in modules else base)
    return found


def internal_graph(root=ROOT):
    """Return ``{module: set of package modules it imports}``."""
    modules = {module_name(p, root): p for p in source_files(root)}
    graph = {}
    for name, path in modules.items():
        edges = set()
        for target in imports_of(path, root, modules):
            # An import of a.b.c depends on the deepest package module named by it.
            while target and target not in modules:
                target = target.rpartition('.')[0]
            if target and target != name:
                edges.add(target)
        graph[name] = edges
    return graph


def _is_parent_package(importer, target):
    """Return True if ``target`` is a package that contains ``importer``."""
    return importer.startswith(target + '.')


def cycles(graph):
    """
    Return the strongly connected components of more than one module (Tarjan).

    A submodule's import of its own package's ``__init__`` (re-export
    packages) is not counted: importing ``a.b`` runs ``a`` first anyway.
    """
    index, low, stack, on_stack, result = {}, {}, [], set(), []
    counter = [0]

    def edges(node):
        return [t for t in graph[node] if not _is_parent_package(node, t)]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for target in edges(node):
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
                result.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return result


def _is_stdlib(top):
    return top in sys.stdlib_module_names or top == '__future__'


def core_violations(root=ROOT):
    """Return ``importer -> target`` for every import of core/ that leaves core/ and numerics."""
    bad = []
    for path in source_files(root / 'core'):
        for target in imports_of(path, root):
            top = target.split('.')[0]
            if top == PACKAGE:
                ok = target == f'{PACKAGE}.core' or target.startswith(f'{PACKAGE}.core.')
            else:
                ok = top in CORE_THIRD_PARTY or (_is_stdlib(top) and top not in ROS_PACKAGES)
            if not ok:
                bad.append(f'{module_name(path, root)} -> {target}')
    return bad


def node_imports(root=ROOT):
    """Return ``importer -> node module`` for every import of a node module from outside."""
    nodes = f'{PACKAGE}.nodes.'
    return sorted(f'{importer} -> {target}'
                  for importer, targets in internal_graph(root).items()
                  for target in targets
                  if target.startswith(nodes) and not importer.startswith(nodes))


def long_modules(root=ROOT, limit=MAX_LINES):
    """Return ``{module: lines}`` of the modules over ``limit`` lines."""
    return {module_name(p, root): n for p in source_files(root)
            if (n := len(p.read_text().splitlines())) > limit}


def _docstring_lines(node):
    """Return how many lines the docstring of a function or class spans (0: none)."""
    first = node.body[0] if node.body else None
    if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str)):
        return first.end_lineno - first.lineno + 1
    return 0


def definition_sizes(root=ROOT):
    """
    Return ``{qualified name: (kind, lines)}`` of every function and class of the package.

    ``kind`` is ``'function'`` (methods, nested functions, ``async def``) or
    ``'class'``; ``lines`` runs from the ``def``/``class`` line to its last
    line (``end_lineno - lineno + 1``, decorators not counted) minus the lines
    of its own docstring. A nested function counts in its own entry and in its
    enclosing one's.
    """
    sizes = {}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f'{prefix}.{child.name}'
                kind = 'class' if isinstance(child, ast.ClassDef) else 'function'
                lines = child.end_lineno - child.lineno + 1 - _docstring_lines(child)
                sizes[name] = (kind, lines)
                visit(child, name)
            else:
                visit(child, prefix)

    for path in source_files(root):
        visit(ast.parse(path.read_text(), str(path)), module_name(path, root))
    return sizes


def long_definitions(root=ROOT, function_limit=MAX_FUNCTION_LINES,
                     class_limit=MAX_CLASS_LINES):
    """Return ``{qualified name: lines}`` of the functions and classes over their limit."""
    limits = {'function': function_limit, 'class': class_limit}
    return {name: lines for name, (kind, lines) in definition_sizes(root).items()
            if lines > limits[kind]}


def layout_counts(root=ROOT):
    """
    Return the counts docs/code-layout.md reports, each with its offenders.

    ``{label: {name: lines}}``: functions over :data:`MAX_FUNCTION_LINES`,
    classes over :data:`MAX_CLASS_LINES`, modules over each of
    :data:`NEAR_LINES` and over :data:`MAX_LINES`.
    """
    sizes = definition_sizes(root)
    counts = {}
    for kind, label, limit in (('function', 'functions', MAX_FUNCTION_LINES),
                               ('class', 'classes', MAX_CLASS_LINES)):
        counts[f'{label} > {limit} lines'] = {
            name: lines for name, (k, lines) in sizes.items() if k == kind and lines > limit}
    for limit in (*NEAR_LINES, MAX_LINES):
        counts[f'modules > {limit} lines'] = long_modules(root, limit)
    return counts


def main(argv=None):
    """
    Print the layout counts: ``.venv/bin/python test/test_layout.py [PACKAGE_DIR]``.

    ``PACKAGE_DIR`` is a ``mjopd_ros`` folder (default: this tree's), e.g. one
    exported from an older commit with ``git archive``.
    """
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]).resolve() if argv else ROOT
    print(f'{len(source_files(root))} modules in {root.name}/')
    for label, found in layout_counts(root).items():
        print(f'{label}: {len(found)}')
        for name, lines in sorted(found.items(), key=lambda item: (-item[1], item[0])):
            exempt = '  (exempt)' if name in EXEMPT else ''
            print(f'  {lines:4d}  {name}{exempt}')


def layer_of(module):
    """
    Return the index in :data:`LAYERS` of a package module (None: not listed).

    A layer entry names a folder or top-level module (``tuner``) or one module of a
    folder (``report.tables``); the more specific entry wins.
    """
    parts = module.split('.')[1:]
    for key in ('.'.join(parts[:2]), parts[0] if parts else None):
        for index, layer in enumerate(LAYERS):
            if key in layer:
                return index
    # A folder split across layers (report/): its package __init__ sits lowest.
    below = [i for i, layer in enumerate(LAYERS) for entry in layer
             if parts and entry.startswith(parts[0] + '.')]
    return min(below, default=None)


def layer_violations(root=ROOT):
    """Return ``importer -> target`` for every import of a higher layer (or an unlisted one)."""
    bad = []
    for importer, targets in sorted(internal_graph(root).items()):
        if importer == PACKAGE:
            continue
        own = layer_of(importer)
        for target in sorted(targets):
            if target in ANYWHERE:
                continue
            other = layer_of(target)
            if own is None or other is None or other > own:
                bad.append(f'{importer} -> {target}')
    return bad


def unlisted_modules(root=ROOT):
    """Return the modules of the package that belong to no layer."""
    return sorted(m for m in internal_graph(root) if m != PACKAGE and layer_of(m) is None)


def test_every_module_has_a_layer():
    assert unlisted_modules() == []


def test_no_import_cycle():
    assert cycles(internal_graph()) == []


def test_each_layer_imports_only_layers_below():
    assert layer_violations() == []


def test_core_imports_only_core_and_numerics():
    assert core_violations() == []


def test_nothing_imports_a_node_module():
    assert node_imports() == []


def test_no_module_over_the_line_limit():
    assert long_modules() == {}


def test_no_function_or_class_over_its_limit():
    over = long_definitions()
    assert {name: lines for name, lines in over.items() if name not in EXEMPT} == {}


def test_exempt_definitions_are_still_over_the_limit():
    # An owner who splits (or renames) an exempt definition removes its EXEMPT entry.
    over = long_definitions()
    assert sorted(name for name in EXEMPT if name not in over) == []


# The checks above must be able to fail: each one on a tree made to break it.
def _tree(tmp_path, files):
    root = tmp_path / PACKAGE
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    for folder in [root, *[p for p in root.rglob('*') if p.is_dir()]]:
        (folder / '__init__.py').touch()
    return root


def test_cycle_inside_a_function_is_found(tmp_path):
    root = _tree(tmp_path, {
        'a.py': 'from mjopd_ros import b\n',
        'b.py': 'def f():\n    from mjopd_ros.c import x\n',
        'c.py': 'import mjopd_ros.a\nx = 1\n',
    })
    assert cycles(internal_graph(root)) == [['mjopd_ros.a', 'mjopd_ros.b', 'mjopd_ros.c']]


def test_relative_imports_resolve(tmp_path):
    root = _tree(tmp_path, {
        'pkg/one.py': 'from . import two\nfrom .two import y\n',
        'pkg/two.py': 'from ..top import z\ny = 1\n',
        'top.py': 'z = 1\n',
    })
    graph = internal_graph(root)
    assert graph['mjopd_ros.pkg.one'] == {'mjopd_ros.pkg.two'}
    assert graph['mjopd_ros.pkg.two'] == {'mjopd_ros.top'}


def test_package_reexports_are_no_cycle(tmp_path):
    root = _tree(tmp_path, {
        'bag/__init__.py': 'from mjopd_ros.bag.reader import read\n',
        'bag/reader.py': 'from mjopd_ros.bag import layout\n\n\ndef read():\n    pass\n',
        'bag/layout.py': 'X = 1\n',
    })
    assert cycles(internal_graph(root)) == []


def test_core_violations_are_found(tmp_path):
    root = _tree(tmp_path, {
        'core/good.py': 'import math\nimport numpy as np\nfrom mjopd_ros.core import other\n',
        'core/other.py': '',
        'core/bad.py': 'def f():\n    import rclpy\n    from mjopd_ros import report\n',
        'core/yaml_user.py': 'import yaml\n',
        'report.py': '',
    })
    assert sorted(core_violations(root)) == [
        'mjopd_ros.core.bad -> mjopd_ros.report', 'mjopd_ros.core.bad -> rclpy',
        'mjopd_ros.core.yaml_user -> yaml']


def test_node_imports_are_found(tmp_path):
    root = _tree(tmp_path, {
        'nodes/plant.py': 'from mjopd_ros.core import robot\n',
        'core/robot.py': '',
        'client.py': 'def f():\n    from mjopd_ros.nodes.plant import X\n',
        'nodes/worker.py': 'from mjopd_ros.nodes.plant import Plant\n',
    })
    assert node_imports(root) == ['mjopd_ros.client -> mjopd_ros.nodes.plant']


def test_long_modules_are_found(tmp_path):
    root = _tree(tmp_path, {'short.py': 'x = 1\n' * 3, 'long.py': 'x = 1\n' * 4})
    assert long_modules(root, limit=3) == {'mjopd_ros.long': 4}


def test_long_definitions_are_found(tmp_path):
    body = '    x = 1\n'
    root = _tree(tmp_path, {'defs.py': (
        'def short():\n    """\n    Doc.\n\n    Not counted.\n    """\n' + body * 2
        + 'async def long():\n' + body * 3
        + 'class Big:\n    """Doc."""\n\n    def method(self):\n'
        + '        def inner():\n            pass\n' + '    ' + body + '    ' + body)})
    assert definition_sizes(root)['mjopd_ros.defs.short'] == ('function', 3)
    assert long_definitions(root, function_limit=3, class_limit=6) == {
        'mjopd_ros.defs.long': 4, 'mjopd_ros.defs.Big': 7, 'mjopd_ros.defs.Big.method': 5}
    assert layout_counts(root)['classes > 400 lines'] == {}


def test_layer_violations_are_found(tmp_path):
    root = _tree(tmp_path, {
        'core/robot.py': '',
        'interface/names.py': 'from mjopd_ros.core import robot\n',
        'bag/layout.py': 'def f():\n    from mjopd_ros.tuner import node\n',
        'tuner/node.py': 'from mjopd_ros.cli.args import x\nfrom mjopd_ros.bag import layout\n',
        'cli/args.py': 'x = 1\n',
        'unlisted.py': 'from mjopd_ros.core import robot\n',
    })
    assert layer_violations(root) == ['mjopd_ros.bag.layout -> mjopd_ros.tuner.node',
                                      'mjopd_ros.unlisted -> mjopd_ros.core.robot']
    assert unlisted_modules(root) == ['mjopd_ros.unlisted']


if __name__ == '__main__':
    main()
