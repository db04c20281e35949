"""The README's and the docs pages' examples run as written (CPU-sized), in a fresh folder.

Every ```python block of a page runs (a page's blocks in order, as one script), unless the
line before it is `<!-- not-run: why -->`; a ```bash block runs line by line when the line
before it is `<!-- runnable ... -->`. The generated parts of the site cover what they claim.
"""

import dataclasses
import glob
import importlib.util
import os
import re
import runpy
import shlex
import sys
import warnings

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAGES = ["README.md", *sorted(os.path.relpath(p, ROOT) for p in glob.glob(f"{ROOT}/docs/*.md"))]
BLOCK = re.compile(r"(?:<!-- ([\w-]+)[^\n]*-->\n)?```(\w+)\n(.*?)```", re.S)
ACTIVATE = "source .venv/bin/activate"


def blocks(page: str) -> list[tuple[str, str, str]]:
    """(marker, language, code) of every fenced block of `page` (marker: '' when none)."""
    return BLOCK.findall(open(os.path.join(ROOT, page)).read())


def python_script(page: str) -> str:
    """The page's python blocks that are meant to run, joined in order."""
    return "\n".join(
        code for mark, lang, code in blocks(page) if lang == "python" and mark != "not-run"
    )


def bash_lines(page: str) -> list[str]:
    """The commands of the page's bash blocks marked runnable (comments dropped)."""
    lines = []
    for mark, lang, code in blocks(page):
        if lang == "bash" and mark == "runnable":
            lines += [c for c in (line.split("  #")[0].strip() for line in code.splitlines()) if c]
    return lines


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", f"{ROOT}/scripts/docs_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_pages_have_examples_and_mark_them():
    assert python_script("README.md") and bash_lines("README.md")
    assert bash_lines("docs/cli.md")
    for page in ("docs/getting-started.md", "docs/api.md", "docs/own-env.md"):
        assert python_script(page), page
    marks = {mark for page in PAGES for mark, _, _ in blocks(page)}
    assert marks <= {"", "runnable", "not-run"}, marks  # a misspelt marker would run or hide


@pytest.fixture
def in_a_fresh_folder(tmp_path, monkeypatch):
    """A page's examples run as a user's script would, in this test's process (which holds the
    session's compiled programs: the pages use the same small configs on purpose, and an
    interpreter's start and `import rcpo_jax` cost about 3 s a page here): in a fresh folder,
    with the env registry, the warnings filters and sys.argv put back after. The module's
    real entry point, `python -m rcpo_jax`, runs in a process of its own in
    test_cli_and_io.py."""
    from rcpo_jax import envs

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["page.py"])
    monkeypatch.setattr(envs, "_REGISTRY", dict(envs._REGISTRY))
    with warnings.catch_warnings():
        yield tmp_path


@pytest.mark.timeout(600)
@pytest.mark.parametrize("page", [p for p in PAGES if python_script(p)])
def test_python_examples_run(page, in_a_fresh_folder):
    script = in_a_fresh_folder / "page.py"
    script.write_text(python_script(page))
    runpy.run_path(str(script), run_name="__main__")  # fresh globals, as `python page.py`


@pytest.mark.timeout(600)
@pytest.mark.parametrize("page", [p for p in PAGES if bash_lines(p)])
def test_command_line_examples_run(page, in_a_fresh_folder, capsys):
    from rcpo_jax import cli

    for command in bash_lines(page):
        if command == ACTIVATE:
            continue
        argv = shlex.split(command)
        assert argv[:3] == ["python", "-m", "rcpo_jax"], command
        try:
            code = cli.main(argv[3:])
        except SystemExit as exit_:  # argparse's --help and the CLI's errors exit
            code = exit_.code
        err = capsys.readouterr().err
        assert code in (0, None), (command, code, err[-4000:])
        assert "Traceback" not in err, (command, err[-4000:])


WRITES = ("--out", "--save", "--json")  # a CLI command's outputs, none of them overwritten


