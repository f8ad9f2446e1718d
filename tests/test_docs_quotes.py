"""Docs that cannot go stale.

The tutorial (docs/your_own_arm.rst): the command output it quotes is what the commands
print: each console block's commands are run in order, on the tutorial's steel arm, and
every number of the quoted output must appear in the real output (a quote may shorten
the output with "...", never change a number).

README.md and the getting-started page (docs/getting_started.rst): every command they
show parses with the command line's own parser, every number they quote (in the text and
in the comments of their code) belongs to a phrase of :data:`CLAIMS`, and every claim is
checked against the toolbox -- most by running it (``smartbeam paper``, the pages' Python
examples, the exit statuses), so a number the code no longer gives fails a test.
"""

import contextlib
import inspect
import io
import math
import re
import shlex
from pathlib import Path

import pytest
from test_own_arm import STEEL

from smartbeam.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "your_own_arm.rst"
README = ROOT / "README.md"
GETTING_STARTED = ROOT / "docs" / "getting_started.rst"
CANTILEVER = ROOT / "tests" / "data" / "takacs_cantilever"
NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def console_blocks(text):
    """``[(command argv, quoted output)]`` of the page's ``console`` blocks, in order."""
    blocks = re.findall(r"\.\. code-block:: console\n\n((?:   .*\n|\n)+)", text)
    out = []
    for block in blocks:
        lines = [line[3:] for line in block.rstrip().splitlines()]
        command, quoted, i = None, [], 0
        while i < len(lines):
            line = lines[i]
            if line.startswith("$ "):
                if command:
                    out.append((command, "\n".join(quoted)))
                text = line[2:]
                while text.endswith("\\"):
                    i += 1
                    text = text[:-1] + " " + lines[i].strip()
                command, quoted = shlex.split(text), []
            else:
                quoted.append(line)
            i += 1
        if command:
            out.append((command, "\n".join(quoted)))
    return out


def test_the_page_has_console_blocks():
    blocks = console_blocks(PAGE.read_text())
    commands = [argv[1] for argv, _ in blocks]
    assert commands[0] == "model"
    assert {"analyze", "fit", "design", "paper", "montecarlo", "export"} <= set(commands)


def test_the_errors_the_tutorial_quotes_are_raised():
    """Each ``>>>`` literal block: the statement raises the error the block quotes."""
    import builtins

    import smartbeam

    blocks = re.findall(r"::\n\n   >>> (.*)\n((?:   \S.*\n)+)", PAGE.read_text())
    assert blocks
    for statement, quoted in blocks:
        kind, _, message = " ".join(quoted.split()).partition(": ")
        with pytest.raises(getattr(builtins, kind)) as err:
            eval(statement, vars(smartbeam))
        assert " ".join(str(err.value).split()) == message, statement


@pytest.mark.slow  # every command of the tutorial on the steel arm: a few minutes
def test_every_number_the_tutorial_quotes_is_printed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    STEEL.to_file(tmp_path / "steel.toml")
    for name in ("arm.toml", "free_decay.csv"):  # the measured cantilever's folder
        (tmp_path / name).write_bytes((CANTILEVER / name).read_bytes())
    stale = []
    for argv, quoted in console_blocks(PAGE.read_text()):
        assert argv[0] == "smartbeam"
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
            main(argv[1:])
        printed = set(NUMBER.findall(buffer.getvalue()))
        missing = [n for n in NUMBER.findall(quoted) if n not in printed]
        if missing:
            stale.append(f"{' '.join(argv)}: quoted {missing} not printed")
    assert not stale, "\n".join(stale)



# ------------------------------------------------ README.md and the getting-started page
#: A claim that is a target of the project, not an output of the toolbox.
TARGET = "target"
#: A number the page gives as an input, not a result: a value of an example the reader
#: types or chooses (an option's value, a hypothetical mistake, an amplifier's gain), a
#: statistic's definition ("95 %"), a cross-reference to the page's own steps.
INPUT = "input"

