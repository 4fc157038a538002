"""The package's layout, read from its source: each layer imports only from the layers below it, no
import cycle, no module takes another's private names, and ``import warp_vortex`` stays light."""

import ast
import pathlib
import subprocess
import sys

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "warp_vortex"

LAYERS = {
    "version": 0, "checks": 1, "provenance": 1, "display": 1,
    "model": 2,
    "device": 3,
    "engine": 4,
    "analysis": 5,
    "io": 6,
    "experiments": 7, "bench": 7,
    "cli": 8,
    "__init__": 9, "__main__": 9,
}
"""The layer of each top-level module or subpackage: a module may import from a lower layer, or from its own
subpackage; ``experiments`` and ``bench`` stand side by side and do not import each other."""


def modules() -> dict[str, pathlib.Path]:
    """Dotted names under ``warp_vortex`` (``warp_vortex.device.layouts`` for a package's ``__init__``)."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(name: str, path: pathlib.Path) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) of every import in the file, at any depth, with
    relative imports resolved; ``from pkg import mod`` gives the module ``pkg.mod``."""
    known = modules()
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names if a.name.startswith("warp_vortex")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("warp_vortex"):
                continue
            plain = [a.name for a in node.names if f"{target}.{a.name}" not in known]
            out += [(f"{target}.{a.name}", [], node.lineno) for a in node.names if f"{target}.{a.name}" in known]
            if plain:
                out.append((target, plain, node.lineno))
    return out


def layer(module: str) -> tuple[int, str]:
    top = module.split(".")[1] if "." in module else "__init__"
    return LAYERS[top], top


def test_every_module_has_a_layer():
    assert all(layer(m)[1] in LAYERS for m in modules())


def test_no_module_imports_from_a_layer_above_it():
    wrong = []
    for name, path in modules().items():
        mine, top = layer(name)
        for target, _, line in imports(name, path):
            theirs, other = layer(target)
            if other != top and theirs >= mine and not (name == "warp_vortex" or top in ("__init__", "__main__")):
                wrong.append(f"{path.relative_to(PACKAGE.parent)}:{line} ({top}, layer {mine}) imports {target} "
                             f"({other}, layer {theirs})")
    assert not wrong, "\n".join(wrong)


def test_no_import_cycles():
    graph = {name: {t for t, _, _ in imports(name, path) if t in modules() and t != name}
             for name, path in modules().items()}
    graph = {k: {t for t in v if not k.startswith(t + ".")} for k, v in graph.items()}  # a package's face
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                cycles.append(sorted(part))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_no_module_takes_another_modules_private_names():
    wrong = []
    for name, path in modules().items():
        for target, names, line in imports(name, path):
            taken = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if taken and target != name:
                wrong.append(f"{path.relative_to(PACKAGE.parent)}:{line} takes {', '.join(taken)} from {target}")
            if target.rsplit(".", 1)[-1].startswith("_") and target != "warp_vortex.__main__":
                wrong.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports the private module {target}")
    assert not wrong, "\n".join(wrong)


def test_the_layering_check_sees_a_wrong_import(tmp_path, monkeypatch):
    """The check must fail on a model module that imports the engine, and on a private name taken."""
    fake = tmp_path / "warp_vortex"
    (fake / "model").mkdir(parents=True)
    (fake / "engine").mkdir()
    for folder in (fake, fake / "model", fake / "engine"):
        (folder / "__init__.py").write_text("")
    (fake / "engine" / "simulate.py").write_text("def _plan():\n    pass\n")
    (fake / "model" / "scene.py").write_text("from ..engine.simulate import _plan\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    for check in (test_no_module_imports_from_a_layer_above_it, test_no_module_takes_another_modules_private_names):
        try:
            check()
        except AssertionError as err:
            assert "warp_vortex/model/scene.py:1" in str(err)
        else:
            raise AssertionError(f"{check.__name__} passed a wrong import")


def test_import_warp_vortex_loads_no_scipy_h5py_or_matplotlib():
    code = "import sys, warp_vortex; print(' '.join(m for m in ('scipy', 'h5py', 'matplotlib') if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == ""
