"""The README and docs/ as a user reads them: every code block runs as written.

Fenced blocks of ``README.md`` and ``docs/*.md`` are collected with their language and an
optional marker on the line just above the fence, ``<!-- docs-test: MODE -->``:

* ``python`` blocks run in a fresh interpreter, in an empty folder (with ``models/`` and
  ``benchmarks/`` of the repository linked in).  Default mode ``fast``: the default suite
  runs them; ``slow`` ones (training, long simulations) run with ``-m slow``.
* ``bash`` / ``console`` blocks: every command is checked without running it.  A Python
  program of this project (``python -m MODULE``, ``python SCRIPT.py``, ``drill-env``) is
  started with the block's exact arguments up to its ``ArgumentParser.parse_args``, which
  must accept them (then it stops: nothing runs).  Foreign tools (pip, pytest, tensorboard)
  must list every option the block uses in their ``--help``.  Blocks marked ``run`` are also
  executed with bash, in the empty folder, by the slow test.
* ``text`` blocks that are command synopses (a line starting with ``drill-env`` or
  ``python -m``): every ``--option`` they show must be an option of that program.

Besides: links stay inside the repository and resolve, the README's test command is the one
``.ci/run`` runs, and the package files (LICENSE, CHANGELOG.md, CITATION.cff, py.typed) say
what pyproject.toml says.
"""

from __future__ import annotations

import functools
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

PYTHON_LANGS = {"python"}
SHELL_LANGS = {"bash", "console", "sh"}
OTHER_LANGS = {"text", "yaml", "json", "toml"}
MODES = {"python": {"fast", "slow"}, "shell": {"parse", "run"}, "other": {"none"}}
DEFAULT_MODE = {"python": "fast", "shell": "parse", "other": "none"}