#: Every number README.md and docs/getting_started.rst quote, as the phrase that holds it
#: (a regular expression on the page's text, whitespace collapsed) and the name of the
#: check that holds it true (a function ``check_<name>`` below), or TARGET.
CLAIMS = {
    "README.md": [
        (r"Fig\. 4 of", "readme_figure"),
        (r"the paper's 60-degree, 2-second maneuver", "paper_run"),
        (r"10-mode plant at 10 kHz", "paper_run"),
        (r"Figs\. 2–8", "paper_figures"),
        # the default pytest's time budget: the project's rule for its default selection,
        # measured by the full run, not an output of the toolbox
        (r"under 5 minutes on 2 cores", TARGET),
        (r"\+-20 % modulus", "compare_modulus"),
        (r"payload from 0, hub inertia, stiffness, d31, damping", "default_box"),
        (r"stops with exit status 1 and names the pole, the mode and the fix",
         "exit_unstable"),
        (r"a 0\.6 m steel arm", "steel_arm"),
        (r"Table 1 \+ documented choices", "table_1"),
        (r"the design's loop on a 10-mode plant", "readme_api"),
        (r"certified: slowest linearised pole < 0", "readme_api"),
    ],
    "docs/getting_started.rst": [
        (r"Python 3\.10 or newer", "python_version"),
        (r"on the 3-mode model", "paper_run"),
        (r"a 10-mode plant at 10 kHz", "paper_run"),
        (r"the paper's maneuver \(60° in 2 s\)", "paper_run"),
        (r"Figs\. 2-8 as PNG files", "paper_figures"),
        (r"natural frequencies \(6 modes\)", "model_modes"),
        (r"exits with status 1", "exit_unstable"),
        (r"exit status 2", "exit_user_error"),
        (r"Table 1 of the paper \+ documented choices", "table_1"),
        (r"assumed-mode model, eq\. \(7\)", "equation_7"),
        (r"for a 1 Hz loop", "one_hz"),
        (r"10-mode plant, 10 kHz", "getting_started_api"),
        (r"60 degrees in 2 s", "paper_maneuver"),
        (r"The seven notebooks", "seven_notebooks"),
        (r"in ten lines", "ten_lines"),
    ],
    # the tutorial: a number of its prose is covered by a phrase here or, the same
    # string, by the quoted output of one of its console blocks (which the slow
    # test_every_number_the_tutorial_quotes_is_printed checks against the run)
    "docs/your_own_arm.rst": [
        (r"its 60-degree, 2-second maneuver", "paper_maneuver"),
        (r"the default maneuver \(60 degrees in 2 s\)", "paper_maneuver"),
        (r"0\.6 m long, 30 x 2 mm, on a hub of 0\.02 kg m\^2; \* PZT patches \(0\.5 mm "
         r"thick, 30 mm wide\) \*\*moved out to 0\.1-0\.3 m\*\*", "steel_inputs"),
        (r"\*\*50 g payload\*\* at the tip, a 2 N m motor, a 200 V PZT amplifier",
         "steel_inputs"),
        (r"steel 200e9 Pa and 7850 kg/m\^3", "steel_inputs"),
        (r"0\.005 assumes a lightly damped", "steel_inputs"),
        (r"\(-110 pm/V is", "steel_inputs"),
        (r"a payload of 50 \(grams\?\), a damping ratio of 0\.5", INPUT),
        (r"\bsteps? \d+(?: and \d+)?\b", INPUT),
        (r"95 % interval|95th percentile", INPUT),
        (r"550 x 40 x 3 mm, with four PZT wafers \(three on the top face at 14, 90 and "
         r"322 mm", "cantilever_inputs"),
        (r"the 15 mm limit of its tip laser", "cantilever_inputs"),
        (r"the record's 50 Hz Nyquist frequency", "cantilever_inputs"),
        (r"the payload from 0 to 50 g, hub inertia and modulus \+-10 %, d31 \+-20 %, "
         r"damping x0\.5-2", "default_box_widths"),
        (r"hub inertia and Young's modulus \+-10 %, d31 \+-20 %, modal damping x0\.5-2",
         "default_box_widths"),
        (r"a 1\.0 m aluminium arm with a 0\.2 kg payload and 150 V", "gallery_arms"),
        (r"a 0\.58 m steel arm with a small patch flying 84 degrees in 0\.6 s",
         "gallery_arms"),
        (r"the 2-mode design is unstable while 1 mode is stable", "quoted_mode_table"),
        (r"to 1e-9 of each command's peak in double, 1e-2 in float", "c_tolerances"),
        (r"the quintic of eq\. 16", "equation_16"),
        (r"A 2000-line encoder on the hub gives 1273 counts/rad \(0\.79 mrad steps\)",
         "encoder_example"),
        (r"e\.g\. 20 V/V: 10 V of DAC for 200 V", "amplifier_example"),
        (r"10 MOhm: 0\.09 Hz; 1 MOhm: 0\.9 Hz", "high_pass"),
        (r"fall by a factor 0\.6 per step, and when five steps", "search_constants"),
        (r"designed for 3 or 9 times \(its linear voltage certificate then holds for "
         r"torque jumps up to 1/3 or 1/9 of", "search_constants"),
        (r"faster slow observers \(2, 4 and 8 times the rule's rate", "search_constants"),
    ],
}


