"""The import graph, built from the source: no cycle anywhere, and every arrow pointing down.

The layers of ``sls_env`` are dem ← tasks ← envs ← {accuracy, validation} ← cli: a module
may import its own layer's package and the layers below it, never one above it nor a
sibling of its own rank, and ``sls_env`` never imports ``sls_agents``. Function-local
imports count like module-level ones, so a cycle cannot hide behind a deferred import.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"sls_env": ROOT / "sls_env", "sls_agents": ROOT / "agents"}

LAYERS = {
    "sls_env.dem": 0,
    "sls_env.tasks": 1,
    "sls_env.envs": 2,
    "sls_env.accuracy": 3,
    "sls_env.validation": 3,
    "sls_env.cli": 4,
}
"""Each layer of ``sls_env`` and its rank: an arrow may only go to a lower rank or stay in
its own package."""


def modules(packages):
    """Every module of the packages: dotted name -> (source path, whether it is a package)."""
    found = {}
    for top, folder in packages.items():
        for path in sorted(folder.rglob("*.py")):
            parts = [top, *path.relative_to(folder).with_suffix("").parts]
            is_package = parts[-1] == "__init__"
            found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def _absolute(node, module, is_package):
    """The module an ``import`` or ``from … import`` names, with relative levels resolved."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level == 0:
        base = node.module
    else:
        package = module.split(".") if is_package else module.split(".")[:-1]
        package = package[: len(package) - (node.level - 1)]
        base = ".".join(package + ([node.module] if node.module else []))
    # ``from package import module`` imports the module; ``from module import name`` the module
    return [f"{base}.{alias.name}" for alias in node.names] + [base]


def import_graph(packages):
    """Module -> the set of project modules it imports, anywhere in its source."""
    known = modules(packages)
    graph = {}
    for module, (path, is_package) in known.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            names = _absolute(node, module, is_package)
            # ``from pkg import name`` lists pkg.name (a module, if it is one) before pkg
            for name in names:
                while name not in known and "." in name:
                    name = name.rsplit(".", 1)[0]
                if name in known and name != module:
                    targets.add(name)
                    if isinstance(node, ast.ImportFrom):
                        break
        graph[module] = targets
    return graph


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan's algorithm,
    iterative so that a deep graph cannot exhaust the stack)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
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
    return found


def _layer(module):
    for layer, rank in LAYERS.items():
        if module == layer or module.startswith(layer + "."):
            return layer, rank
    return None, None


def upward_arrows(graph):
    """Every arrow of ``sls_env`` that points up its layers, sideways between layers of one
    rank, or into ``sls_agents``, as ``(importer, imported)``."""
    wrong = []
    for module, targets in graph.items():
        if not module.startswith("sls_env"):
            continue
        layer, rank = _layer(module)
        for target in sorted(targets):
            if target.split(".")[0] == "sls_agents":
                wrong.append((module, target))
                continue
            target_layer, target_rank = _layer(target)
            if rank is None or target_rank is None or target_layer == layer:
                continue
            if target_rank >= rank:
                wrong.append((module, target))
    return wrong


def test_the_project_has_no_import_cycle():
    found = cycles(import_graph(PACKAGES))
    assert not found, "import cycles: " + "; ".join(" ↔ ".join(component) for component in found)


def test_every_arrow_of_sls_env_points_down():
    wrong = upward_arrows(import_graph(PACKAGES))
    assert not wrong, "arrows up the layers: " + "; ".join(f"{a} → {b}" for a, b in wrong)


def test_sls_env_names_sls_agents_nowhere_in_its_code():
    """Neither an import statement nor importlib's string route reaches the agents."""
    for path in sorted(PACKAGES["sls_env"].rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert not node.value.startswith("sls_agents."), f"{path.name} names {node.value!r}"


@pytest.fixture
def toy_tree(tmp_path):
    """A package laid out like sls_env, in which the checks below plant their faults."""
    top = tmp_path / "sls_env"
    for layer in ("dem", "tasks", "envs", "cli"):
        (top / layer).mkdir(parents=True)
        (top / layer / "__init__.py").write_text("")
    (top / "__init__.py").write_text("")
    (top / "dem" / "heat.py").write_text("import numpy as np\n")
    (top / "tasks" / "task.py").write_text("from ..dem.heat import np\n")
    (top / "envs" / "env.py").write_text("from sls_env.tasks import task\n")
    (top / "cli" / "run.py").write_text("def main():\n    from ..envs.env import task\n")
    agents = tmp_path / "agents"
    agents.mkdir()
    (agents / "__init__.py").write_text("")
    (agents / "train.py").write_text("from sls_env.envs import env\n")
    return {"sls_env": top, "sls_agents": agents}


def test_a_clean_toy_tree_passes(toy_tree):
    graph = import_graph(toy_tree)
    assert graph["sls_env.tasks.task"] == {"sls_env.dem.heat"}
    assert graph["sls_env.cli.run"] == {"sls_env.envs.env"}
    assert not cycles(graph) and not upward_arrows(graph)


def test_a_cycle_through_a_deferred_import_is_found(toy_tree):
    (toy_tree["sls_agents"] / "report.py").write_text("def f():\n    from .train import env\n")
    (toy_tree["sls_agents"] / "train.py").write_text("from . import report\n")
    assert cycles(import_graph(toy_tree)) == [["sls_agents.report", "sls_agents.train"]]


def test_an_arrow_up_the_layers_is_found(toy_tree):
    (toy_tree["sls_env"] / "dem" / "heat.py").write_text("def f():\n    from ..envs import env\n")
    (toy_tree["sls_env"] / "tasks" / "task.py").write_text("import sls_agents.train\n")
    assert upward_arrows(import_graph(toy_tree)) == [
        ("sls_env.dem.heat", "sls_env.envs.env"),
        ("sls_env.tasks.task", "sls_agents.train"),
    ]
