"""MkDocs hooks: the pages' generated parts, built from the code at build time.

A page asks for one with a line `<!-- generated: NAME -->` (NAME: config-table,
presets-table, envs-table, cli-help); the line is replaced by Markdown made from the
declarations themselves (`Config`'s fields, `presets.PRESETS`, the env registry, the CLI's
parser), so no table on the site is written by hand.

Pages link benchmark results as `../benchmarks/results/FILE` (the path that works on GitHub);
the hook adds each linked file to the site and rewrites the link to it.
"""

from __future__ import annotations

import dataclasses
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

MARK = re.compile(r"^<!-- generated: ([\w-]+) -->$", re.M)
# A link into the repository outside docs/ that the site serves as a file of its own.
REPO_LINK = re.compile(r"\]\(\.\./((?:benchmarks/results|examples)/[^)#\s]+)\)")


def _cell(text: object) -> str:
    """Text safe inside a Markdown table cell."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _code(value: object) -> str:
    return f"`{value!r}`" if not isinstance(value, str) else f"`'{value}'`"


def config_table() -> str:
    """One row per Config field: name, static or traced, default, allowed values, doc."""
    from rcpo_jax.config import Config, field_in_program

    rows = [
        "| field | kind | default | allowed | what it is |",
        "|---|---|---|---|---|",
    ]
    for field in dataclasses.fields(Config):
        meta = field.metadata
        kind = "static" if meta["static"] else "traced"
        if not field_in_program(field.name):
            kind += ", not compiled in"
        if meta.get("per_constraint"):
            kind += ", per constraint"
        allowed = meta.get("allowed")
        rows.append(
            f"| `{field.name}` | {kind} | {_cell(_code(field.default))} | "
            f"{_cell(allowed) if allowed is not None else ''} | {_cell(meta['help'])} |"
        )
    return "\n".join(rows)


def presets_table() -> str:
    """One row per preset: its env and every field it sets apart from Config's defaults."""
    from rcpo_jax import presets
    from rcpo_jax.config import Config

    defaults = Config()
    rows = ["| preset | env | fields that differ from Config's defaults |", "|---|---|---|"]
    for name in presets.names():
        config = Config.preset(name)
        changed = [
            f"`{f.name}={getattr(config, f.name)!r}`"
            for f in dataclasses.fields(Config)
            if f.name != "env" and getattr(config, f.name) != getattr(defaults, f.name)
        ]
        rows.append(f"| `{name}` | `{config.env}` | {_cell(', '.join(changed) or '(none)')} |")
    return "\n".join(rows)


def envs_table() -> str:
    """One row per registered env, from the env classes themselves."""
    from rcpo_jax import envs, presets

    rows = [
        "| name | what (the class's docstring) | obs | actions | costs | default limit "
        "| episode steps | CLI's preset |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in envs.names():
        cls = envs.env_class(name)
        doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        actions = f"{cls.action_size} discrete" if cls.discrete else f"{cls.action_size} continuous"
        steps = next(f.default for f in dataclasses.fields(cls) if f.name == "max_episode_steps")
        preset = presets.ENV_DEFAULTS.get(name)
        rows.append(
            f"| `{name}` | {_cell(doc)} | {cls.observation_size} | {actions} | {cls.num_costs} "
            f"| `{cls.default_cost_limit}` | {steps} | {f'`{preset}`' if preset else ''} |"
        )
    return "\n".join(rows)


def cli_help() -> str:
    """The `--help` text of `python -m rcpo_jax` and of each subcommand, from the parser."""
    from rcpo_jax.cli import build_parser

    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal; a fixed width here
    try:
        parser = build_parser()
        parts = ["```text", parser.format_help().rstrip(), "```"]
        for name, sub in parser.commands.items():
            parts += ["", f"### `{name}`", "", "```text", sub.format_help().rstrip(), "```"]
    finally:
        if columns is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = columns
    return "\n".join(parts)


GENERATORS = {
    "config-table": config_table,
    "presets-table": presets_table,
    "envs-table": envs_table,
    "cli-help": cli_help,
}


def expand(markdown: str) -> str:
    """The page with each `<!-- generated: NAME -->` line replaced by its Markdown."""

    def one(match: re.Match) -> str:
        name = match.group(1)
        if name not in GENERATORS:
            raise ValueError(f"generated: unknown name {name!r}; known: {sorted(GENERATORS)}")
        return GENERATORS[name]()

    return MARK.sub(one, markdown)


def linked_repo_files(docs_dir: str) -> list[str]:
    """Repository paths (outside docs/) that the pages link as `../PATH`."""
    found = set()
    for name in sorted(os.listdir(docs_dir)):
        if name.endswith(".md"):
            found.update(REPO_LINK.findall(open(os.path.join(docs_dir, name)).read()))
    return sorted(found)


def on_files(files, config):
    """Add every repository file the pages link (benchmark results, examples) to the site."""
    from mkdocs.structure.files import File

    for path in linked_repo_files(config["docs_dir"]):
        if not os.path.isfile(os.path.join(ROOT, path)):
            raise FileNotFoundError(f"a page links ../{path}, which does not exist")
        files.append(File(path, ROOT, config["site_dir"], config["use_directory_urls"]))
    return files


def on_page_markdown(markdown, page, config, files):
    """Generated parts filled in; `../benchmarks/results/...` links pointed at the site's copy."""
    return REPO_LINK.sub(r"](\1)", expand(markdown))
