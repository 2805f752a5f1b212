"""The architecture the layout promises: kernels never import services/sweeps/references, no import circles,
one squeal loop, registries that name what exists, disk-cache keys that follow the code they depend on, the
store split by job into small modules, tests that import normally, and a root that holds only the project's
own files."""

import ast
import importlib
import re
import subprocess
from pathlib import Path

import pytest

from kernels import cache, registry

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("kernels", "services", "sweeps", "references")


def _modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            yield ".".join(parts), path


def _import_graph() -> dict:
    """module -> the project modules it imports anywhere (module level or inside functions)."""
    graph = {}
    for name, path in _modules():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) \
                    if node.level else node.module
                subs = [f"{base}.{a.name}" for a in node.names
                        if (ROOT / Path(*f"{base}.{a.name}".split("."))).with_suffix(".py").exists()
                        or (ROOT / Path(*f"{base}.{a.name}".split(".")) / "__init__.py").exists()]
                deps.update(subs or [base])
        graph[name] = {d for d in deps if d.split(".")[0] in PACKAGES and d != name}
    return graph


def test_kernels_import_neither_services_sweeps_nor_references():
    bad = {m: sorted(d for d in deps if d.split(".")[0] != "kernels")
           for m, deps in _import_graph().items() if m.split(".")[0] == "kernels"}
    assert not {m: d for m, d in bad.items() if d}


def test_no_import_circle_between_modules():
    """Package faces (__init__.py re-exporting their modules) are left out: the circles that matter are
    between modules."""
    graph = {m: {d for d in deps if not (ROOT / Path(*d.split(".")) / "__init__.py").exists()}
             for m, deps in _import_graph().items()}
    state, stack, circles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == "open":
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not circles


def test_store_schema_has_one_home():
    """Every services module that reads or writes a store goes through services.store."""
    graph = _import_graph()
    for m in ("services.runner", "services.report", "services.figures", "services.nightly",
              "services.export", "services.cli"):
        assert "services.store" in graph[m], m


def test_one_squeal_loop():
    """The numpy time loop -- a function stepping one recursive convolution per body (wheel and rail)
    with the contact forces -- is written once, whatever the contact model."""
    hits = []
    for name, path in _modules():
        for fn in ast.walk(ast.parse(path.read_text())):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = sum(isinstance(c, ast.Call) and getattr(c.func, "id", None) == "RecursiveConvolution"
                        for c in ast.walk(fn))
                if n >= 2:
                    hits.append(f"{name}.{fn.name}")
    assert hits == ["kernels.squeal.simulate._run"]


def test_registries_name_what_exists():
    from kernels.params import MODELS, RAIL_MODELS

    assert MODELS == tuple(registry.CONTACT_MODELS) and RAIL_MODELS == tuple(registry.RAIL_MODELS)
    for m in registry.CONTACT_MODELS.values():
        assert callable(registry.load(m.stepper)), m.name
        if m.batch:
            assert callable(registry.load(m.batch)), m.name
    from kernels.dynamics.rails import Rail, rail_for
    from kernels.params import default_case

    for r in registry.RAIL_MODELS.values():
        rail = rail_for(default_case(rail_model=r.name))
        assert isinstance(rail, Rail) and isinstance(rail, registry.load(r.rail)), r.name


def test_cache_key_covers_every_module_the_computation_imports(monkeypatch):
    """Changing the source of any module in a cached function's import closure changes its key
    (the friction curve's closure includes Hertz, which a hand-written module list once missed)."""
    from kernels.contact import global_friction

    fn = global_friction._curve_points
    closure = cache.module_closure(fn.__module__)
    for needed in ("kernels.contact.hertz", "kernels.contact.halfspace", "kernels.contact.norm",
                   "kernels.contact.tang", "kernels.contact.contact", "kernels._validate"):
        assert needed in closure
    assert not any(m.startswith(("services", "sweeps")) for m in closure)
    key = cache.code_hash(fn)
    real = cache._source
    for m in closure:
        monkeypatch.setattr(cache, "_source", lambda name, m=m: real(name) + ("\n# edit" if name == m else ""))
        assert cache.code_hash(fn) != key, m
    monkeypatch.setattr(cache, "_source", real)
    assert cache.code_hash(fn) == key


@pytest.mark.parametrize("code", ["kernels.dynamics.rail_beam:_moving_exponential",
                                  "kernels.dynamics.rail_wfe:_moving_exponential"])
def test_green_function_cache_keys_cover_their_modules(code):
    fn = registry.load(code)
    closure = cache.module_closure(fn.__module__)
    for needed in ("kernels.dynamics.expfit", "kernels.dynamics.moving_green", "kernels.dynamics.greens"):
        assert needed in closure


# -- the store, one module per job ---------------------------------------------------------------------------

#: the modules of services/store/, each importing only those before it (the face, __init__, re-exports them)
STORE_LAYERS = ("urls", "schema", "integrity", "views", "commit")
STORE_MAX_LINES = 700


def test_store_is_split_by_job_into_small_modules():
    store = ROOT / "services" / "store"
    assert not (ROOT / "services" / "store.py").exists()
    modules = sorted(p.stem for p in store.glob("*.py") if p.name != "__init__.py")
    assert modules == sorted(STORE_LAYERS)
    lines = {p.name: len(p.read_text().splitlines()) for p in store.glob("*.py")}
    assert all(n <= STORE_MAX_LINES for n in lines.values()), lines


def test_store_modules_import_in_one_order_and_no_other_service():
    """Each store module imports only the store modules before it and nothing else of services/ (lock, runner
    ... import the store, never the reverse): no circle can pass through the package face."""
    graph = _import_graph()
    for i, name in enumerate(STORE_LAYERS):
        deps = {d for d in graph[f"services.store.{name}"] if d.startswith("services")}
        allowed = {f"services.store.{m}" for m in STORE_LAYERS[:i]}
        assert deps <= allowed, (name, sorted(deps - allowed))


def test_object_writes_have_one_patch_point():
    """The store's own object writes (commit, restored metadata) call ``urls._put_atomic`` through the module,
    so the tests that count and kill at object writes reach every caller by patching that one name."""
    for path in sorted((ROOT / "services" / "store").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert "_put_atomic" not in {a.name for a in node.names}, path.name


# -- tests and the repository root ---------------------------------------------------------------------------

def test_no_test_edits_the_import_path():
    """Tests import the project (and references/) normally; a fresh process gets PYTHONPATH instead."""
    edit = re.compile(r"\bsys\.path\.(insert|append)\(")
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in sorted((ROOT / "tests").rglob("*.py"))
            for i, line in enumerate(p.read_text().splitlines(), 1) if edit.search(line)]
    assert not hits


#: the files a Python project keeps at its root; data, scripts and outputs belong in a package or folder
ROOT_FILES = re.compile(r"(README|LICEN[CS]E|COPYING|CHANGELOG|CONTRIBUTING|CITATION)(\.\w+)?|pyproject\.toml"
                        r"|\.git(ignore|attributes)|MANIFEST\.in|\.editorconfig|\.pre-commit-config\.yaml")


def test_no_stray_files_at_the_repository_root():
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    top = sorted(f for f in out.stdout.splitlines() if "/" not in f)
    assert "pyproject.toml" in top
    assert [f for f in top if not ROOT_FILES.fullmatch(f)] == []