FENCE = re.compile(r"^```(.*)$")
MARKER = re.compile(r"^<!--\s*docs-test:\s*(\S+)\s*-->\s*$")
PYTHON_TIMEOUT_S = {"fast": 300, "slow": 1200}
SHELL_RUN_TIMEOUT_S = 1200


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # 1-based line of the opening fence
    lang: str
    mode: str
    code: str

    @property
    def kind(self) -> str:
        if self.lang in PYTHON_LANGS:
            return "python"
        if self.lang in SHELL_LANGS:
            return "shell"
        return "other"

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def parse_blocks(path: Path) -> list[Block]:
    """Every fenced block of a markdown file; raises ValueError on an unclosed fence."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(1).strip(), i
        j = i - 1
        while j >= 0 and not lines[j].strip():
            j -= 1
        marker = MARKER.match(lines[j]) if j >= 0 and j >= i - 2 else None
        k = i + 1
        while k < len(lines) and lines[k].rstrip() != "```":
            k += 1
        if k == len(lines):
            raise ValueError(f"{path}:{start + 1}: fence never closed")
        block = Block(path, start + 1, lang, "", "\n".join(lines[i + 1:k]) + "\n")
        mode = marker.group(1) if marker else DEFAULT_MODE[block.kind]
        blocks.append(Block(path, start + 1, lang, mode, block.code))
        i = k + 1
    return blocks


ALL_BLOCKS = [b for p in DOC_FILES for b in parse_blocks(p)]


def _unique(blocks):
    """One entry per distinct code text (the README repeats a block of docs/)."""
    seen, out = set(), []
    for b in blocks:
        if (b.kind, b.code) not in seen:
            seen.add((b.kind, b.code))
            out.append(b)
    return out


def _ids(blocks):
    return [b.where for b in blocks]


# --------------------------------------------------------------------------------------
# shell commands


def split_commands(code: str) -> list[list[str]]:
    """Simple commands of a shell block: continuation lines joined, comments dropped,
    split at ``&&``, ``||``, ``;`` and ``|``."""
    text = code.replace("\\\n", " ")
    commands = []
    for line in text.splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=";&|")
        lexer.whitespace_split = True
        lexer.commenters = "#"
        current: list[str] = []
        for token in lexer:
            if token in {"&&", "||", ";", "|", "&"}:
                if current:
                    commands.append(current)
                current = []
            else:
                current.append(token)
        if current:
            commands.append(current)
    return commands


@dataclass(frozen=True)
class Program:
    """How a command line maps to a Python entry: ``module`` (run as ``python -m``) or
    ``script`` (a path), with the arguments it receives; ``tool``: a foreign program
    checked against its ``--help``; ``shell``: a shell utility, not checked."""
    kind: str  # "module", "script", "tool" or "shell"
    target: str
    argv: tuple[str, ...]
    help_cmd: tuple[str, ...] = ()


FOREIGN_MODULES = {"pip", "pytest"}
SHELL_UTILITIES = {"cd", "export", "mkdir", "ls", "cat", "echo", "rm", "cp", "mv", "head", "tail", "wc"}


def program_of(argv: list[str], where: str) -> Program:
    words = list(argv)
    while words and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", words[0]):
        words.pop(0)  # VAR=value prefixes
    if not words:
        raise AssertionError(f"{where}: empty command {argv!r}")
    exe, rest = words[0], words[1:]
    if exe in SHELL_UTILITIES:
        return Program("shell", exe, tuple(rest))
    if exe in {"python", "python3"}:
        if rest[:1] == ["-m"] and len(rest) >= 2:
            module, args = rest[1], rest[2:]
            if module in FOREIGN_MODULES:
                sub = args[:1] if module == "pip" and args else []
                return Program("tool", module, tuple(args), (sys.executable, "-m", module, *sub, "--help"))
            return Program("module", module, tuple(args))
        if rest and rest[0].endswith(".py"):
            return Program("script", rest[0], tuple(rest[1:]))
        raise AssertionError(f"{where}: cannot check `{shlex.join(words)}`")
    if exe == "drill-env":
        assert shutil.which("drill-env") or (Path(sys.executable).parent / "drill-env").exists(), \
            "the drill-env console script is not installed"
        return Program("module", "drill_env", tuple(rest))
    if exe == "pip":
        sub = rest[:1]
        return Program("tool", "pip", tuple(rest), (sys.executable, "-m", "pip", *sub, "--help"))
    if exe == "tensorboard":
        tb = shutil.which("tensorboard") or str(Path(sys.executable).parent / "tensorboard")
        return Program("tool", "tensorboard", tuple(rest), (tb, "--help"))
    raise AssertionError(f"{where}: no checker for the program {exe!r} in `{shlex.join(words)}` "
                         "(teach tests/test_docs.py:program_of about it)")


def _options_used(argv) -> list[str]:
    return [a.split("=", 1)[0] for a in argv if re.fullmatch(r"--?[A-Za-z][-A-Za-z0-9_]*(=.*)?", a)]


# Runs in a subprocess: each job starts a module or script with the given argv until its
# ArgumentParser.parse_args, records whether the parser accepted the argv and which options
# it has (with those of the chosen subcommand), then stops it.
_PARSE_RUNNER = r'''
import argparse, contextlib, io, json, runpy, sys

class _Stop(BaseException):
    pass

def _options(parser, argv):
    opts = set(parser._option_string_actions)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word in argv:
                if word in action.choices:
                    opts |= _options(action.choices[word], argv[argv.index(word) + 1:])
                    break
    return opts

_state = {}
_orig_parse_args = argparse.ArgumentParser.parse_args
_orig_parse_known = argparse.ArgumentParser.parse_known_args

def _intercept(self, args=None, namespace=None, known=False):
    if _state.get("inside"):
        return (_orig_parse_known if known else _orig_parse_args)(self, args, namespace)
    argv = list(sys.argv[1:] if args is None else args)
    _state["options"] = sorted(_options(self, argv))
    err = io.StringIO()
    _state["inside"] = True
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            (_orig_parse_known if known else _orig_parse_args)(self, args, namespace)
        _state["ok"], _state["error"] = True, ""
    except SystemExit as exc:  # an argparse error (status 2), or --help / --version (0)
        ok = exc.code in (0, None)
        _state["ok"], _state["error"] = ok, "" if ok else err.getvalue().strip() or f"exit {exc.code}"
    finally:
        _state["inside"] = False
    raise _Stop

argparse.ArgumentParser.parse_args = lambda self, args=None, namespace=None: _intercept(self, args, namespace)
argparse.ArgumentParser.parse_known_args = lambda self, args=None, namespace=None: _intercept(self, args, namespace, True)

results = []
for job in json.loads(sys.stdin.read()):
    _state.clear()
    sys.argv = [job["target"], *job["argv"]]
    try:
        if job["kind"] == "module":
            runpy.run_module(job["target"], run_name="__main__", alter_sys=True)
        else:
            runpy.run_path(job["target"], run_name="__main__")
        outcome = {"ok": False, "error": "the program never called ArgumentParser.parse_args"}
    except _Stop:
        outcome = {"ok": _state["ok"], "error": _state["error"], "options": _state["options"]}
    except SystemExit as exc:
        outcome = {"ok": False, "error": f"exited with {exc.code} before parsing its arguments"}
    except Exception as exc:
        outcome = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
    results.append(outcome)
print("@@RESULTS@@" + json.dumps(results))
'''


def start_parsers(jobs: list[Program]):
    """Start the parse runner on ``jobs``; returns a function that waits for its results."""
    payload = json.dumps([{"kind": j.kind, "target": j.target, "argv": list(j.argv)} for j in jobs])
    proc = subprocess.Popen([sys.executable, "-c", _PARSE_RUNNER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=_env())

    def results() -> list[dict]:
        out, err = proc.communicate(payload, timeout=600)
        marker = out.rfind("@@RESULTS@@")
        assert marker >= 0, f"parser runner failed:\n{out[-3000:]}\n{err[-3000:]}"
        return json.loads(out[marker + len("@@RESULTS@@"):])

    return results


def _env() -> dict:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def synopsis_commands(block: Block) -> list[tuple[list[str], list[str]]]:
    """(program words, options shown) of each command of a ``text`` synopsis block."""
    out, current = [], None
    for line in block.code.splitlines():
        stripped = line.strip()
        words = stripped.split()
        if words and (words[0] == "drill-env" or words[:2] == ["python", "-m"]):
            head = words[:2] if words[0] == "drill-env" else words[:3]
            if words[0] == "drill-env" and len(words) > 1 and words[1].startswith("-"):
                head = words[:1]
            current = (head, [])
            out.append(current)
            stripped = " ".join(words[len(head):])
        if current is not None:
            current[1].extend(re.findall(r"(?<![\w-])(--?[A-Za-z][-A-Za-z0-9_]*)", stripped))
    return [(head, sorted(set(opts))) for head, opts in out]


SHELL_BLOCKS = [b for b in ALL_BLOCKS if b.kind == "shell"]
SYNOPSES = [b for b in ALL_BLOCKS if b.lang == "text" and synopsis_commands(b)]


def test_every_block_is_checked():
    """Each fence names a language this test knows, with a marker valid for it; the docs
    hold blocks of each kind this file checks."""
    assert DOC_FILES[0].name == "README.md" and len(DOC_FILES) > 1
    for b in ALL_BLOCKS:
        assert b.lang in PYTHON_LANGS | SHELL_LANGS | OTHER_LANGS, \
            f"{b.where}: fence language {b.lang!r} (name one of python, bash, text, ...)"
        assert b.mode in MODES[b.kind], f"{b.where}: marker {b.mode!r} not one of {sorted(MODES[b.kind])}"
    kinds = {b.kind for b in ALL_BLOCKS}
    assert {"python", "shell"} <= kinds
    assert any(b.mode == "run" for b in SHELL_BLOCKS)


def test_fence_parser_on_a_known_text(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("intro\n\n<!-- docs-test: slow -->\n```python\nprint(1)\n```\n\n```bash\nls\n```\n")
    blocks = parse_blocks(md)
    assert [(b.line, b.lang, b.mode, b.code) for b in blocks] == [
        (4, "python", "slow", "print(1)\n"), (8, "bash", "parse", "ls\n")]
    md.write_text("```python\nprint(1)\n")
    with pytest.raises(ValueError, match="never closed"):
        parse_blocks(md)


def test_split_commands():
    code = "pip install a && python -m x --f 1 \\\n  --g 2  # note\nls | wc -l; echo 'a && b'\n"
    assert split_commands(code) == [["pip", "install", "a"], ["python", "-m", "x", "--f", "1", "--g", "2"],
                                    ["ls"], ["wc", "-l"], ["echo", "a && b"]]


SELF_CHECK = [Program("module", "drill_env", ("modes", "--no-such-flag")),
              Program("module", "drill_env", ("simulate", "--order", "sideways")),
              Program("module", "drill_env", ("modes", "--count", "3")),
              Program("module", "drill_env", ("simulate", "--help"))]


@functools.cache
def _checked_commands():
    """Every shell command and synopsis of the docs, checked once: the project's programs
    in one interpreter (``SELF_CHECK`` first), the foreign tools' ``--help`` alongside."""
    jobs, labels, tools = list(SELF_CHECK), [None] * len(SELF_CHECK), {}
    for b in SHELL_BLOCKS:
        for argv in split_commands(b.code):
            prog = program_of(argv, b.where)
            if prog.kind == "shell":
                continue  # cd, mkdir, ...: nothing of this project to check
            if prog.kind == "tool":
                tools.setdefault(prog.help_cmd, []).append((b.where, argv, _options_used(prog.argv)))
            else:
                jobs.append(prog)
                labels.append((b.where, shlex.join(argv), None))
    for b in SYNOPSES:
        for head, opts in synopsis_commands(b):
            prog = program_of(head, b.where)
            jobs.append(Program(prog.kind, prog.target, prog.argv[:1]))
            labels.append((b.where, " ".join(head) + " (synopsis)", opts))
    _started_fast_blocks()  # the fast Python blocks run meanwhile
    helps = {cmd: subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   cwd=ROOT, env=_env()) for cmd in tools}
    results = start_parsers(jobs)()
    help_texts = {}
    for cmd, proc in helps.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, f"`{shlex.join(cmd)}` failed: {err[-2000:]}"
        help_texts[cmd] = out
    return results[:len(SELF_CHECK)], list(zip(labels[len(SELF_CHECK):], results[len(SELF_CHECK):])), \
        [(help_texts[cmd], uses, cmd) for cmd, uses in tools.items()]


