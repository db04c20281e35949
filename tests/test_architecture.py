"""The layout holds: no import cycles, one unroll, one trace per compilation, a quiet MuJoCo."""

import ast
import os
import pathlib
import subprocess
import sys
import types

import pytest

import rcpo_jax
from rcpo_jax import Config, acting, compiling

PACKAGE = pathlib.Path(rcpo_jax.__file__).parent


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: pathlib.Path) -> set[str]:
    """Every rcpo_jax module `path` imports, at the top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("rcpo_jax")}
        elif (
            isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rcpo_jax")
        ):
            found.add(node.module)
            # `from rcpo_jax import acting` imports the module rcpo_jax.acting
            found |= {
                f"{node.module}.{a.name}"
                for a in node.names
                if (PACKAGE.parent / node.module.replace(".", "/") / f"{a.name}.py").exists()
            }
    return found


def import_graph() -> dict[str, set[str]]:
    graph = {module_name(p): imports_of(p) for p in PACKAGE.rglob("*.py")}
    # Importing a submodule runs its package's __init__ first; the package's own __init__
    # importing its submodules is the public API, not an edge back.
    for name, deps in graph.items():
        graph[name] = {d for d in deps if d in graph and d != name and not name.startswith(d + ".")}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                return stack[stack.index(dep) :] + [dep]
            if dep not in state and (cycle := visit(dep)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_no_module_imports_another_in_a_circle():
    graph = import_graph()
    assert "rcpo_jax.program" in graph and "rcpo_jax.runner" in graph
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))
    # The checker finds a cycle when there is one (positive control).
    assert find_cycle({**graph, "rcpo_jax.config": graph["rcpo_jax.config"] | {"rcpo_jax.runner"}})


def test_public_names_are_functions_and_modules_have_their_own_names():
    import rcpo_jax.program
    import rcpo_jax.runner

    assert isinstance(rcpo_jax.train, types.FunctionType)
    assert isinstance(rcpo_jax.sweep, types.FunctionType)
    assert isinstance(rcpo_jax.program, types.ModuleType)
    assert not (PACKAGE / "train.py").exists() and not (PACKAGE / "sweep.py").exists()


def test_no_public_name_shadows_a_submodule():
    """Every public name of the package means one thing: no function named like a module."""
    import pkgutil

    import rcpo_jax.evaluation
    import rcpo_jax.rendering

    modules = {m.name for m in pkgutil.iter_modules([str(PACKAGE)])}
    for name in rcpo_jax.__all__:
        value = getattr(rcpo_jax, name)
        if name in modules:
            assert isinstance(value, types.ModuleType), f"rcpo_jax.{name} shadows its module"
    assert isinstance(rcpo_jax.evaluation, types.ModuleType)
    assert isinstance(rcpo_jax.evaluate, types.FunctionType)
    assert isinstance(rcpo_jax.render, types.FunctionType)


def test_one_loop_over_env_steps():
    """Only acting.py steps an env: training, evaluation and rendering all go through unroll."""
    steppers = [
        str(p.relative_to(PACKAGE))
        for p in PACKAGE.rglob("*.py")
        if ".step)" in p.read_text() or "env.step(" in p.read_text()
    ]
    assert steppers == ["acting.py"], steppers


def test_update_step_is_traced_once_per_compilation(monkeypatch):
    calls = []
    original = acting.unroll

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(acting, "unroll", counting)
    monkeypatch.setattr(compiling, "_COMPILED", {})
    config = Config(total_timesteps=8 * 16 * 5, num_envs=8, num_steps=16)
    rcpo_jax.train(config, chunk_updates=2)  # 2 + 2 + 1: a partial chunk, one program
    assert len(calls) == 1
    rcpo_jax.train(config.replace(seed=4), chunk_updates=2)  # cached: no trace at all
    assert len(calls) == 1


def test_program_reads_only_static_fields():
    """Two configs differing only in traced fields build the same program and cache entry."""
    a = Config(total_timesteps=256, num_envs=8, num_steps=32, actor_lr=1e-3, cost_limit=1.0)
    b = a.replace(actor_lr=3e-4, cost_limit=None, seed=9)
    assert a.static_only() == b.static_only()
    assert rcpo_jax.make_program(a).config == rcpo_jax.make_program(b).config


@pytest.mark.timeout(120)
def test_halfcheetah_writes_no_mujoco_log_and_prints_no_warp_noise(tmp_path):
    # Jitted, as test_halfcheetah.py steps the same env: the child reads that compiled step
    # from the session's cache (stepping MJX op by op took 25 s of this test).
    code = (
        "from rcpo_jax import envs; import jax; env = envs.make('halfcheetah');"
        "ts = jax.jit(env.reset)(jax.random.PRNGKey(0));"
        "jax.jit(env.step)(ts, jax.numpy.zeros(6)); print('OK')"
    )
    cache = os.environ["RCPO_JAX_TEST_CHILD_CACHE"]
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=110,
        env={**os.environ, "JAX_PLATFORMS": "cpu", "JAX_COMPILATION_CACHE_DIR": cache},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "OK" in proc.stdout
    assert not list(tmp_path.iterdir()), list(tmp_path.iterdir())
    for noise in ("warp", "settotalmass"):
        assert noise not in proc.stdout + proc.stderr


def test_suite_minutes_sums_the_compile_log_per_test(tmp_path, capsys):
    """scripts/suite_minutes.py: the per-kind sums, the tests ranked by their seconds, and a
    one-line error for a missing or foreign log and a bad --top."""
    import importlib.util
    import json

    path = PACKAGE.parent / "scripts" / "suite_minutes.py"
    spec = importlib.util.spec_from_file_location("suite_minutes", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    records = [("a", "trace", 1.0), ("b", "compile", 5.0), ("a", "compile", 2.5)]
    records.append(("", "lower", 0.5))  # outside a test: module-level code at collection
    lines = [json.dumps({"test": t, "kind": k, "fun": "f", "s": s}) for t, k, s in records]
    totals = module.per_test([*lines, ""])
    assert totals["a"] == {"trace": 1.0, "lower": 0.0, "compile": 2.5}
    assert totals["(outside a test)"]["lower"] == 0.5
    text = module.table(totals, top=2).splitlines()
    assert text[0] == "3 tests: trace 1.0 s, lower 0.5 s, compile 7.5 s"
    assert text[2].endswith("  b") and text[3].endswith("  a") and len(text) == 4
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    for argv, message in (
        ([str(tmp_path / "none.jsonl")], "log: cannot read"),
        ([str(bad)], "is not a RCPO_JAX_TEST_COMPILE_LOG file"),
        ([str(bad), "--top", "0"], "--top: must be a positive integer (got 0)"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            module.main(argv)
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err, argv


def _compile_level(options) -> int | None:
    return dict(options.env_option_overrides).get("xla_backend_optimization_level")


@pytest.mark.run_heavy
def test_a_run_heavy_test_compiles_at_level_1_here_and_in_its_children():
    from conftest import LEVEL_SET_HERE, RUN_HEAVY_XLA_LEVEL
    from jax._src import compiler

    if not LEVEL_SET_HERE and not os.environ.get("CI"):  # CI sets no level: never skipped
        pytest.skip("XLA_FLAGS set a level of its own, which the suite keeps")
    assert _compile_level(compiler.get_compile_options(1, 1)) == RUN_HEAVY_XLA_LEVEL == 1
    assert "--xla_backend_optimization_level=1" in os.environ["XLA_FLAGS"]


def test_the_other_tests_compile_at_the_suites_level():
    from conftest import LEVEL_SET_HERE, TEST_XLA_LEVEL
    from jax._src import compiler

    assert _compile_level(compiler.get_compile_options(1, 1)) is None  # XLA_FLAGS' level
    if LEVEL_SET_HERE:
        assert f"--xla_backend_optimization_level={TEST_XLA_LEVEL}" in os.environ["XLA_FLAGS"]
