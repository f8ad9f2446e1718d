"""Automatic design on random plausible lab arms, the two own-arm examples and the paper arm.

Random arms: beam 0.4-1.2 m, aluminium or steel, thickness 1/400-1/150 of the length,
width 20-50 mm; PZT patches (the paper's material, 0.5 mm) 0.05-0.25 of the length in the
inner half; payload 0-0.3 kg, hub 0.02-1 kg m^2 (log-uniform); a 30-120 degree move whose
t_f puts the rigid-body torque of the box's heaviest arm at half the limit or less. Each
gets :func:`smartbeam.auto_design` with the default requirements (what ``smartbeam design
--arm A --theta-f-deg X --t-f T`` runs): a certified design, or a named limit whose
suggested change is confirmed by a search.

Run with ``nice python benchmarks/bench_auto_design.py [N_ARMS] [--json OUT] [--log LOG]
[--arms I,J,...] [--random-only]``. Each random arm's row is appended to ``LOG`` (JSON
lines) as soon as it is done; a rerun with the same ``LOG`` skips the arms already there
(so an interrupted run resumes), and the summary is computed from ``LOG``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
import warnings

import numpy as np

import smartbeam
from smartbeam import (
    ArmParameters,
    Beam,
    DesignRequirements,
    FlexibleArm,
    NoCertifiedDesignError,
    QuinticTrajectory,
    auto_design,
)
from smartbeam.design.requirements import arm_uncertainty
from smartbeam.design.robust_models import rigid_inertia_range
from smartbeam.studies.automatic import _box_points, _linear_certificates, _plants

PAPER = ArmParameters.paper()
MATERIALS = {"aluminium": (70e9, 2700.0), "steel": (200e9, 7850.0)}


def random_arm(rng):
    """(params, move) of one random plausible lab arm."""
    length = rng.uniform(0.4, 1.2)
    material = rng.choice(list(MATERIALS))
    e, rho = MATERIALS[material]
    thickness = length / rng.uniform(150.0, 400.0)
    width = rng.uniform(0.02, 0.05)
    patch_len = rng.uniform(0.05, 0.25) * length
    start = rng.uniform(0.0, 0.5 * length - patch_len)
    patch = dataclasses.replace(PAPER.actuator, start=start, length=patch_len, width=width,
                                thickness=0.5e-3)
    params = ArmParameters(
        beam=Beam(length=length, width=width, thickness=thickness, youngs_modulus=e,
                  density=rho),
        hub_inertia=float(np.exp(rng.uniform(np.log(0.02), np.log(1.0)))),
        tip_mass=rng.uniform(0.0, 0.3), actuator=patch,
        sensor=dataclasses.replace(patch, face="bottom"))
    angle = rng.uniform(30.0, 120.0)
    m_hi = rigid_inertia_range(params, arm_uncertainty(params))[1]
    # peak acceleration 10/sqrt(3) theta / t_f^2; rigid torque M_hi a <= limit / 2
    t_min = math.sqrt(10 / math.sqrt(3) * math.radians(angle) * m_hi
                      / (0.5 * params.torque_limit))
    t_f = max(t_min * rng.uniform(1.0, 1.5), 0.5)
    return material, params, QuinticTrajectory.from_degrees(0.0, angle, t_f)


def issue_arms():
    """The own-arm tutorial's two arms (0.9 m and 1.0 m aluminium)."""
    al = PAPER.actuator
    p09 = dataclasses.replace(al, start=0.05, length=0.15, width=0.03)
    arm09 = ArmParameters(
        beam=Beam(length=0.9, width=0.04, thickness=0.003, youngs_modulus=70e9,
                  density=2700.0),
        hub_inertia=0.05, tip_mass=0.08, tip_inertia=2e-5, actuator=p09,
        sensor=dataclasses.replace(p09, face="bottom"))
    p10 = dataclasses.replace(al, start=0.02, length=0.08, width=0.04, thickness=0.5e-3,
                              youngs_modulus=63e9, density=7500.0, d31=-274e-12,
                              permittivity=3.0e-8)
    arm10 = ArmParameters(
        beam=Beam(length=1.0, width=0.05, thickness=0.004, youngs_modulus=70e9,
                  density=2700.0),
        hub_inertia=0.2, tip_mass=0.2, tip_inertia=1e-4, actuator=p10,
        sensor=dataclasses.replace(p10, face="bottom"), torque_limit=5.0,
        voltage_limit=150.0)
    return {"0.9 m": (arm09, QuinticTrajectory.from_degrees(0, 45, 1.5)),
            "1.0 m": (arm10, QuinticTrajectory.from_degrees(0, 90, 3.0))}


def worst_decay_over_box(design, params, req, plant_modes=10):
    """Worst linearised decay of a design over the requirements' box (vertices, interior,
    nominal), the same points the search certifies on."""
    points = _box_points(req.uncertainty, params, 6)
    _, certs = _linear_certificates(design, params, req, points,
                                    _plants(points, params, plant_modes))
    return min(c.decay_rate for c in certs)