def test_parse_runner_rejects_a_wrong_flag():
    """The checker itself fails on a flag the program does not have, and on a bad value."""
    bad = _checked_commands()[0]
    assert not bad[0]["ok"] and "--no-such-flag" in bad[0]["error"]
    assert not bad[1]["ok"] and "sideways" in bad[1]["error"]
    assert bad[2]["ok"] and "--spin-rpm" in bad[2]["options"]
    assert bad[3]["ok"] and "--duration-s" in bad[3]["options"] and "--spin-rpm" not in bad[3]["options"]


def test_shell_commands_parse():
    """Every command of every bash block is accepted by its program's own parser (or, for
    pip, pytest and tensorboard, uses only options their --help lists); every option of a
    command synopsis exists."""
    _, checked, tools = _checked_commands()
    assert checked and tools
    problems = []
    for (where, text, synopsis_opts), result in checked:
        if synopsis_opts is None:
            if not result["ok"]:
                problems.append(f"{where}: `{text}`: {result['error']}")
        else:
            missing = sorted(set(synopsis_opts) - set(result.get("options", [])))
            if "options" not in result:
                problems.append(f"{where}: `{text}`: {result['error']}")
            elif missing:
                problems.append(f"{where}: `{text}` shows options the program lacks: {missing}")
    for help_text, uses, help_cmd in tools:
        for where, argv, options in uses:
            for opt in options:
                if not re.search(rf"(?<![\w-]){re.escape(opt)}(?![\w-])", help_text):
                    problems.append(f"{where}: `{shlex.join(argv)}`: {opt} is not in `{shlex.join(help_cmd)}`")
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------------------
# running the blocks


