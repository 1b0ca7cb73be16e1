"""The README and docs/ name only things that exist, and say what the code does: every
``crossval`` command and flag they show, every ``python -m`` module, every relative link,
every folder of the layout table; the Python API example runs; the suite schema lists every
key the validator accepts; the engine contract lists every field of the data types and
every class attribute of ``Engine``. Cheap (one short simulation), and it catches docs
drifting from the code."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
DOCS = {p.name: p.read_text(encoding="utf-8") for p in sorted((ROOT / "docs").glob("*.md"))}
#: the hand-written texts (docs/cli.md is generated from the parser: tests/test_cli.py)
WRITTEN = {"README.md": README, **{f"docs/{k}": v for k, v in DOCS.items() if k != "cli.md"}}


def test_docs_exist():
    assert {"getting-started.md", "suite-schema.md", "cli.md", "python-api.md", "engines.md",
            "findings.md"} <= set(DOCS)
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert (ROOT / "CHANGELOG.md").is_file()


def test_readme_is_short_and_starts_with_the_two_commands():
    lines = README.splitlines()
    assert len(lines) <= 80, f"README has {len(lines)} lines: details belong in docs/"
    block = README.split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
    assert block[0].startswith("pip install -e . && crossval run --report"), block
    assert block[1].startswith("pip install -e '.[test]' && python -m pytest"), block


def _subparsers():
    from crossval.cli import build_parser
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


@pytest.mark.parametrize("name", sorted(WRITTEN))
def test_crossval_commands_and_flags_exist(name):
    text = WRITTEN[name]
    subs = _subparsers()
    commands = re.findall(r"`crossval ([a-z][\w-]*)([^`]*)`", text)
    commands += re.findall(r"^crossval ([a-z][\w-]*)(.*)$", text, flags=re.M)
    problems = []
    for cmd, rest in commands:
        if cmd not in subs:
            problems.append(f"{name}: crossval {cmd}: no such command")
            continue
        known = {s for a in subs[cmd]._actions for s in a.option_strings}
        problems += [f"{name}: crossval {cmd} {flag}: no such option"
                     for flag in re.findall(r"(--[\w-]+)", rest.split("#")[0]) if flag not in known]
    assert not problems, problems


@pytest.mark.parametrize("name", sorted(WRITTEN))
def test_python_m_modules_and_links_exist(name):
    text = WRITTEN[name]
    base = ROOT if name == "README.md" else ROOT / "docs"
    modules = set(re.findall(r"python -m ([\w.]+)", text)) - {"pytest", "pip"}
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    assert not missing, f"{name} runs modules that do not exist: {missing}"
    links = [t for t in re.findall(r"\]\(([^)#]+)\)", text) if "://" not in t]
    broken = [t for t in links if not (base / t).exists()]
    assert not broken, f"{name}: broken links {broken}"


def test_readme_layout_names_existing_folders():
    rows = re.findall(r"^\|\s*`([\w./-]+/)`\s*\|(.*)\|\s*$", README, flags=re.M)
    folders = {f for f, _ in rows}
    assert folders >= {"models/", "reference/", "crossval/", "tests/", "docs/"}
    missing = [f for f in folders if not (ROOT / f).is_dir()]
    for folder, rest in rows:
        for item in re.findall(r"`([^`]+)`", rest):
            if re.search(r"\.(py|md|toml|json)$|/$", item):
                top = item.split("/")[0] + "/"
                where = ROOT if top in folders else ROOT / folder
                if not list(where.glob(item.rstrip("/"))):
                    missing.append(f"{folder}: {item}")
    assert not missing, missing


def test_python_api_example_runs(monkeypatch, capsys):
    """The code blocks of docs/python-api.md, in order, as one script from the repository
    root (it reads the committed reports/default)."""
    blocks = re.findall(r"```python\n(.*?)```", DOCS["python-api.md"], flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(ROOT)
    exec(compile("\n".join(blocks), "docs/python-api.md", "exec"), {"__name__": "__docs__"})
    out = capsys.readouterr().out
    assert "flutter load 199.41 N" in out and "statuses ['ok', 'ok', 'ok']" in out


def _table_keys(text: str, heading: str) -> set[str]:
    """The backticked words of the first column of the table(s) under ``heading`` (up to
    the next heading of any level)."""
    start = text.index(heading)
    nxt = re.search(r"^#{2,3} ", text[start + len(heading):], flags=re.M)
    body = text[start:start + len(heading) + nxt.start()] if nxt else text[start:]
    keys = set()
    for cell in re.findall(r"^\|\s*([^|]+?)\s*\|", body, flags=re.M):
        keys |= set(re.findall(r"`([\w.]+)`", cell))
    return keys


def test_suite_schema_lists_every_key():
    """Every key the suite validator accepts is in docs/suite-schema.md, and every key
    documented there is accepted."""
    import crossval.suite as S
    from crossval.studies.registry import REGISTRY
    text = DOCS["suite-schema.md"]
    want = {
        "## Top level": set(S._TOP_KEYS),
        "## `[[case]]`": set(S._CASE_KEYS),
        "### `settings.<simulator>`": set(S._MODEL_SETTING_KEYS | S._ENGINE_SETTING_KEYS),
        "## `[[checks]]`": set(S._CHECK_KEYS),
    }
    problems = []
    for name, study in REGISTRY.items():  # every registered study: its table and keys
        heading = f"## Study `[{name}]`"
        if heading not in text:
            problems.append(f"{heading}: missing (a study a suite can declare)")
            continue
        cls = study.config_class()
        if cls is not None:
            want[heading] = {f.name for f in dataclasses.fields(cls) if f.init} - {"params"}
        else:
            want[heading] = set(importlib.import_module(study.module).DEFAULT_CONFIG)
    for heading, keys in want.items():
        documented = _table_keys(text, heading)
        problems += [f"{heading}: `{k}` not documented" for k in sorted(keys - documented)]
        problems += [f"{heading}: `{k}` documented but not accepted"
                     for k in sorted(documented - keys)]
    problems += [f"params: `{k}` not documented" for k in sorted(S._PARAM_KEYS)
                 if f"`{k}`" not in text]
    assert not problems, "docs/suite-schema.md is out of date:\n" + "\n".join(problems)


def test_engine_contract_lists_every_field():
    from models.column import ColumnParams, ColumnState
    from models.engines.base import Engine
    from models.settings import RunSettings
    from models.trajectory import Trajectory
    text = DOCS["engines.md"]
    missing = [f"{cls.__name__}.{f.name}" for cls in (ColumnParams, ColumnState, RunSettings,
                                                       Trajectory)
               for f in dataclasses.fields(cls) if f"`{f.name}`" not in text]
    attrs = [a for a in Engine.__annotations__ if not a.startswith("_")]
    missing += [f"Engine.{a}" for a in attrs if f"`{a}`" not in text]
    assert not missing, f"docs/engines.md does not describe: {missing}"
    for duty in ("tip_load", "max_angle", "max_steps", "max_wall_time", '"dead"'):
        assert duty in text, duty
    assert "python -m pytest tests/test_engines.py -k my-engine" in text
