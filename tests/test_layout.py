"""The staged layout of docs/architecture.md: every module imports only from its own stage and
the stages below, and no modules import each other in a circle (lazy imports included)."""

from __future__ import annotations

import ast
import os
import re

PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixverify")

#: stage -> the stages it may import (besides itself)
MAY_IMPORT = {
    "root": set(),
    "geometry": {"root"},
    "planning": {"geometry", "root"},
    "sim": {"planning", "geometry", "root"},
    "report": {"sim", "planning", "geometry", "root"},
    "gate": {"report", "sim", "planning", "geometry", "root"},
    "cli": {"gate", "report", "sim", "planning", "geometry", "root"},
}


def _modules():
    for folder, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, PACKAGE)[:-3].replace(os.sep, ".")
                yield "fixverify." + rel.removesuffix(".__init__").removesuffix("__init__"), path


def _stage(module: str) -> str:
    parts = module.split(".")
    if module == "fixverify.cli":
        return "cli"
    return parts[1] if len(parts) > 2 else "root"


def _imports(module: str, path: str) -> set[str]:
    tree = ast.parse(open(path, encoding="utf-8").read())
    pkg = module if path.endswith("__init__.py") else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [target + "." + a.name for a in node.names]
            out.update(n for n in names if n in MODULES)  # from package import module
            if target in MODULES:
                out.add(target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in MODULES)
    out.discard(module)
    return {m for m in out if m.startswith("fixverify")}


MODULES = dict(_modules())
MODULES.pop("fixverify.", None)


def test_every_module_imports_only_its_stage_and_below():
    bad = []
    for module, path in MODULES.items():
        if module in ("fixverify", "fixverify.__main__"):
            continue  # the curated API and the entry point see everything
        me = _stage(module)
        for target in _imports(module, path):
            if target == "fixverify":
                bad.append(f"{module} imports the package root (import the module instead)")
                continue
            them = _stage(target)
            if them != me and them not in MAY_IMPORT[me]:
                bad.append(f"{module} ({me}) imports {target} ({them})")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    graph = {m: _imports(m, p) - {"fixverify"} for m, p in MODULES.items() if m != "fixverify"}
    seen, stack, cycles = set(), [], []

    def visit(m):
        if m in stack:
            cycles.append(stack[stack.index(m):] + [m])
            return
        if m in seen:
            return
        seen.add(m)
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if not t.endswith("__init__") and t in graph:
                visit(t)
        stack.pop()

    for m in sorted(graph):
        visit(m)
    # a folder's __init__ imports nothing of its modules, so folder names are not edges
    cycles = [c for c in cycles if not any(x.count(".") == 1 and x in ("fixverify.geometry",
              "fixverify.planning", "fixverify.sim", "fixverify.report", "fixverify.gate")
              for x in c)]
    assert not cycles, cycles


#: Longest function body, in lines (its signature and docstring left out: a numpydoc
#: docstring with examples is welcome at any length): a reader sees the code on one screen.
#: Longer work is a list of named steps (planning/search.py's plan(), sim/checks.py's CHECKS).
MAX_FUNCTION_LINES = 80
#: The functions allowed to be longer, and why: compiled kernels only, where numba works
#: best on one loop over local arrays.
LONG_KERNELS = {
    "fixverify.geometry.wrench._min_norm_point":
        "Wolfe's min-norm-point algorithm: the major and minor cycles share the active set "
        "and its barycentric weights in local arrays; split into functions, every cycle "
        "would pass and copy them",
    "fixverify.planning.search._sweep_kernel":
        "the search's visit loop: split into small functions taking the named tuples, numba "
        "passed their array descriptors at every visit and the refined cube plan's sweeps "
        "took 2.3 s instead of 1.35 s; the Python side still passes named tuples (_sweep)",
}


def _functions():
    for module, path in MODULES.items():
        tree = ast.parse(open(path, encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield f"{module}.{node.name}", node


def _body_lines(node) -> int:
    """Lines of a function's body, its docstring left out."""
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                             ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:] or body
    return node.end_lineno - body[0].lineno + 1


def test_no_function_is_longer_than_a_screen():
    long = []
    for name, node in _functions():
        lines = _body_lines(node)
        if lines > MAX_FUNCTION_LINES and name not in LONG_KERNELS:
            long.append(f"{name}: {lines} lines (at most {MAX_FUNCTION_LINES}; split it into "
                        "named steps)")
    assert not long, "\n".join(long)


def test_every_long_kernel_is_compiled_and_still_long():
    found = {name: node for name, node in _functions() if name in LONG_KERNELS}
    assert set(found) == set(LONG_KERNELS), f"gone: {set(LONG_KERNELS) - set(found)}"
    for name, node in found.items():
        decorators = [ast.unparse(d) for d in node.decorator_list]
        assert any(d.startswith("numba.") for d in decorators), f"{name} is not a numba kernel"
        assert _body_lines(node) > MAX_FUNCTION_LINES, f"{name} fits now: drop it"


def test_the_readme_is_a_front_page_that_starts_with_its_two_commands():
    # at most 150 lines that link to docs/, and the first block is the two commands a fresh
    # machine runs: install and plan + verify the bundled part, install and test
    text = open(os.path.join(os.path.dirname(PACKAGE), "README.md"), encoding="utf-8").read()
    lines = text.splitlines()
    assert len(lines) <= 150, len(lines)
    block = text.split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
    assert block[0].startswith("pip install . && fixverify run")
    assert block[1].startswith("pip install -e '.[test]' && python -m pytest -q")
    for link in set(re.findall(r"\]\((docs/[^)#]+)", text)):
        assert os.path.exists(os.path.join(os.path.dirname(PACKAGE), link)), link