def _workdir(parent: Path) -> Path:
    """An empty folder with the repository's shipped models and benchmark scripts linked in:
    what the blocks write stays out of the checkout."""
    work = Path(parent) / "work"
    work.mkdir()
    for name in ("models", "benchmarks"):
        (work / name).symlink_to(ROOT / name, target_is_directory=True)
    return work


def _start_python(block: Block, parent: Path) -> subprocess.Popen:
    work = _workdir(parent)
    script = work / "block.py"
    script.write_text(block.code)
    return subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=work, env=_env())


def _finish(block: Block, proc: subprocess.Popen, timeout_s: float):
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"{block.where} ran over {timeout_s} s:\n{out[-2000:]}\n{err[-3000:]}")
    assert proc.returncode == 0, f"{block.where} failed:\n{out[-3000:]}\n{err[-5000:]}"


FAST_PYTHON = _unique([b for b in ALL_BLOCKS if b.kind == "python" and b.mode == "fast"])
SLOW_PYTHON = _unique([b for b in ALL_BLOCKS if b.kind == "python" and b.mode == "slow"])
RUN_SHELL = _unique([b for b in SHELL_BLOCKS if b.mode == "run"])
_SCRATCH: list[tempfile.TemporaryDirectory] = []


@functools.cache
def _started_fast_blocks() -> dict[Block, subprocess.Popen]:
    """The fast Python blocks, all started at once (each in its own interpreter and folder):
    most of their time is imports and waiting, so they share the cores well."""
    started = {}
    for block in FAST_PYTHON:
        scratch = tempfile.TemporaryDirectory(prefix="drill_env_docs_")
        _SCRATCH.append(scratch)
        started[block] = _start_python(block, Path(scratch.name))
    return started


