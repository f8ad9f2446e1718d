"""Automatic design's LMI problem builds and CPU time, for a paired comparison of two checkouts.

Runs :func:`smartbeam.auto_design` on the paper arm once and prints one JSON line: the
case, the CPU seconds of the search, the cvxpy problems built (common-matrix and
extended LMIs, feedback and observer), and the CPU seconds spent in the observer designs.
Run it alternately with ``PYTHONPATH`` on each checkout::

    for i in 1 2 3; do for tree in /old /new; do
        PYTHONPATH=$tree nice python benchmarks/bench_observer_reuse.py fast; done; done

Cases: ``fast`` (``DesignRequirements(sample_rate=2000.0)``, ``plant_modes=5``,
``max_modes=2``) and ``default`` (``DesignRequirements()``, the default search).
"""

from __future__ import annotations

import collections
import json
import sys
import time
import warnings

from smartbeam import ArmParameters, DesignRequirements, auto_design
from smartbeam.design import extended_lmi, lmi, observer_gains

CASES = {
    "fast": (dict(sample_rate=2000.0), dict(plant_modes=5, max_modes=2)),
    "default": ({}, {}),
}


def _count(cls, counts, name):
    """Count the instances of ``cls`` (one per cvxpy problem built)."""
    init = cls.__init__

    def counted(self, scaled, **kw):
        counts[name] += 1
        init(self, scaled, **kw)

    cls.__init__ = counted


def main(case):
    req_kw, search_kw = CASES[case]
    counts, cpu = collections.Counter(), collections.Counter()
    _count(lmi.LMIProblem, counts, "common")
    _count(extended_lmi._ExtendedProblem, counts, "extended")
    design = observer_gains.design_observer_gains

    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return design(*args, **kwargs)
        finally:
            cpu["observers"] += time.process_time() - t0
            counts["observer_designs"] += 1

    observer_gains.design_observer_gains = timed
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = auto_design(ArmParameters.paper(), DesignRequirements(**req_kw), **search_kw)
    total = time.process_time() - t0
    d = result.design
    print(json.dumps({"case": case, "cpu": round(total, 3),
                      "observer_cpu": round(cpu["observers"], 3), **counts,
                      "worst_decay": result.worst_decay, "binding": result.binding,
                      "fast_observer_gain": d.fast_observer.gain.ravel().tolist(),
                      "slow_observer_gain": d.slow_observer.gain.ravel().tolist(),
                      "fast_feedback_gain_norm": float(abs(d.fast_feedback.gain).max())}))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fast")
