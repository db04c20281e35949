"""The README's blocks marked runnable run as written (CPU-sized), in a fresh folder."""

import os
import re
import shlex
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MARK = "<!-- runnable"


def runnable_blocks() -> list[tuple[str, str]]:
    """(language, code) of every fenced block right after a `<!-- runnable ... -->` line."""
    text = open(os.path.join(ROOT, "README.md")).read()
    pattern = re.compile(re.escape(MARK) + r"[^\n]*-->\n```(\w+)\n(.*?)```", re.S)
    return pattern.findall(text)


def test_the_readme_marks_its_runnable_blocks():
    languages = [lang for lang, _ in runnable_blocks()]
    assert languages.count("python") >= 2 and languages.count("bash") >= 1, languages


@pytest.mark.timeout(900)
@pytest.mark.parametrize("index", range(len(runnable_blocks())))
def test_runnable_block(index, tmp_path):
    language, code = runnable_blocks()[index]
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT}
    if language == "python":
        script = tmp_path / "block.py"
        script.write_text(code)
        proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=800)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-4000:]
        return
    for line in code.splitlines():
        command = line.split("  #")[0].strip()
        if not command:
            continue
        argv = shlex.split(command)
        assert argv[:3] == ["python", "-m", "rcpo_jax"], command
        proc = subprocess.run([sys.executable, *argv[1:]], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=400)  # fmt: skip
        assert proc.returncode == 0, (command, proc.stderr[-4000:])
        assert "Traceback" not in proc.stderr, (command, proc.stderr[-4000:])
