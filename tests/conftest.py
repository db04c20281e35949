import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# XLA's CPU backend at optimisation level 0 (its default is 2; LLVM's passes lighter, XLA's
# own HLO passes, fusion among them, unchanged): the suite is mostly compiling programs that
# it runs for a few updates, and LLVM's code generation is most of a compile (2.1 of 2.4 s
# for a tiny CartPole training program at level 1, 15.6 of 29 s for the tiny Hopper one).
# The whole suite on a 2-core CPU took 882 s of pytest at level 0 against 1,058 s at level 1
# on the same machine and day (benchmarks/NOTES.md, items 42 and 78). The few tests that run
# long (learning tests, long evaluations) are marked `run_heavy` and compile at level 1 (the
# fixture below).
# Every test passes alike. Tests check correctness; what users run and what the benchmarks
# time keep XLA's default. Children inherit it (isolation.child_env copies this
# environment); a user's own XLA_FLAGS are kept.
TEST_XLA_LEVEL, RUN_HEAVY_XLA_LEVEL = 0, 1
# Whether the suite chose the level (not the user's XLA_FLAGS), told to the xdist workers and
# children too, which inherit XLA_FLAGS with the level already in it.
_SET_BY_SUITE = "RCPO_JAX_TEST_XLA_LEVEL_SET"
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_backend_optimization_level={TEST_XLA_LEVEL}".strip()
    os.environ[_SET_BY_SUITE] = "1"
LEVEL_SET_HERE = os.environ.get(_SET_BY_SUITE) == "1"
# One persistent compilation cache per test session, for the tests' own processes (every
# xdist worker) and their children alike: a program that several tests compile (the same env
# step jitted anew, a child's run resumed in the test's process, the docs' examples) compiles
# once. Made before xdist starts its workers, so that they share it. The compile-count tests
# count tracing events, which a disk hit fires too, and programs held in memory, which it
# does not change; the cache switch itself is tested in a subprocess with its own folders
# (test_cli_and_io.py).
if "RCPO_JAX_TEST_CHILD_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["RCPO_JAX_TEST_CHILD_CACHE"] = tempfile.mkdtemp(prefix="rcpo_jax-test-cache-")
    atexit.register(shutil.rmtree, os.environ["RCPO_JAX_TEST_CHILD_CACHE"], True)
os.environ.pop("RCPO_JAX_NO_COMPILATION_CACHE", None)
os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)
os.environ["RCPO_JAX_COMPILATION_CACHE"] = os.environ["RCPO_JAX_TEST_CHILD_CACHE"]

import jax  # noqa: E402

# From the first jit on (rcpo_jax turns the cache on at the first train or sweep only).
jax.config.update("jax_compilation_cache_dir", os.environ["RCPO_JAX_TEST_CHILD_CACHE"])

# Where the suite's minutes go: with RCPO_JAX_TEST_COMPILE_LOG=PATH every trace, lowering and
# XLA compile (a disk-cache hit included, as its short read) of the tests' own processes
# appends a JSON line {test, kind, fun, s} to PATH; `python scripts/suite_minutes.py PATH`
# sums them per test. Children's compiles show only in their test's wall time.
if os.environ.get("RCPO_JAX_TEST_COMPILE_LOG"):
    import json

    import jax.monitoring

    _KINDS = {
        "/jax/core/compile/jaxpr_trace_duration": "trace",
        "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
        "/jax/core/compile/backend_compile_duration": "compile",
    }

    def _log_compile(event: str, seconds: float, **kwargs) -> None:
        kind = _KINDS.get(event)
        if kind is None or seconds < 0.05:
            return
        test = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" (", 1)[0]
        line = {"test": test, "kind": kind, "fun": str(kwargs.get("fun_name", "")), "s": seconds}
        with open(os.environ["RCPO_JAX_TEST_COMPILE_LOG"], "a") as f:
            f.write(json.dumps(line) + "\n")

    jax.monitoring.register_event_duration_secs_listener(_log_compile)

try:  # Gymnasium's reference envs compile the same MJCF: keep MuJoCo's log out of the tree.
    import warnings

    import mujoco

    mujoco.set_mju_user_warning(lambda message: warnings.warn(f"MuJoCo: {message}", stacklevel=1))
except ModuleNotFoundError:
    pass

import pytest  # noqa: E402

# One tiny CartPole run and one tiny sweep, trained once per session and shared by the tests
# that only read them (evaluate, save/load, plot, labels): each would otherwise compile its own.
TINY_STEPS = 8 * 32 * 6


@pytest.fixture(scope="session")
def tiny_config():
    from rcpo_jax import Config

    return Config(total_timesteps=TINY_STEPS, num_envs=8, num_steps=32)


@pytest.fixture(scope="session")
def tiny_result(tiny_config):
    import rcpo_jax

    return rcpo_jax.train(tiny_config)