def _claim_text(path):
    """The text of a page that quotes: its prose without inline code and directives, and
    the comments of its code blocks (the code itself is input), whitespace collapsed."""
    lines, out = path.read_text().splitlines(), []
    if path.suffix == ".md":
        fence = False
        for line in lines:
            if line.startswith("```"):
                fence = not fence
            elif fence:
                out.append(line[line.index("#"):] if "#" in line else "")
            else:
                out.append(line)
    else:
        block = False
        for line in lines:
            if line.startswith(".. code-block::") or (
                    line.rstrip().endswith("::") and not line.startswith(".. ")):
                # a code block, or a literal block (``::``): the text before it is prose
                if not line.startswith(".. "):
                    out.append(line)
                block = True
            elif block and (not line.strip() or line.startswith("   ")):
                out.append(line[line.index("#"):] if "#" in line else "")
            else:
                block = False
                if not (line.startswith(".. ") or re.match(r"\s+:[\w-]+:", line)):
                    out.append(line)  # (not a directive or a directive's option)
        # section titles: their numbers are the page's own numbering
        out = [line for line, under in zip(out, [*out[1:], ""], strict=True)
               if not re.fullmatch(r"([-=~])\1+", under.strip() or "x")]
    text = "\n".join(out)
    text = re.sub(r"``[^`]*``|:\w+:`[^`]*`", " ", text) if path.suffix == ".rst" else \
        re.sub(r"`[^`]*`", " ", text)
    return re.sub(r"\s+", " ", text)


def _commands(path):
    """Every ``smartbeam ...`` command of a page's shell blocks (continuations joined,
    comments and a leading ``$`` dropped), as argv."""
    text = path.read_text()
    if path.suffix == ".md":
        blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    else:
        blocks = [re.sub(r"^   ", "", b, flags=re.M) for b in
                  re.findall(r"\.\. code-block:: console\n\n((?:   .*\n|\n)+)", text)]
    out = []
    for block in blocks:
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("smartbeam "):
                out.append(shlex.split(line, comments=True))
    return out


@pytest.mark.parametrize("page", [README, GETTING_STARTED], ids=lambda p: p.name)
def test_every_command_the_page_shows_parses(page):
    parser = build_parser()
    commands = _commands(page)
    assert len(commands) >= 8
    for argv in commands:
        if "--help" in argv:
            continue
        try:
            parser.parse_args(argv[1:])
        except SystemExit:
            pytest.fail(f"{page.name}: {' '.join(argv)} does not parse")


@pytest.mark.parametrize("page", [README, GETTING_STARTED, PAGE], ids=lambda p: p.name)
def test_every_number_the_page_quotes_is_a_checked_claim(page):
    """No number on the page outside a phrase of CLAIMS (or, on the tutorial, the
    quoted output of a console block); every phrase is on the page."""
    name = page.relative_to(ROOT).as_posix()
    text = _claim_text(page)
    for pattern, _ in CLAIMS[name]:
        assert re.search(pattern, text), f"{name}: the claim {pattern!r} is not on the page"
        text = re.sub(pattern, " ", text)
    quoted = set()
    if page == PAGE:
        for _, output in console_blocks(page.read_text()):
            quoted |= set(NUMBER.findall(output))
    loose = [m.group() for m in NUMBER.finditer(text) if m.group() not in quoted]
    assert not loose, (f"{name} quotes numbers no claim checks: {loose} (add the phrase and "
                       f"its check to CLAIMS)")


class _Facts:
    """What the checks read, each computed once: the paper command's run, the pages'
    Python examples."""

    def __init__(self, tmp):
        self.tmp = tmp

    @property
    def paper(self):
        if not hasattr(self, "_paper"):
            out = self.tmp / "paper"
            buffer = io.StringIO()
            with contextlib.redirect_stdout(buffer):
                assert main(["paper", "--out", str(out)]) == 0
            self._paper = (buffer.getvalue(), out)
        return self._paper

    def example(self, page):
        if not hasattr(self, "_examples"):
            self._examples = {}
        if page not in self._examples:
            text = page.read_text()
            if page.suffix == ".md":
                code = re.search(r"## Ten lines of API\n\n```python\n(.*?)```", text,
                                 re.S).group(1)
            else:
                block = re.search(r"From Python\n-+\n.*?\.\. code-block:: python\n\n(.*?)\n\S",
                                  text, re.S).group(1)
                code = "\n".join(line[3:] for line in block.splitlines())
            namespace, buffer = {}, io.StringIO()
            with contextlib.redirect_stdout(buffer):
                exec(compile(code, str(page), "exec"), namespace)
            self._examples[page] = (code, namespace, buffer.getvalue())
        return self._examples[page]