def _cli_writes(command: str) -> list[str]:
    """What a `python -m rcpo_jax ...` line creates: its outputs, and the run directory of a
    train, sweep or profile started anew (a `--resume` goes on in its own)."""
    argv = shlex.split(command)
    made = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in WRITES]
    starts = len(argv) > 3 and argv[3] in ("train", "sweep", "profile") and "--resume" not in argv
    return made + ([argv[argv.index("--run-dir") + 1]] if starts and "--run-dir" in argv else [])


def test_no_example_writes_where_another_page_or_block_writes():
    """The pages say to run their examples in the clone, one page after another: a path that
    a command creates (the CLI never overwrites) must be no other example's, in any page's
    commands or Python, or the second run refuses it (a new user's pass found the README's
    Python plot and its CLI plot both writing runs/sweep.png). Outputs go under runs/."""
    seen: dict[str, str] = {}
    for page in PAGES:
        for command in bash_lines(page):
            for path in _cli_writes(command):  # none for the activate line
                assert path.startswith("runs/"), (page, command, path)
                assert path not in seen, (path, page, seen.get(path))
                seen[path] = page
    for page in PAGES:
        script = python_script(page)
        clashes = [path for path in seen if f'"{path}"' in script or f"'{path}'" in script]
        assert not clashes, (page, clashes)


def test_command_line_examples_say_which_python():
    """A page's bash blocks use bare `python -m rcpo_jax` only after activating the venv."""
    for page in PAGES:
        active = False
        for _, lang, code in blocks(page):
            lines = [line.split("  #")[0].strip() for line in code.splitlines()]
            for line in lines if lang == "bash" else ():
                active = active or line == ACTIVATE
                assert active or not line.startswith("python -m rcpo_jax"), (page, line)


def test_the_readme_fits_a_screen_and_links_what_exists():
    text = open(os.path.join(ROOT, "README.md")).read()
    assert len(text.splitlines()) <= 250
    first = ("scripts/setup.sh && .venv/bin/python -m rcpo_jax train --preset cartpole-seed",
             "scripts/setup.sh dev && .venv/bin/python -m pytest")  # fmt: skip
    assert all(command in text for command in first)
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if "://" not in link]
    assert any(link.startswith("benchmarks/results/") for link in local)
    assert any(link.startswith("docs/") for link in local)
    for link in local:
        assert os.path.exists(os.path.join(ROOT, link)), link


def test_the_config_table_lists_every_field_as_declared():
    from rcpo_jax.config import Config, field_allowed

    rows = {}
    for line in _hooks().config_table().splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        rows[cells[0].strip("`")] = cells
    fields = dataclasses.fields(Config)
    assert list(rows) == [f.name for f in fields]
    for f in fields:
        _, kind, default, allowed, _ = rows[f.name]
        assert kind.startswith("static" if f.metadata["static"] else "traced"), f.name
        assert repr(f.default) in default or f"'{f.default}'" in default, (f.name, default)
        assert allowed.replace("\\|", "|") == str(field_allowed()[f.name]), f.name


def test_the_generated_parts_cover_the_presets_envs_and_commands():
    from rcpo_jax import envs, presets
    from rcpo_jax.cli import build_parser

    hooks = _hooks()
    tables = {name: hooks.expand(f"<!-- generated: {name} -->") for name in hooks.GENERATORS}
    assert all(f"| `{name}` |" in tables["presets-table"] for name in presets.names())
    assert all(f"| `{name}` |" in tables["envs-table"] for name in envs.names())
    for command in build_parser().commands:
        assert f"### `{command}`" in tables["cli-help"], command
    assert "--lagrange-lr" in tables["cli-help"]
    with pytest.raises(ValueError, match="unknown name 'nope'"):
        hooks.expand("<!-- generated: nope -->")
    for page in PAGES[1:]:
        assert not hooks.MARK.search(hooks.expand(open(os.path.join(ROOT, page)).read())), page
