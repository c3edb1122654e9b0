"""Docs that cannot drift: every path the docs, the README, the package's docstrings and the config comments cite
exists (or, for stage outputs, is declared by a stage in dvc.yaml), and every Markdown link resolves."""

from __future__ import annotations

import fnmatch
import itertools
import re
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SOURCE_DIRS = ("docs", "pipeline", "conf", "tests", "benchmarks", ".ci")
OUTPUT_DIRS = ("data", "plots", "metrics")
ROOT_FILES = ("README.md", "dvc.yaml", "dvc.lock", "params.yaml", "pyproject.toml", "constraints.txt",
              "DESIGN.md", "CHANGELOG.md")
# Files a user is told to create (examples in the README and docs), not files of the project.
USER_FILES = {"conf/wing/mywing.yaml", "data/raw/mywing.mat", "data/raw/my_campaign.nc"}

_TOP = "|".join(re.escape(d) for d in SOURCE_DIRS + OUTPUT_DIRS)
PATH = re.compile(r"(?<![\w./~$-])((?:" + _TOP + r")/[\w./<>*{},-]*[\w>*}]|(?:"
                  + "|".join(re.escape(f) for f in ROOT_FILES) + r")\b)")
LINK = re.compile(r"\[[^\]]+\]\(([^)\s#]+)(#[^)]*)?\)")


HISTORY = {"docs/metric-keys.md"}   # the renaming record: its "old" column names what no longer exists


def cited_files() -> list[Path]:
    files = [ROOT / "README.md", *[p for p in sorted((ROOT / "docs").rglob("*.md"))
                                   if str(p.relative_to(ROOT)) not in HISTORY]]
    files += sorted((ROOT / "pipeline").rglob("*.py")) + sorted((ROOT / "conf").rglob("*.yaml"))
    return files


def _braces(text: str) -> list[str]:
    """Shell-style brace expansion of ``a_{30,40}ms`` (a brace without a comma is a placeholder)."""
    parts = re.split(r"(\{[^{}]*\})", text)
    options = [p[1:-1].split(",") if p.startswith("{") and "," in p else (["*"] if p.startswith("{") else [p])
               for p in parts]
    return ["".join(c) for c in itertools.product(*options)]


def patterns(cited: str) -> list[str]:
    """Glob patterns of a cited path: ``<placeholders>`` and ``{a,b}`` alternatives expanded."""
    cited = re.sub(r"<[^<>]*>", "*", cited.rstrip("/."))
    return _braces(cited)


def _param(params: dict, dotted: str):
    node = params
    for part in dotted.split("."):
        node = node[part]
    return node


def dvc_outputs() -> list[str]:
    """Output paths (and metrics files) declared by the stages, ``foreach`` items and ``${params}`` expanded."""
    doc = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    params = yaml.safe_load((ROOT / "params.yaml").read_text())

    def resolve(text: str, item=None) -> str:
        text = text.replace("${item}", str(item)) if item is not None else text
        return re.sub(r"\$\{([\w.]+)\}", lambda m: str(_param(params, m.group(1))), text)

    out = []
    for stage in doc["stages"].values():
        body, items = (stage["do"], stage["foreach"]) if "foreach" in stage else (stage, [None])
        if isinstance(items, str):
            items = _param(params, items.strip("${}"))
        for item in items:
            for key in ("outs", "metrics", "plots"):
                for entry in body.get(key, []):
                    path = next(iter(entry)) if isinstance(entry, dict) else entry
                    out.append(resolve(path, item))
    return out


def _covered(pattern: str, output: str) -> bool:
    """Whether the declared ``output`` (a file or a folder) is, contains, or lies inside a path of ``pattern``."""
    p, o = pattern.split("/"), output.split("/")
    return all(fnmatch.fnmatch(a, b) for a, b in zip(o, p))


def _exists(pattern: str, outputs: list[str]) -> bool:
    if pattern in USER_FILES:
        return True
    if pattern.split("/", 1)[0] in OUTPUT_DIRS:
        return any(_covered(pattern, o) for o in outputs) or any(ROOT.glob(pattern))
    return any(ROOT.glob(pattern)) if any(c in pattern for c in "*?[") else (ROOT / pattern).exists()


def broken_citations() -> list[str]:
    outputs = dvc_outputs()
    broken = []
    for file in cited_files():
        text = file.read_text()
        for lineno, line in enumerate(text.splitlines(), 1):
            for cited in PATH.findall(line):
                cited = cited.split("</", 1)[0]
                if cited.count("{") != cited.count("}"):
                    continue   # code (an f-string), not a citation
                if not all(_exists(p, outputs) for p in patterns(cited)):
                    broken.append(f"{file.relative_to(ROOT)}:{lineno}: {cited}")
    return broken


def test_every_cited_path_exists():
    assert broken_citations() == []


