"""The one rule for every path the library writes, in the API and on the command line alike.

A path to write (`Result.save`, `plot`, `render`, `run_dir`, the CLI's `--save`, `--json`,
`--out`, `--run-dir`) must not exist, unless the API is given `overwrite=True` (the command
line never overwrites); its missing parent folders are created, as `mkdir -p` does; the
nearest folder that exists must be a writable folder. Each is checked before anything is
trained or compiled, and the error names the argument or flag.
"""

from __future__ import annotations

import os


def check_new_path(name: str, path: str, *, overwrite: bool = False) -> str:
    """The absolute `path` if it may be written under the rule above, else an OSError naming
    `name` (FileExistsError, NotADirectoryError or PermissionError)."""
    path = os.path.abspath(path)
    if os.path.exists(path) and not overwrite:
        what = (
            "give a new path (nothing is overwritten)"
            if name.startswith("--")
            else "pass overwrite=True or choose a new path"
        )
        raise FileExistsError(f"{name}: {path} exists; {what}")
    ancestor = os.path.dirname(path)
    while not os.path.exists(ancestor):  # missing parents are created, as with mkdir -p
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        raise NotADirectoryError(f"{name}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK):
        raise PermissionError(f"{name}: the folder {ancestor} is not writable")
    return path


def prepare_new_path(name: str, path: str, *, overwrite: bool = False) -> str:
    """`check_new_path`, then the missing parent folders created; the absolute path."""
    path = check_new_path(name, path, overwrite=overwrite)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    return path
