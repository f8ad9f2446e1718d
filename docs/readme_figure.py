"""Regenerate the README's figure from the paper case: ``python docs/readme_figure.py``.

The figure is Fig. 4 of ``smartbeam paper`` (tip deflection and sensor voltage with and
without the PZT loop, the residual after t_f on its own scale, the log envelope). Its
PNG metadata records the run's numbers it shows (:func:`figure_record`);
``tests/test_paper.py`` compares them with a fresh run, so a change to the model, the
design or the loop that moves the figure fails the tests until this script is run again.
"""

from __future__ import annotations

import json
from pathlib import Path

PATH = Path(__file__).resolve().parent / "_static" / "tip_with_without_pzt.png"
#: The PNG text key that holds the record.
KEY = "smartbeam-figure"


def figure_record(result):
    """The numbers the figure shows, to 3 significant digits (of ``run_paper_case()``)."""
    keys = ("tip_peak_mm", "tip_peak_after_tf_mm", "tip_rms_after_tf_mm",
            "tip_decay_rate_per_s", "tip_settling_time_05pct_s")
    runs = result.metrics["runs"]
    return {run: {key: float(f"{runs[run][key]:.3g}") for key in keys}
            for run in ("with_pzt", "without_pzt")}


def main():
    import matplotlib

    matplotlib.use("Agg")
    from smartbeam import run_paper_case
    from smartbeam.report.figures import plot_tip_and_sensor

    result = run_paper_case()
    fig = plot_tip_and_sensor(result)
    fig.savefig(PATH, dpi=110, metadata={KEY: json.dumps(figure_record(result))})
    return PATH


if __name__ == "__main__":
    main()
