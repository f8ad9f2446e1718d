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


GETTING_STARTED = Path(__file__).resolve().parents[1] / "docs" / "getting_started.rst"


def test_getting_started_python_example_runs(capsys):
    """The ten lines of docs/getting_started.rst run as printed, without the
    FutureWarning of a deprecated keyword name, and track the reference."""
    import warnings

    text = GETTING_STARTED.read_text()
    block = re.search(r"From Python\n-+\n.*?\.\. code-block:: python\n\n(.*?)\n\S", text,
                      re.S).group(1)
    code = "\n".join(line[3:] for line in block.splitlines())
    namespace = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)  # smartbeam._compat's renamed keywords
        exec(compile(code, str(GETTING_STARTED), "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    assert out[0] in {"holds", "marginal", "fails"}
    assert out[1].startswith("peak tip after t_f: ") and out[1].endswith(" mm")
    result = namespace["result"]
    theta = result.outputs["theta"]
    assert abs(theta[-1] - namespace["smartbeam"].QuinticTrajectory.paper().theta_f) < 1e-3