def test_every_markdown_link_resolves():
    broken = []
    for file in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for lineno, line in enumerate(file.read_text().splitlines(), 1):
            for target, _ in LINK.findall(line):
                if re.match(r"[a-z]+://", target):
                    continue
                if not (file.parent / target).resolve().exists():
                    broken.append(f"{file.relative_to(ROOT)}:{lineno}: {target}")
    assert broken == []


def test_generated_tables_are_those_of_the_committed_metrics():
    from pipeline.report.docs_tables import stale_blocks

    stale = stale_blocks(ROOT)
    assert stale == [], f"regenerate with `python -m pipeline.report.docs_tables`: {stale}"


def _git(root: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


def test_a_users_own_repro_does_not_make_the_generated_tables_stale_but_a_wrong_number_does(tmp_path):
    """The blocks are checked against the committed metrics and against the working tree's: a rerun that
    changes a wall time (design effort, another machine) leaves them current; a doc whose number matches
    neither is stale."""
    import json

    from pipeline.report.docs_tables import stale_blocks

    if not _git_has("HEAD"):
        pytest.skip("not a git checkout: the committed metrics the docs were generated from cannot be read")
    repo, tmp_path = tmp_path, tmp_path / "project"          # the project in a folder below the repository's top
    tmp_path.mkdir()
    # the committed metrics and doc (HEAD), not the working tree's: a pipeline run in this checkout (the README's
    # main command before its test command) rewrote metrics/ with its own numbers (issue 23)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "HEAD", "--", "metrics", "docs/verification.md"],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tmp_path)], input=archive, check=True)
    (tmp_path / "README.md").write_text("no generated blocks\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "committed run")
    params = ROOT / "params.yaml"
    assert stale_blocks(tmp_path, params) == []

    timings = tmp_path / "metrics" / "timings" / "train_flap4.json"
    payload = json.loads(timings.read_text())
    payload["train_wall_s"] = payload["train_wall_s"] * 3 + 17.0     # the user's slower machine
    timings.write_text(json.dumps(payload))
    assert stale_blocks(tmp_path, params) == []

    doc = tmp_path / "docs" / "verification.md"
    row = next(line for line in doc.read_text().splitlines() if line.startswith("| training metric"))
    cells = row.split("|")
    cells[2] = " 12.3 "                                       # the value column: a number no run wrote
    doc.write_text(doc.read_text().replace(row, "|".join(cells)))
    assert stale_blocks(tmp_path, params) == ["docs/verification.md: verify-headline"]


def _git_has(commit: str) -> bool:
    return subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}^{{commit}}"],
                          capture_output=True).returncode == 0


MEASURED = re.compile(r"(^|[.(]\s*|\|\s*)Measured\b|^#+ Measured")
COMMIT = re.compile(r"commits? `([0-9a-f]{7,40})`(?: and[^`]*`([0-9a-f]{7,40})`)?")


def test_measured_numbers_carry_the_commit_they_were_measured_on():
    """A paragraph that reports a measurement ("Measured ...") names the commit it was recorded in (a hash
    that exists); numbers of the current run come from generated tables instead."""
    if not _git_has("HEAD"):
        pytest.skip("not a git checkout")
    missing, unknown = [], []
    for file in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        paragraphs = re.split(r"\n\s*\n", file.read_text())
        for paragraph in paragraphs:
            if not any(MEASURED.search(line) for line in paragraph.splitlines()):
                continue
            if paragraph.lstrip().startswith("#"):
                continue   # a heading: its paragraphs below carry the commit
            hashes = [h for pair in COMMIT.findall(paragraph) for h in pair if h]
            if not hashes:
                missing.append(f"{file.relative_to(ROOT)}: {paragraph.strip()[:80]}")
            unknown += [f"{file.relative_to(ROOT)}: {h}" for h in hashes if not _git_has(h)]
    assert missing == [] and unknown == []


@pytest.mark.parametrize("text,found", [
    ("see ``docs/formats/ase_model.md`` and (DESIGN.md)", ["docs/formats/ase_model.md", "DESIGN.md"]),
    ("~/.cache/gla-pipeline/numba and $HOME/data/x", []),
    ("`data/models/ase_{30,40,50}ms.nc`", ["data/models/ase_{30,40,50}ms.nc"]),
])
def test_the_scanner_finds_citations(text, found):
    assert PATH.findall(text) == found


def test_the_scanner_sees_a_missing_file():
    outputs = dvc_outputs()
    assert not _exists("docs/formats/no_such_format.md", outputs)
    assert not _exists("metrics/no_such_stage.json", outputs)
    assert all(_exists(p, outputs) for p in patterns("data/models/ase_{30,40,50}ms.nc"))
    assert all(_exists(p, outputs) for p in patterns("data/policies/<set>/actor_numpy.npz"))
