"""The documentation as a user reads it: its code runs as written, its links resolve, its citations exist.

What is checked, for README.md and every page under docs/ (the conventions for writers: docs/index.md, "Writing
these pages"):

- every fenced ``python`` block runs; the blocks of one page run in order in one namespace, from the repository
  root, so a later block may use what an earlier one defined;
- every fenced ``toml`` block is valid TOML;
- every ``uvms ...`` command line of a ``bash`` block parses with the command's own argument parser (a renamed
  option or subcommand fails here); the commands are not run;
- a block is left out of these checks only when the line before its fence is ``<!-- docs-test: skip (REASON) -->``
  (a fragment with ``...``, a long study, a file the reader supplies); output blocks have no language;
- every relative link of README.md and of docs/ resolves to a file (and docs/ links stay inside docs/, which is
  what the site holds);
- every markdown file that the source, tests, docs, benchmarks and examples cite exists in the repository.
"""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").rglob("*.md"))
PAGES = ["README.md", *DOCS]

SKIP = re.compile(r"<!--\s*docs-test:\s*skip\s*\((?P<reason>[^)]+)\)\s*-->\s*$")


def blocks(path: Path, lang: str) -> list[tuple[int, str]]:
    """(line number, code) of the fenced blocks of ``lang`` in ``path``, without the skipped ones."""
    text = path.read_text()
    found = []
    for m in re.finditer(r"^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```[ \t]*$", text, re.S | re.M):
        if m.group("lang") != lang:
            continue
        start = text.count("\n", 0, m.start())
        previous = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        if SKIP.search(previous):
            continue
        found.append((start + 1, m.group("body")))
    return found


def python_blocks(path: Path) -> list[str]:
    return [code for _, code in blocks(path, "python")]


def _pages_with(lang: str) -> list[str]:
    return [page for page in PAGES if blocks(ROOT / page, lang)]


@pytest.mark.parametrize("doc", _pages_with("python"))
def test_python_blocks_run(doc, monkeypatch):
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {}
    for line, code in blocks(ROOT / doc, "python"):
        # the block's own line numbers in a traceback
        exec(compile("\n" * line + code, doc, "exec"), namespace)


def test_the_readme_and_the_task_howto_have_python_examples():
    assert python_blocks(ROOT / "README.md") and python_blocks(ROOT / "docs/howto-new-task.md")


@pytest.mark.parametrize("doc", _pages_with("toml"))
def test_toml_blocks_are_valid(doc):
    for line, text in blocks(ROOT / doc, "toml"):
        try:
            tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise AssertionError(f"{doc}:{line}: {e}") from e