@pytest.fixture(scope="module", autouse=True)
def _cleanup_scratch():
    yield
    if _started_fast_blocks.cache_info().currsize:  # blocks left running by a failed test
        for proc in _started_fast_blocks().values():
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    for scratch in _SCRATCH:
        scratch.cleanup()


@pytest.mark.parametrize("block", FAST_PYTHON, ids=_ids(FAST_PYTHON))
def test_python_block_runs(block):
    _finish(block, _started_fast_blocks()[block], PYTHON_TIMEOUT_S["fast"])


@pytest.mark.slow
@pytest.mark.parametrize("block", SLOW_PYTHON, ids=_ids(SLOW_PYTHON))
def test_slow_python_block_runs(block, tmp_path):
    _finish(block, _start_python(block, tmp_path), PYTHON_TIMEOUT_S["slow"])


@pytest.mark.slow
@pytest.mark.parametrize("block", RUN_SHELL, ids=_ids(RUN_SHELL))
def test_shell_block_runs(block, tmp_path):
    work = _workdir(tmp_path)
    env = _env()
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block.code], capture_output=True, text=True,
                          cwd=work, timeout=SHELL_RUN_TIMEOUT_S, env=env)
    assert proc.returncode == 0, f"{block.where} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"


# --------------------------------------------------------------------------------------
# links and the package's files

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*)$", text, flags=re.M)}


def test_slug():
    assert _slug("Many envs at once: the native vector env") == "many-envs-at-once-the-native-vector-env"
    assert _slug("The `drill-env` CLI") == "the-drill-env-cli"