def settling_ratio(design, params, move):
    """Tip settling time (to 5 % of its peak after t_f) without PZT over with PZT, on the
    nominal 10-mode plant."""
    times = {}
    for pzt in (True, False):
        loop = smartbeam.build_loop(design, params, pzt=pzt, certify="off")
        resp = loop.simulate(move, move.t_f + 4.0)
        t, tip = resp.time, np.abs(resp.outputs["tip"])
        after = t >= move.t_f
        peak = np.max(tip[after])
        above = after & (tip > 0.05 * peak)
        times[pzt] = float(t[above][-1] - move.t_f) if np.any(above) else 0.0
    return times[False] / max(times[True], 1e-9), times


def run_one(params, move, **kw):
    req = DesignRequirements(maneuver=move)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = auto_design(params, req, **kw)
        out = {"certified": True, "worst_decay": res.worst_decay, "binding": res.binding,
               "search_cpu_s": res.search_time, "candidates": len(res.table),
               "modes": res.design.metadata.n_modes, "relaxed": {k: list(v) for k, v in
                                                                 res.relaxed.items()},
               "summary": str(res),
               "torque_bound": float(res.design.sliding_mode.peak_torque_bound),
               "slow_observer_decay_rate": float(
                   res.design.requirements.slow_observer_decay_rate)}
    except NoCertifiedDesignError as err:
        out = {"certified": False, "limit": str(err).split(". What works")[0],
               "changes": err.changes,
               "change_certifies": bool(err.changes),
               "search_cpu_s": err.search_time, "candidates": len(err.table),
               "tried": [f"{r['n_modes']} {r['bandwidth']:.3g} {r['decay_rate']:.3g} "
                         f"{r['robust']}: {r['result']}" for r in err.table]}
    out.update(wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
    return out


def _read_log(path):
    rows = {}
    if path and os.path.exists(path):
        with open(path) as fh:
            for line in fh:
                line = line.strip()
                if line:
                    row = json.loads(line)
                    rows[row["arm"]] = row
    return rows


def _append_log(path, row):
    if path:
        with open(path, "a") as fh:
            fh.write(json.dumps(row, default=str) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


def _row_text(row):
    return (f"arm {row['arm']:2d} {row['material']:9s} L={row['length']:.2f} m "
            f"{row['theta_f_deg']:.0f} deg in {row['t_f']:.2f} s: "
            + (f"certified, worst decay {row['worst_decay']:.3g} 1/s ({row['modes']} modes)"
               if row["certified"] else f"limit; changes that work: "
               f"{[c['text'] for c in row['changes']]}")
            + f"  [search {row.get('search_cpu_s', row['cpu_s']):.1f} CPU s, "
              f"total {row['cpu_s']:.1f} CPU s, {row['wall_s']:.1f} s]")


def _summary(report, out_path):
    rows = report["random"]
    certified = sum(r["certified"] for r in rows)
    named = [r for r in rows if not r["certified"]]
    report["summary"] = {
        "arms": len(rows), "certified": certified,
        "share_certified": certified / max(len(rows), 1),
        "limits_with_working_change": sum(r["change_certifies"] for r in named),
        "median_cpu_s": float(np.median([r["cpu_s"] for r in rows])) if rows else None,
        "max_cpu_s": float(np.max([r["cpu_s"] for r in rows])) if rows else None,
    }
    print(json.dumps(report["summary"], indent=1))
    if out_path:
        with open(out_path, "w") as fh:
            json.dump(report, fh, indent=1, default=str)


def main(argv):
    warnings.simplefilter("ignore")
    n_arms = int(argv[0]) if argv and argv[0].isdigit() else 30
    out_path = argv[argv.index("--json") + 1] if "--json" in argv else None
    log_path = argv[argv.index("--log") + 1] if "--log" in argv else None
    only = ({int(i) for i in argv[argv.index("--arms") + 1].split(",")}
            if "--arms" in argv else None)
    report = {"random": [], "issue": {}, "paper": {}}
    rng = np.random.default_rng(2026)
    arms = [random_arm(rng) for _ in range(n_arms)]  # drawn first: a resume sees the same
    done = _read_log(log_path)
    for i, (material, params, move) in enumerate(arms):
        if i in done or (only is not None and i not in only):
            continue
        row = run_one(params, move)
        row.update(arm=i, material=material, length=params.beam.length,
                   theta_f_deg=math.degrees(move.theta_f), t_f=move.t_f)
        done[i] = row
        _append_log(log_path, row)
        print(_row_text(row), flush=True)
    report["random"] = [done[i] for i in sorted(done) if i < n_arms]
    if "--random-only" in argv:
        _summary(report, out_path)
        return 0
    for name, (params, move) in issue_arms().items():
        report["issue"][name] = run_one(params, move)
        print(f"issue arm {name}: {report['issue'][name]}", flush=True)
    # the paper arm: auto_design against today's default (the paper case's requirements)
    move = QuinticTrajectory.paper()
    req = DesignRequirements(maneuver=move).resolve(PAPER)
    auto = auto_design(PAPER, req)
    old = smartbeam.design_all(smartbeam.split(FlexibleArm(PAPER, 3)),
                               DesignRequirements.paper())
    report["paper"] = {
        "auto_worst_decay": auto.worst_decay,
        "default_worst_decay": worst_decay_over_box(old, PAPER, req),
        "auto_settling_ratio": settling_ratio(auto.design, PAPER, move)[0],
        "default_settling_ratio": settling_ratio(old, PAPER, move)[0],
        "search_time_s": auto.search_time,
    }
    print(f"paper arm: {report['paper']}", flush=True)
    _summary(report, out_path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