def check_paper_run(f):
    printed, _ = f.paper
    first = printed.splitlines()[0]
    assert first.startswith("smartbeam paper: 60 deg in 2 s, design model 3 modes, plant 10 "
                            "modes, 10000 Hz"), first


def check_paper_figures(f):
    _, out = f.paper
    figures = sorted(p.name for p in out.glob("fig*.png"))
    assert [name[:4] for name in figures] == [f"fig{i}" for i in range(2, 9)], figures
    assert "fig2_hub_angle.png" in figures and "fig8_fast_observer_eps_dz1.png" in figures
    assert (out / "metrics.json").exists()


def check_readme_figure(f):
    from smartbeam.report import figures

    script = (ROOT / "docs" / "readme_figure.py").read_text()
    assert "plot_tip_and_sensor(result)" in script
    assert '"fig4_tip_sensor": plot_tip_and_sensor(result)' in inspect.getsource(figures)


def check_compare_modulus(f):
    assert build_parser().parse_args(["compare"]).modulus_factors == [0.8, 1.0, 1.2]


def check_default_box(f):
    from smartbeam import DesignRequirements
    from smartbeam.design import arm_uncertainty

    box = arm_uncertainty(STEEL)
    assert sorted(box.names) == ["d31", "hub_inertia", "modal_damping", "tip_mass",
                                 "youngs_modulus"]
    assert box.as_mapping()["tip_mass"][0] == 0.0
    assert DesignRequirements().resolve(STEEL).uncertainty == box


def check_exit_unstable(f):
    out, err = f.tmp / "unstable.json", io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["design", "--modes", "1", "--plant-modes", "3", "--rate", "1000",
                     "--out", str(out)])
    assert code == 1 and not out.exists()
    line = err.getvalue()
    assert "slowest pole" in line and "near plant mode 2" in line and " use " in line, line


def check_exit_user_error(f):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        assert main(["model", "--modes", "0"]) == 2
    assert len(err.getvalue().strip().splitlines()) == 1


def check_steel_arm(f):
    assert STEEL.beam.length == 0.6 and STEEL.beam.density == 7850.0  # steel
    assert "0.6 m" in PAGE.read_text()


def check_table_1(f):
    from smartbeam import ArmParameters

    assert "Table 1 of the paper" in ArmParameters.paper.__doc__


def check_equation_7(f):
    from smartbeam import FlexibleArm

    assert "eq. (7)" in inspect.getsource(FlexibleArm)


def check_readme_api(f):
    _, ns, printed = f.example(README)
    loop = ns["loop"]
    assert loop.plant.n_modes == 10
    assert str(loop.certificate) in printed
    assert str(loop.certificate).startswith("loop stable: slowest pole -")
    assert max(loop.linearized_poles().real) < 0


def check_getting_started_api(f):
    _, ns, _ = f.example(GETTING_STARTED)
    loop = ns["loop"]
    assert loop.plant.n_modes == 10 and loop.sample_rate == 10_000.0


def check_one_hz(f):
    code, _, _ = f.example(GETTING_STARTED)
    values = {float(v) for v in re.findall(r"bandwidth=([\d.]+)", code)}
    assert values and all(abs(v / (2 * math.pi) - 1.0) < 1e-3 for v in values), values


def check_paper_maneuver(f):
    from smartbeam import QuinticTrajectory

    move = QuinticTrajectory.paper()
    assert math.degrees(move.theta_f - move.theta_0) == pytest.approx(60.0)
    assert move.t_f == 2.0


def check_model_modes(f):
    assert build_parser().parse_args(["model"]).modes == 6


def check_python_version(f):
    # (tomllib is Python 3.11+: read the one line)
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^requires-python = ">=3\.10"$', text, re.M)


def check_seven_notebooks(f):
    assert len(list((ROOT / "notebooks").glob("*.ipynb"))) == 7


def check_ten_lines(f):
    code, _, _ = f.example(GETTING_STARTED)
    assert len([line for line in code.splitlines() if line.strip()]) == 10