def _command_lines(code: str) -> list[str]:
    """The ``uvms`` command lines of a shell block: continuations joined, prompts and comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", code)
    out = []
    for raw in joined.splitlines():
        line = raw.strip().removeprefix("$ ")
        for part in re.split(r"\s*(?:&&|;)\s*", line):
            words = shlex.split(part, comments=True)
            if words and Path(words[0]).name == "uvms":
                out.append(part)
    return out


@pytest.mark.parametrize("doc", _pages_with("bash"))
def test_uvms_commands_in_shell_blocks_parse(doc):
    from uvms.cli import build_parser

    for line, code in blocks(ROOT / doc, "bash"):
        for command in _command_lines(code):
            argv = shlex.split(command, comments=True)[1:]
            try:
                build_parser().parse_args(argv)
            except SystemExit as e:
                raise AssertionError(f"{doc}:{line}: `{command}` does not parse") from e


# -- links -------------------------------------------------------------------------------------------------------

LINK = re.compile(r"(?<!!)\[[^\]]*\]\((?P<target>[^)\s]+)(?:\s+\"[^\"]*\")?\)|!\[[^\]]*\]\((?P<image>[^)\s]+)\)")


def relative_links(path: Path) -> list[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)  # not inside code blocks
    text = re.sub(r"`[^`\n]*`", "", text)  # nor inside code spans
    targets = [m.group("target") or m.group("image") for m in LINK.finditer(text)]
    return [t for t in targets if not re.match(r"^(?:[a-z][a-z0-9+.-]*:|#)", t)]


@pytest.mark.parametrize("doc", PAGES)
def test_relative_links_resolve(doc):
    page = ROOT / doc
    for target in relative_links(page):
        file = (page.parent / target.split("#", 1)[0]).resolve()
        assert file.exists(), f"{doc}: the link {target!r} points to nothing"
        if doc.startswith("docs/"):
            assert file.is_relative_to(ROOT / "docs"), (
                f"{doc}: the link {target!r} leaves docs/, which is all the site holds (write the path as code)")


# -- citations of markdown files ----------------------------------------------------------------------------------

CITED = re.compile(r"(?<![\w/.:-])((?:\.{1,2}/)*[\w.-]+(?:/[\w.-]+)*\.md)\b")
CITING = ["README.md", "CHANGELOG.md", "src", "tests", "docs", "bench", "examples", "studies", "tools", ".ci",
          "mkdocs.yml", "pyproject.toml"]
TEXT_SUFFIXES = {".py", ".md", ".toml", ".yml", ".yaml", ".txt", ".cfg", ".urdf", ".xacro", ""}
OUTSIDE = ("shared/" + "design", "shared/" + "seed")  # folders beside the repository (spelled apart: not cited here)
# markdown files that code writes, named where it says so: not citations
WRITTEN = {"table.md": "studies/baselines/study.py writes OUT/table.md", "OUT/table.md": "the same"}


def _citing_files():
    for name in CITING:
        path = ROOT / name
        if path.is_file():
            yield path
        elif path.is_dir():
            yield from (p for p in sorted(path.rglob("*")) if p.is_file() and p.suffix in TEXT_SUFFIXES
                        and "__pycache__" not in p.parts)


def test_every_cited_markdown_file_is_in_the_repository():
    missing = []
    for path in _citing_files():
        text = path.read_text(errors="replace")
        where = path.relative_to(ROOT)
        if any(folder in text for folder in OUTSIDE):
            missing.append(f"{where}: cites a design folder outside the repository")
        for m in CITED.finditer(text):
            cited = m.group(1)
            if cited in WRITTEN:
                continue
            if not any(p.is_file() for p in (path.parent / cited, ROOT / cited, ROOT / "docs" / cited)):
                line = text.count("\n", 0, m.start()) + 1
                missing.append(f"{where}:{line}: {cited}")
    assert not missing, "cited markdown files that are not in the repository:\n" + "\n".join(missing)


def test_the_citation_check_sees_a_missing_design_file():
    """The check above is not vacuous: a bare design name and a missing docs/ page are both caught."""
    design, page = "CONTROLLER" + ".md", "docs/nothing-here" + ".md"  # spelled apart, or this file would cite them
    text = f"see {design} §3 and {page}, and docs/controller.md §3"
    found = [m.group(1) for m in CITED.finditer(text)]
    assert found == [design, page, "docs/controller.md"]
    assert not (ROOT / design).exists() and not (ROOT / "docs" / design).exists() and not (ROOT / page).exists()


# -- what the examples in the how-tos promise --------------------------------------------------------------------


def test_the_howto_task_works_as_a_set_based_task():
    import uvms
    from uvms.control import CameraTask, JointTask, Level, RobustPolicy, SetBasedController, SetBasedTask, TaskReference

    namespace = {}
    exec(python_blocks(ROOT / "docs/howto-new-task.md")[0], namespace)
    model = uvms.load_vehicle("aiauv")
    c_shape = np.radians([45, 0, 45, 0, 45, 0, 45, 0])
    q = model.neutral_configuration()
    q[7:] = c_shape
    q[2] = 28.5  # 1.5 m above the seabed at 30 m, inside the 2 m bound
    zeta = np.zeros(model.nv)
    zeta[2] = 0.3  # sinking
    ctl = SetBasedController(model, [Level(CameraTask(), 0.0, 300.0), Level(JointTask(n_joints=8), 20.0, 15.0)],
                             [SetBasedTask(namespace["AltitudeTask"](), lower=2.0)], policy=RobustPolicy())
    out = ctl.compute(0.0, q, zeta, {"joints": TaskReference(position=c_shape)})
    assert out.active == ("altitude",) and out.sigma["altitude"] == pytest.approx(1.5)
    assert len(out.excluded_joints) == 1


def test_the_vehicle_howto_example_loads(tmp_path):
    import uvms

    text = blocks(ROOT / "docs/howto-new-vehicle.md", "toml")[0][1]
    path = tmp_path / "my_snake.toml"
    path.write_text(text)
    model = uvms.load_vehicle(path)
    assert model.n_joints == 1 and model.n_thrusters == 1 and model.description.camera is not None
