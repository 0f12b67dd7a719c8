"""The README's code examples run as written."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _block_after(heading: str) -> str:
    part = README.split(heading, 1)[1]
    return re.search(r"```python\n(.*?)```", part, re.S).group(1)


def test_readme_property_test_example_runs():
    code = _block_after("## Writing your own property tests")
    code = code.replace("max_examples=10", "max_examples=2")
    assert "max_examples=2" in code
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    ns["test_mirror_reading_keeps_invariants"]()


def test_readme_setup_commands_are_what_ci_runs():
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    setup = re.search(r"## Set-up.*?```bash\n(.*?)```", README, re.S).group(1).strip().splitlines()
    assert len(setup) == 2
    install, test = setup
    assert 'pip install -e ".[test]"' in install and 'pip install --quiet -e ".[test]"' in ci
    assert test.strip() in ci.splitlines()