def check_steel_inputs(f):
    assert (STEEL.beam.length, STEEL.beam.width, STEEL.beam.thickness) == (0.6, 0.03, 0.002)
    assert (STEEL.beam.youngs_modulus, STEEL.beam.density) == (200e9, 7850.0)
    assert STEEL.hub_inertia == 0.02 and STEEL.tip_mass == 0.05
    assert STEEL.torque_limit == 2.0 and STEEL.voltage_limit == 200.0
    assert STEEL.modal_damping == 0.005
    for patch in (STEEL.actuator, STEEL.sensor):
        assert (patch.thickness, patch.width) == (0.0005, 0.03)
        assert (patch.start, patch.start + patch.length) == pytest.approx((0.1, 0.3))
        assert patch.d31 == -110e-12


def check_cantilever_inputs(f):
    from smartbeam import ArmParameters
    from smartbeam.model import read_measurement

    arm = ArmParameters.from_file(CANTILEVER / "arm.toml")
    beam = arm.beam
    assert (beam.length, beam.width, beam.thickness) == pytest.approx((0.55, 0.04, 0.003))
    patches = [arm.actuator, arm.sensor, *(p for _, p in arm.extra_patches)]
    assert sorted(round(p.start * 1e3) for p in patches if p.face == "top") == [14, 90, 322]
    assert [p.face for p in patches].count("bottom") == 1
    record = read_measurement(CANTILEVER / "free_decay.csv", "free-decay", hub="locked")
    assert record.sample_rate / 2 == pytest.approx(50.0)
    assert abs(record.signal).max() == pytest.approx(15.0, abs=1e-3)


def check_default_box_widths(f):
    from smartbeam.design import arm_uncertainty

    box = arm_uncertainty(STEEL).as_mapping()
    assert box["tip_mass"] == (0.0, STEEL.tip_mass) and STEEL.tip_mass == 0.05
    for name, nominal, width in [("hub_inertia", STEEL.hub_inertia, 0.1),
                                 ("youngs_modulus", STEEL.beam.youngs_modulus, 0.1),
                                 ("d31", STEEL.actuator.d31, 0.2)]:
        assert sorted(box[name]) == pytest.approx(
            sorted([nominal * (1 - width), nominal * (1 + width)])), name
    assert box["modal_damping"] == pytest.approx((0.5 * 0.005, 2 * 0.005))


def check_gallery_arms(f):
    script = (ROOT / "docs" / "examples" / "plot_auto_design.py").read_text()
    for value in ("length=1.0", "tip_mass=0.2", "voltage_limit=150.0", "length=0.58",
                  "84", "0.6)"):
        assert value in script, value


def check_quoted_mode_table(f):
    rows = re.findall(r"^ +(\d) +(stable|unstable) ", PAGE.read_text(), re.M)
    assert ("1", "stable") in rows and ("2", "unstable") in rows, rows


def check_c_tolerances(f):
    text = (ROOT / "tests" / "test_export_c.py").read_text()
    assert '[("double", 1e-9), ("float", 1e-2)]' in text


def check_equation_16(f):
    from smartbeam.design import inputs

    assert "eq. (16)" in inspect.getsource(inputs)


def check_encoder_example(f):
    counts_per_rad = 4 * 2000 / (2 * math.pi)  # quadrature: 4 counts a line
    assert round(counts_per_rad) == 1273 and round(1e3 / counts_per_rad, 2) == 0.79


def check_amplifier_example(f):
    assert 20 * 10 == STEEL.voltage_limit


def check_search_constants(f):
    from smartbeam.studies import automatic

    assert automatic.RELAX_FACTOR == 0.6 and automatic.RELAX_STEPS == 5
    assert automatic.SATURATION_FACTORS == (3.0, 9.0) and automatic.SATURATION_TIME == 0.5
    assert automatic.SLOW_OBSERVER_FACTORS == (2.0, 4.0, 8.0)


def check_high_pass(f):
    c_p = STEEL.sensor.capacitance
    for ohms, hz in [(10e6, 0.09), (1e6, 0.9)]:
        assert round(1 / (2 * math.pi * ohms * c_p), 2 if hz < 0.1 else 1) == hz


@pytest.mark.slow  # smartbeam paper at 10 kHz and the pages' examples: about 30 s
def test_every_claim_of_the_readme_and_getting_started_holds(tmp_path):
    facts = _Facts(tmp_path)
    failed = []
    for page, claims in CLAIMS.items():
        for pattern, check in claims:
            if check in (TARGET, INPUT):
                continue
            try:
                globals()[f"check_{check}"](facts)
            except AssertionError as err:
                failed.append(f"{page}: {pattern!r} ({check}): {err}")
    assert not failed, "\n".join(failed)
