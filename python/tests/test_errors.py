"""Bad input is a Python exception carrying the library's diagnostic, never a crash: every pinned invalid
scenario of tests/invalid raises ScenarioError with the text `mrs check` prints."""

import re
import subprocess

import pytest
from conftest import ROOT

import mrs

INVALID = sorted((ROOT / "tests" / "invalid").glob("*.ron"))
assert INVALID


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_scenario_raises_the_cli_diagnostic(mrs_bin, path):
    expect = re.search(r"^// expect: (.*)$", path.read_text(), re.M)
    with pytest.raises(mrs.ScenarioError) as err:
        mrs.VecEnv(path, num_envs=1)
    text = str(err.value)
    if expect:
        assert expect.group(1).strip() in text
    cli = subprocess.run([mrs_bin, "check", str(path)], capture_output=True, text=True)
    assert cli.returncode == 2
    assert cli.stderr.startswith(f"error: {text}\n"), cli.stderr  # then `mrs check`'s summary line
    with pytest.raises(mrs.ScenarioError):
        mrs.parallel_env(path)


def test_a_syntax_error_is_located():
    path = ROOT / "tests" / "invalid" / "syntax_missing_comma.ron"
    with pytest.raises(mrs.ScenarioError, match=r"syntax_missing_comma\.ron:\d+:\d+"):
        mrs.parallel_env(path)
    assert issubclass(mrs.ScenarioError, ValueError)


def test_a_missing_file_is_an_error(tmp_path):
    with pytest.raises(mrs.ScenarioError, match="nothing.ron"):
        mrs.VecEnv(tmp_path / "nothing.ron")
