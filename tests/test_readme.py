"""Every code block of the README runs as written.

Fenced blocks are run by kind:

* ``python``: executed in a fresh namespace in a temporary working directory;
* ``bash``: each line that starts with ``hybrid-oc`` or ``python -m`` runs in a temporary
  working directory and must exit 0 (``pip install ...`` and the test command itself are
  what CI runs, so they are checked against ``.ci/run`` instead). A line ending in the
  comment ``# slow`` runs only in the slow test run; one ending in ``# exit N`` must exit
  with the documented code ``N``;
* ``toml``: a scenario file is loaded with :func:`hybrid_oc.load_scenario`, a sweep spec
  (it has ``[grid]``/``[[runs]]``) with :func:`hybrid_oc.sweep.load_spec`;
* ``text``: synopses and sample output, not run.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = [(m.group(1), m.group(2)) for m in re.finditer(r"```(\w*)\n(.*?)```", README, re.S)]


def _block_after(heading: str) -> str:
    part = README.split(heading, 1)[1]
    return re.search(r"```python\n(.*?)```", part, re.S).group(1)


def test_every_block_has_a_known_kind():
    kinds = {k for k, _ in BLOCKS}
    assert kinds <= {"python", "bash", "toml", "text"}, kinds
    assert sum(k == "python" for k, _ in BLOCKS) >= 2


def test_readme_property_test_example_runs():
    code = _block_after("## Writing your own property tests")
    code = code.replace("max_examples=10", "max_examples=2")
    assert "max_examples=2" in code
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    ns["test_mirror_reading_keeps_invariants"]()


def test_readme_setup_commands_are_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    setup = re.search(r"## Set-up.*?```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(setup) == 2
    install, test = setup
    assert 'pip install -e ".[test]"' in install and 'pip install --quiet -e ".[test]"' in ci
    assert test.strip() in ci.splitlines()


@pytest.mark.parametrize("index", [i for i, (k, _) in enumerate(BLOCKS) if k == "python"])
def test_python_block_runs(index, tmp_path, monkeypatch):
    code = BLOCKS[index][1]
    if "def test_" in code:  # the property-test example has its own test above
        pytest.skip("run by test_readme_property_test_example_runs")
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__readme__"}
    exec(compile(code, f"README.md block {index}", "exec"), ns)


def _bash_lines(slow: bool) -> list[tuple[str, int]]:
    out = []
    for kind, code in BLOCKS:
        if kind != "bash":
            continue
        for line in code.splitlines():
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            # the set-up line: its install part is what CI runs; its run part is checked
            if line.startswith("pip install") and "&&" in line:
                line = line.split("&&", 1)[1].strip()
            if line.startswith(("pip ", "python -m pytest")):
                continue
            is_slow = line.endswith("# slow")
            expect = re.search(r"# exit (\d+)$", line)
            code = int(expect.group(1)) if expect else 0
            line = line.split("  #")[0].split(" # ")[0].strip()
            if is_slow == slow and (line.startswith("hybrid-oc") or line.startswith("python -m")):
                out.append((line, code))
    return out


def _run(line: str, cwd: Path, root: Path = ROOT) -> subprocess.CompletedProcess:
    argv = shlex.split(line)
    if argv[0] == "hybrid-oc":
        argv = [sys.executable, "-m", "hybrid_oc", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, env=env, timeout=900)


def _repository_copy(tmp: Path) -> Path:
    """The repository with a copy of ``reports/`` (the report commands write their files
    next to their modules) and links to everything else: the commands run as in a
    checkout and the checkout itself is never written."""
    repo = tmp / "repo"
    repo.mkdir()
    for entry in ROOT.iterdir():
        if entry.name == ".git":
            continue
        if entry.name == "reports":
            shutil.copytree(entry, repo / "reports", ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (repo / entry.name).symlink_to(entry)
    return repo


def _prepare(cwd: Path) -> None:
    """The files the README's commands refer to, relative to the repository."""
    (cwd / "examples").symlink_to(ROOT / "examples")


@pytest.mark.parametrize(("line", "code"), _bash_lines(slow=False))
def test_bash_line_runs(line, code, tmp_path):
    _prepare(tmp_path)
    r = _run(line, tmp_path)
    assert r.returncode == code, f"{line}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize(("line", "code"), _bash_lines(slow=True))
def test_slow_bash_line_runs(line, code, tmp_path):
    # the report commands write reports/ (the README's main jobs): they run in a copy of
    # the repository, so that a test run, even an interrupted one, leaves the checkout as
    # it was
    repo = _repository_copy(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in (ROOT / "reports").rglob("*") if p.is_file()}
    r = _run(line, repo, root=repo)
    assert r.returncode == code, f"{line}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr
    after = {p: p.stat().st_mtime_ns for p in (ROOT / "reports").rglob("*") if p.is_file()}
    assert after == before  # the checkout's reports/ untouched
    if line.startswith("python -m reports.reproduce"):  # the copy got the main job's files
        md = "reports/paper_reproduction.md"
        assert (repo / md).stat().st_mtime_ns > before[ROOT / md]


@pytest.mark.parametrize("index", [i for i, (k, _) in enumerate(BLOCKS) if k == "toml"])
def test_toml_block_loads(index, tmp_path):
    import hybrid_oc as hoc
    from hybrid_oc.sweep import load_spec

    path = tmp_path / "block.toml"
    path.write_text(BLOCKS[index][1])
    text = BLOCKS[index][1]
    if re.search(r"^\[grid\]|^\[\[runs\]\]", text, re.M):
        load_spec(path)
    else:
        hoc.load_scenario(path)
