"""The README's API example runs as printed (keeps the quick start true)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_api_example_runs(capsys):
    text = README.read_text()
    code = re.search(r"## Ten lines of API\n\n```python\n(.*?)```", text, re.S).group(1)
    namespace = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert "verdict: the split" in capsys.readouterr().out
    response = namespace["response"]
    theta = response.outputs["theta"]
    assert abs(theta[-1] - namespace["QuinticTrajectory"].paper().theta_f) < 1e-3
    # the printed stability number is the linearised loop's: negative for the paper case
    assert max(namespace["loop"].linearized_poles().real) < 0