@pytest.fixture(scope="session")
def tiny_sweep(tiny_config):
    """Two members: seed 0 at lambda 0 and seed 1 at lambda 2."""
    import rcpo_jax

    return rcpo_jax.sweep(tiny_config, seed=[0, 1], lagrange_init=[0.0, 2.0])


@pytest.fixture(scope="session", autouse=True)
def project_root_stays_clean():
    """No test leaves a file in the project root (MuJoCo's MUJOCO_LOG.TXT, an output written
    to the working directory): child processes run in temporary folders (isolation.py)."""
    from isolation import root_entries

    before = root_entries()
    yield
    left = sorted(root_entries() - before)
    assert not left, f"the tests left {left} in the project root"


# The envs whose compiled training programs a worker keeps from module to module (a few MB
# each, against hundreds for an MJX one).
KEPT_ENVS = frozenset({"cartpole", "binary_bandit"})


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Free the compiled programs of the larger envs after each test module. An xdist worker
    otherwise holds all it compiled (rcpo_jax's program cache and JAX's own) for the whole
    session, MJX programs among them: twice, late in a clean-clone run on the 2-core, 24 GiB
    CI machine, a worker aborted inside XLA (compiling, then serialising for the disk cache).
    The disk cache keeps a later module's recompile of the same program cheaper (a tiny
    CartPole one about 2.2 s against 5). The training programs of the small plain-JAX envs
    (`KEPT_ENVS`: the tiny runs of most test files) stay for the worker's later modules, which
    then compile nothing for them."""
    yield
    from rcpo_jax import compiling

    for key in [key for key in compiling._COMPILED if dict(key[0])["env"] not in KEPT_ENVS]:
        del compiling._COMPILED[key]
    jax.clear_caches()


@pytest.fixture(autouse=True)
def _run_heavy_tests_compile_optimised(request, monkeypatch):
    """A test marked `run_heavy` (it runs its programs long enough for their speed to count)
    compiles at XLA level RUN_HEAVY_XLA_LEVEL: every compile of its process through the
    options jax derives for it, and its children through XLA_FLAGS. Programs held from an
    earlier test (of the module, or of the worker for `KEPT_ENVS`) are reused as they are; a
    level the user set is kept."""
    if request.node.get_closest_marker("run_heavy") is None or not LEVEL_SET_HERE:
        return
    from jax._src import compiler  # where every jit and AOT compile takes its options

    original = compiler.get_compile_options
    level = {"xla_backend_optimization_level": RUN_HEAVY_XLA_LEVEL}

    def optimised(*args, env_options_overrides=None, **kwargs):
        options = {**level, **(env_options_overrides or {})}
        return original(*args, env_options_overrides=options, **kwargs)

    monkeypatch.setattr(compiler, "get_compile_options", optimised)
    flags = os.environ["XLA_FLAGS"].replace(
        f"--xla_backend_optimization_level={TEST_XLA_LEVEL}",
        f"--xla_backend_optimization_level={RUN_HEAVY_XLA_LEVEL}",
    )
    monkeypatch.setenv("XLA_FLAGS", flags)


# The units that take longest go first (test time on 2 workers, `--durations=0` of
# 2026-12-23, benchmarks/NOTES.md item 92). `--dist loadgroup --no-loadscope-reorder` hands
# each unit to a worker whole, in collection order: a unit is a file (its module fixtures and
# compiled programs shared by its tests), except the velocity suite's file, one unit per env
# (its compiled reset and step are shared per env, `built`): at 263 s the file was the
# longest unit and the other worker's idle tail. xdist's own reorder puts the units with the
# most tests first, which left the adapters' and HalfCheetah's few long tests to the end;
# longest first is the classic fix for that tail. Everything else keeps its order.
SLOWEST_FIRST = (
    "test_velocity_envs.py::humanoid_velocity",
    "test_velocity_envs.py::hopper_velocity",
    "test_rundirs.py",
    "test_adapters.py",
    "test_algorithms.py",
    "test_benchmark_scripts.py",
    "test_halfcheetah.py",
    "test_trust_region.py",
    "test_warp.py",
    "test_cli_and_io.py",
    "test_cost_critic.py",
    "test_velocity_envs.py::ant_velocity",
    "test_velocity_envs.py::walker2d_velocity",
    "test_velocity_envs.py::swimmer_velocity",
    "test_velocity_envs.py::halfcheetah_velocity",
)


def _unit(item) -> str:
    """The file, or for the velocity suite's tests of one env the file and that env."""
    name = getattr(item, "callspec", None) and item.callspec.params.get("name")
    if item.path.name == "test_velocity_envs.py" and name:
        return f"{item.path.name}::{name}"
    return item.path.name


def pytest_collection_modifyitems(config, items):
    def rank(item):
        unit = _unit(item)
        return SLOWEST_FIRST.index(unit) if unit in SLOWEST_FIRST else len(SLOWEST_FIRST)

    for item in items:  # loadgroup sends an unmarked test alone: every test names its unit
        item.add_marker(pytest.mark.xdist_group(_unit(item)))
    items.sort(key=rank)  # stable: within a unit and among the rest, the collected order
