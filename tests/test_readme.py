"""README.md starts with the two set-up commands, and CI runs the README's test command."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("```bash", 1)[1].split("```", 1)[0]
    return [ln.strip() for ln in block.strip().splitlines()]


def test_readme_begins_with_two_setup_commands():
    cmds = _setup_commands()
    assert len(cmds) == 2
    assert cmds[0].startswith("python -m pip install . && semiactive ")
    assert cmds[1] == 'python -m pip install ".[test]" && python -m pytest'


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert _setup_commands()[1] in [ln.strip() for ln in ci]
