"""The architecture, enforced: which layer may import which, no import cycle (lazy imports
included), and files and functions small enough to read."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

#: The project's packages (the roots of every module this test follows).
PACKAGES = ("sfmgnet", "service", "clients", "model_export")
#: Generated code, left as the generator writes it.
GENERATED = ("service/grpc/gen/",)
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 120


def modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted(Path(package).rglob("*.py")):
            if str(path).startswith(GENERATED):
                continue
            parts = list(path.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def imports(module: str, path: Path, known: set[str]) -> Iterator[tuple[str, int]]:
    """(imported project module, line) for every import in the file, at any depth."""
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[:len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            # `from package import submodule` imports the submodule.
            names = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in known else stem
                     for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                yield name, node.lineno


def graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found)
    return {module: {target for target, _ in imports(module, path, known)}
            for module, path in found.items()}


def test_the_library_never_imports_the_service_clients_or_the_export():
    """Only the CLI (``serve`` starts the service, ``export`` runs model_export) may."""
    found = modules()
    known = set(found)
    offences = []
    for module, path in found.items():
        if not module.startswith("sfmgnet") or module.startswith("sfmgnet.cli"):
            continue
        for target, line in imports(module, path, known):
            if target.split(".")[0] in ("service", "clients", "model_export"):
                offences.append(f"{path}:{line} imports {target}")
    assert not offences, offences


def test_serving_code_never_imports_training_code():
    """The service runs without torch: nothing it imports may need it."""
    edges = graph()
    torch_free_roots = [m for m in edges if m.split(".")[0] in ("service", "clients")]
    torch_modules = set()
    for module, path in modules().items():
        tree = ast.parse(path.read_text())
        if any(isinstance(n, (ast.Import, ast.ImportFrom)) and (
                (isinstance(n, ast.Import) and any(a.name.split(".")[0] == "torch"
                                                   for a in n.names))
                or (isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "torch"))
               for n in tree.body):
            torch_modules.add(module)
    for root in torch_free_roots:
        seen, stack = set(), [root]
        while stack:
            current = stack.pop()
            if current in seen:
                continue
            seen.add(current)
            assert current not in torch_modules, f"{root} reaches torch through {current}"
            stack.extend(edges.get(current, ()))


def serving_modules() -> list[str]:
    """Every module of the service and the clients (generated code included: it is imported)."""
    names = []
    for package in ("service", "clients"):
        for path in sorted(Path(package).rglob("*.py")):
            parts = list(path.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            names.append(".".join(parts))
    return names


def imported_in_a_fresh_process(names: list[str]) -> set[str]:
    """The top-level packages loaded by importing ``names`` in a new interpreter."""
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True)
    return set(done.stdout.split())


def test_serving_imports_no_torch_when_it_runs():
    """What the static walk above proves, at run time: importing every module of the service
    (the app, the gRPC servicer, the server, the core) and the clients loads no torch; and the
    check can fail: the network's module does load it."""
    names = serving_modules()
    assert {"service.api.app", "service.grpc.server", "service.server",
            "service.core.dataplane", "clients.grpc_client"} <= set(names)
    assert "torch" not in imported_in_a_fresh_process(names)
    assert "torch" in imported_in_a_fresh_process(["sfmgnet.nn.modules"])


def test_routes_compute_no_physics():
    """A route may use the service's own modules and the web framework, nothing of the
    library's physics, network or engine."""
    found = modules()
    known = set(found)
    for module, path in found.items():
        if not module.startswith("service.api.routes"):
            continue
        for target, line in imports(module, path, known):
            assert target.startswith("service."), f"{path}:{line} imports {target}"
        tree = ast.parse(path.read_text())
        third_party = {(n.module or "").split(".")[0] for n in ast.walk(tree)
                       if isinstance(n, ast.ImportFrom) and not n.level}
        third_party |= {a.name.split(".")[0] for n in ast.walk(tree)
                        if isinstance(n, ast.Import) for a in n.names}
        assert third_party <= {"__future__", "typing", "json", "functools", "importlib",
                               "collections", "fastapi", "starlette", "orjson", "service"}, (
            path, third_party)


def test_the_service_core_imports_no_transport_and_grpc_no_rest():
    """service.core is what both transports call: it imports neither; gRPC imports nothing of
    REST; REST imports gRPC only where the app starts it (service/api/app.py)."""
    found = modules()
    known = set(found)
    allowed = {"service.core": (), "service.grpc": ("service.api",),
               "service.api": ("service.grpc",)}
    offences = []
    for module, path in found.items():
        layer = next((name for name in allowed if module.startswith(name)), None)
        if layer is None:
            continue
        forbidden = ("service.api", "service.grpc") if layer == "service.core" else allowed[layer]
        for target, line in imports(module, path, known):
            if target.startswith(forbidden) and not (
                    module == "service.api.app" and target == "service.grpc.server"):
                offences.append(f"{path}:{line} imports {target}")
    assert not offences, offences


def test_only_the_error_catalogue_names_status_codes():
    """An error's HTTP status and gRPC code are chosen in service/core/errors.py alone: no
    other module of the service names a ``grpc.StatusCode`` member or answers a literal 4xx or
    5xx status."""
    offences = []
    for module, path in modules().items():
        if not module.startswith("service") or module == "service.core.errors":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                    and node.value.attr == "StatusCode"):
                offences.append(f"{path}:{node.lineno} StatusCode.{node.attr}")
            if isinstance(node, ast.keyword) and node.arg == "status_code" and isinstance(
                    node.value, ast.Constant) and int(node.value.value) >= 400:
                offences.append(f"{path}:{node.value.lineno} status_code={node.value.value}")
    assert not offences, offences


def test_no_import_cycle_anywhere():
    edges = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in edges.get(node, ()):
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
                cycles.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    assert not cycles, cycles


def test_files_and_functions_are_small_enough_to_read():
    long_files, long_functions = [], []
    for package in (*PACKAGES, "tests", "benchmarks"):
        for path in Path(package).rglob("*.py"):
            if str(path).startswith(GENERATED):
                continue
            text = path.read_text()
            if package in PACKAGES and text.count("\n") > MAX_FILE_LINES:
                long_files.append(f"{path}: {text.count(chr(10))} lines")
            for node in ast.walk(ast.parse(text)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    length = node.end_lineno - node.lineno + 1
                    if length > MAX_FUNCTION_LINES:
                        long_functions.append(f"{path}:{node.lineno} {node.name}: {length}")
    assert not long_files, long_files
    assert not long_functions, long_functions