@pytest.mark.parametrize("path", DOC_FILES, ids=[str(p.relative_to(ROOT)) for p in DOC_FILES])
def test_links_stay_inside_the_repository_and_resolve(path):
    text = path.read_text(encoding="utf-8")
    assert "../shared" not in text, f"{path.name} points outside the repository (../shared)"
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target):  # http(s), mailto: external
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        assert dest.is_relative_to(ROOT), f"{path.name}: link {target!r} leaves the repository"
        assert dest.exists(), f"{path.name}: link {target!r} does not resolve"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{path.name}: no heading for #{anchor} in {dest.name}"


def test_readme_test_command_is_the_one_ci_runs():
    ci_commands = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
                   if line.strip().startswith("python -m pytest")]
    assert ci_commands == ["python -m pytest"]
    quick_start = [b for b in ALL_BLOCKS if b.path.name == "README.md" and b.kind == "shell"][0]
    commands = [shlex.join(c) for c in split_commands(quick_start.code)]
    assert ci_commands[0] in commands, commands


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_license_is_mit_as_pyproject_says():
    text = (ROOT / "LICENSE").read_text()
    assert _pyproject()["license"] in ({"text": "MIT"}, "MIT")
    assert text.startswith("MIT License\n") and "Copyright (c)" in text and "drill_env contributors" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in text


def test_changelog_has_the_current_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert text.startswith("# Changelog\n")
    headings = re.findall(r"^## \[([^\]]+)\]", text, flags=re.M)
    assert headings[0] == "Unreleased"
    assert _pyproject()["version"] in headings


def test_citation_file():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0"
    assert {"message", "title", "authors"} <= set(cff)
    assert cff["version"] == _pyproject()["version"] and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert paper["type"] == "article"
    assert paper["title"] == "Vibration analysis of drillstrings with self-excited stick-slip oscillations"
    assert [a["family-names"] for a in paper["authors"]] == ["Khulief", "Al-Sulaiman", "Bashmal"]
    assert (paper["journal"], paper["volume"], paper["start"], paper["end"], paper["year"]) == \
        ("Journal of Sound and Vibration", 299, 540, 558, 2007)
    assert re.fullmatch(r"10\.\d{4,9}/\S+", paper["doi"])
    assert paper["doi"] in (ROOT / "README.md").read_text()


def test_py_typed_marker():
    marker = ROOT / "drill_env" / "py.typed"
    assert marker.is_file() and marker.read_text() == ""


@pytest.mark.slow
def test_wheel_carries_the_package_files(tmp_path):
    """The wheel built from this checkout ships py.typed, the LICENSE, the README as its
    long description and the compiled core (built offline with the installed scikit-build-core
    and nanobind, about 20-60 s)."""
    import zipfile

    pytest.importorskip("scikit_build_core")
    pytest.importorskip("nanobind")
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", ".ci-venv", "logs", "benchmark",
                                                             "build", "dist", "*.egg-info", "__pycache__"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                           str(src), "-w", str(tmp_path / "dist")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = (tmp_path / "dist").glob("drill_env-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "drill_env/py.typed" in names
    assert any(re.fullmatch(r"drill_env/_core\.[^/]+\.(so|pyd)", n) for n in names), names
    assert {f"training/hyperparams/{n}.yml" for n in ("ppo", "project", "sac", "td3", "tqc")} <= set(names)
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names), names
    metadata = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "License" in metadata and "MIT" in metadata
    assert "## Quick start" in metadata


def test_readme_results_are_the_shipped_benchmark():
    """The README's set-point tables are ``python -m training.report``'s output for the shipped
    benchmark (whose rows tests/test_shipped_rows.py re-runs)."""
    from training.report import DEFAULT, aggregate_table, paired_table

    result = json.loads((ROOT / DEFAULT).read_text())
    readme = (ROOT / "README.md").read_text()
    for table in (paired_table(result), aggregate_table(result)):
        assert table.strip() in readme, "README.md: regenerate its tables with python -m training.report"
