"""C99 code of an exported discrete controller, for a microcontroller.

:func:`c_controller` turns the document of :func:`~smartbeam.loop.export.export_controller`
into a header and a source file: every number of the file as a ``static const`` (exact:
a double is written with 17 significant digits), the controller's state as a struct the
caller owns (no allocation, no globals that change), and one step function that runs
the file's :data:`~smartbeam.loop.export.ALGORITHM` -- statement for statement, the
reference trajectory included -- for one sample::

    #include "controller.h"
    sb_state st;
    sb_init(&st);
    /* every sample period: */
    sb_step(&st, theta_m, v_ps_m, &tau, &v_pa);

``real='float'`` writes single precision (numbers rounded to float; for a processor
without a double-precision unit). :func:`write_c_controller` writes the two files and,
with a record of measurements and the Python controller's commands, a test-vector file
and a small test program that checks the step function against it
(``cc -std=c99 controller.c controller_test.c -lm && ./a.out controller_vectors.csv``).
The tests compile it with the system C compiler and check it equal to the Python
controller over a maneuver with noise.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .. import _files, _json

__all__ = [
    "C_REALS",
    "c_controller",
    "write_c_controller",
]

#: The C number types :func:`c_controller` writes: name -> literal suffix.
C_REALS = {"double": "", "float": "f"}

#: Tolerance of the generated test program against the Python controller, relative to
#: each command's peak: double reproduces it to round-off (about 1e-11 measured), float
#: to its 24-bit mantissa (about 6e-3 measured on the paper's loop at 2 kHz: the slow
#: observer's error theta_m - theta_hat cancels to a few float steps of the angle, and
#: the switching term divides it by the boundary layer).
_TEST_TOLERANCE = {"double": 1e-9, "float": 1e-2}


def _literal(x, suffix):
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    text = repr(x)
    if "." not in text and "e" not in text:
        text += ".0"
    return text + suffix


def _array(values, suffix):
    return "{" + ", ".join(_literal(v, suffix) for v in np.ravel(values)) + "}"


def _matrix(name, values, rows, cols, suffix):
    values = np.asarray(values, dtype=float).reshape(rows, cols)
    body = ",\n    ".join(_array(row, suffix) for row in values)
    return f"static const sb_real {name}[{rows}][{cols}] = {{\n    {body}\n}};"


def _identifier(prefix):
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ValueError(f"prefix must be a C identifier, got {prefix!r}")
    return prefix


def c_controller(data, *, real="double", prefix="sb", header_name="controller.h"):
    """The header and the source of the C99 controller of an exported document.

    Parameters
    ----------
    data : dict
        :func:`~smartbeam.loop.export.export_controller` or
        :func:`~smartbeam.loop.export.read_controller` output (version 5 or later: it
        holds the reference).
    real : {'double', 'float'}, optional
        The C number type (default double).
    prefix : str, optional
        Prefix of the C names (default ``sb``: ``sb_state``, ``sb_init``, ``sb_step``).
    header_name : str, optional
        The header's file name, included by the source.

    Returns
    -------
    (str, str)
        The header and the source text.

    Raises
    ------
    ValueError
        For a ``real`` not in :data:`C_REALS`, a prefix that is not a C identifier, or
        a document without a reference block.

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> from smartbeam.loop.export import export_controller
    >>> header, source = c_controller(export_controller(paper_loop(plant_modes=4,
    ...                                                            sample_rate=2000.0)))
    >>> "void sb_step(sb_state *s, sb_real theta_m, sb_real v_ps_m" in header
    True
    >>> "malloc" in source
    False
    """
    if real not in C_REALS:
        raise ValueError(f"real must be one of {sorted(C_REALS)}, got {real!r}")
    p = _identifier(prefix)
    suf = C_REALS[real]
    data = _json.decode(data)
    ref = data.get("reference")
    if not isinstance(ref, dict):
        raise ValueError("data has no 'reference' block (a version-3 or -4 document): export "
                         "it again with this release")
    so, fc, law = data["slow_observer"], data["fast_channel"], data["slow_law"]
    n_f = int(np.size(fc["C"]))
    guard = re.sub(r"\W", "_", header_name).upper()
    prov = data.get("provenance", {})
    origin = ", ".join(f"{k} {v}" for k, v in prov.items() if isinstance(v, (str, int, float)))
    header = f"""/* {header_name}: discrete controller exported by smartbeam (C99).
 * {data.get('kind', 'loop')}, {float(data['sample_rate']):g} Hz, {real}; {origin}.
 * The caller owns the state: no allocation, nothing global that changes.
 * Every sample: read theta_m [rad] (encoder) and v_ps_m [V] (PZT sensor), call
 * {p}_step, output tau [N m] (hub torque) and v_pa [V] (actuator) until the next sample.
 */
#ifndef {guard}
#define {guard}

typedef {real} {p}_real;
#define {p.upper()}_N_FAST {n_f}
#define {p.upper()}_SAMPLE_TIME {_literal(data['sample_time'], suf)}

typedef struct {{
    long k;                        /* sample index (0 before the first sample) */
    {p}_real x_s[2];               /* slow observer: theta_hat, theta_dot_hat */
    {p}_real x_f[{p.upper()}_N_FAST];  /* fast channel */
    {p}_real u_prev[2];            /* last output: tau, v_pa */
    {p}_real pending[2];           /* commands computed, not yet output (delay 1) */
}} {p}_state;

/* the initial values of the file's initial_state (call once before the first sample) */
void {p}_init({p}_state *s);
/* one sample: the file's algorithm, the reference trajectory included */
void {p}_step({p}_state *s, {p}_real theta_m, {p}_real v_ps_m, {p}_real *tau,
              {p}_real *v_pa);

#endif
"""
    if p != "sb":
        header = header.replace("sb_real", f"{p}_real")
    r = f"{p}_real"
    consts = [
        f"static const {r} SAMPLE_TIME = {_literal(data['sample_time'], suf)};",
        f"static const {r} THETA_0 = {_literal(ref['theta_0'], suf)};",
        f"static const {r} THETA_F = {_literal(ref['theta_f'], suf)};",
        f"static const {r} T_F = {_literal(ref['t_f'], suf)};",
        f"static const {r} SLOPE = {_literal(law['slope'], suf)};",
        f"static const {r} SWITCHING_GAIN = {_literal(law['switching_gain'], suf)};",
        f"static const {r} BOUNDARY_LAYER = {_literal(law['boundary_layer'], suf)};",
        f"static const {r} INERTIA = {_literal(law['inertia'], suf)};",
        f"static const {r} TORQUE_LIMIT = {_literal(law['torque_limit'], suf)};",
        f"static const {r} SLOW_C[2] = {_array(so['C'], suf)};",
        f"static const {r} SLOW_BOUNDARY = {_literal(so['boundary'], suf)};",
        f"static const {r} SLOW_CURRENT_GAIN[2] = {_array(so['current_gain'], suf)};",
        _matrix("SLOW_PHI", so["Phi"], 2, 2, suf),
        _matrix("SLOW_GAMMA", so["Gamma"], 2, 3, suf),
        f"static const {r} FAST_C[N_F] = {_array(fc['C'], suf)};",
        f"static const {r} FAST_OUTPUT_ROW[N_F] = {_array(fc['output_row'], suf)};",
        f"static const {r} FAST_RATE_ROW[N_F] = {_array(fc['rate_row'], suf)};",
        f"static const {r} FAST_HELD_OUTPUT[2] = {_array(fc['held_output'], suf)};",
        f"static const {r} FAST_BOUNDARY = {_literal(fc['boundary'], suf)};",
        f"static const {r} FAST_CURRENT_GAIN[4] = {_array(fc['current_gain'], suf)};",
        f"static const {r} TAU_GAIN = {_literal(fc['tau_gain'], suf)};",
        f"static const {r} MEASUREMENT_GAIN = {_literal(fc['measurement_gain'], suf)};",
        f"static const {r} VOLTAGE_LIMIT = {_literal(fc['voltage_limit'], suf)};",
        _matrix("FAST_A", fc["A"], n_f, n_f, suf),
        _matrix("FAST_B", fc["B"], n_f, 4, suf),
        _matrix("FAST_HELD_GAIN", fc["held_gain"], n_f, 2, suf),
        _matrix("FAST_SLOW_COUPLING", fc["slow_coupling"], n_f, 2, suf),
        f"static const int DELAY_SAMPLES = {int(data['timing']['delay_samples'])};",
    ]
    consts = [c.replace("sb_real", r) for c in consts]
    body = f"""/* generated by smartbeam from an exported controller; see {header_name} */
#include <math.h>
#include "{header_name}"

#define N_F {p.upper()}_N_FAST

/* the file's values (JSON key paths in the comments of the step function) */
{chr(10).join(consts)}

static {r} clip({r} x, {r} lo, {r} hi)
{{
    return x < lo ? lo : (x > hi ? hi : x);
}}

void {p}_init({p}_state *s)
{{
    int i;
    s->k = 0;
    s->x_s[0] = 0; s->x_s[1] = 0;
    for (i = 0; i < N_F; ++i) s->x_f[i] = 0;
    s->u_prev[0] = 0; s->u_prev[1] = 0;
    s->pending[0] = 0; s->pending[1] = 0;
}}

void {p}_step({p}_state *s, {r} theta_m, {r} v_ps_m, {r} *tau_out, {r} *v_pa_out)
{{
    {r} t, sr, d, theta_d, theta_d_dot, theta_d_ddot, e_s, sw_s, e_f, sw_f, e, e_dot, sigma;
    {r} tau, v_pa, tau_a, v_a, x_s_next[2], x_f_next[N_F], acc;
    int i, j;
    if (s->k == 0) {{ s->x_s[0] = theta_m; s->x_s[1] = 0; }}  /* x_s = [theta_m, 0] */
    t = ({r})s->k * SAMPLE_TIME;                      /* t = k * sample_time */
    sr = clip(t / T_F, 0, 1);                          /* s = clip(t / reference.t_f, 0, 1) */
    d = THETA_F - THETA_0;
    theta_d = THETA_0 + d * sr * sr * sr * (10 - 15 * sr + 6 * sr * sr);
    theta_d_dot = d / T_F * 30 * sr * sr * (1 - sr) * (1 - sr);
    theta_d_ddot = d / (T_F * T_F) * 60 * sr * (1 - sr) * (1 - 2 * sr);
    e_s = theta_m - (SLOW_C[0] * s->x_s[0] + SLOW_C[1] * s->x_s[1]);
    sw_s = clip(e_s / SLOW_BOUNDARY, -1, 1);           /* slow_observer.boundary */
    acc = 0;
    for (i = 0; i < N_F; ++i) acc += FAST_OUTPUT_ROW[i] * s->x_f[i];
    e_f = v_ps_m - acc - (FAST_HELD_OUTPUT[0] * s->u_prev[0]
                          + FAST_HELD_OUTPUT[1] * s->u_prev[1]);
    sw_f = clip(e_f / FAST_BOUNDARY, -1, 1);           /* fast_channel.boundary */
    e = theta_m - theta_d;
    acc = 0;                                            /* fast_channel.rate_row */
    for (i = 0; i < N_F; ++i) acc += FAST_RATE_ROW[i] * s->x_f[i];
    e_dot = s->x_s[1] + (SLOW_CURRENT_GAIN[0] * e_s + SLOW_CURRENT_GAIN[1] * sw_s)
            + acc - theta_d_dot;
    sigma = SLOPE * e + e_dot;
    tau = INERTIA * (theta_d_ddot - SLOPE * e_dot)
          - SWITCHING_GAIN * clip(sigma / BOUNDARY_LAYER, -1, 1);
    tau = clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT);      /* slow_law.torque_limit */
    acc = 0;
    for (i = 0; i < N_F; ++i) acc += FAST_C[i] * s->x_f[i];
    v_pa = acc + (FAST_CURRENT_GAIN[0] * e_f + FAST_CURRENT_GAIN[1] * sw_f
                  + FAST_CURRENT_GAIN[2] * e_s + FAST_CURRENT_GAIN[3] * sw_s)
           + TAU_GAIN * tau + MEASUREMENT_GAIN * v_ps_m;
    v_pa = clip(v_pa, -VOLTAGE_LIMIT, VOLTAGE_LIMIT);  /* fast_channel.voltage_limit */
    if (DELAY_SAMPLES == 0) {{ tau_a = tau; v_a = v_pa; }}
    else {{ tau_a = s->pending[0]; v_a = s->pending[1]; }}
    s->pending[0] = tau; s->pending[1] = v_pa;
    for (i = 0; i < 2; ++i)
        x_s_next[i] = SLOW_PHI[i][0] * s->x_s[0] + SLOW_PHI[i][1] * s->x_s[1]
                      + SLOW_GAMMA[i][0] * tau_a + SLOW_GAMMA[i][1] * theta_m
                      + SLOW_GAMMA[i][2] * sw_s;
    for (i = 0; i < N_F; ++i) {{
        acc = 0;
        for (j = 0; j < N_F; ++j) acc += FAST_A[i][j] * s->x_f[j];
        x_f_next[i] = acc + FAST_B[i][0] * tau_a + FAST_B[i][1] * v_a
                      + FAST_B[i][2] * v_ps_m + FAST_B[i][3] * sw_f
                      + FAST_HELD_GAIN[i][0] * s->u_prev[0] + FAST_HELD_GAIN[i][1] * s->u_prev[1]
                      + FAST_SLOW_COUPLING[i][0] * e_s + FAST_SLOW_COUPLING[i][1] * sw_s;
    }}
    s->x_s[0] = x_s_next[0]; s->x_s[1] = x_s_next[1];
    for (i = 0; i < N_F; ++i) s->x_f[i] = x_f_next[i];
    s->u_prev[0] = tau_a; s->u_prev[1] = v_a;
    s->k += 1;
    *tau_out = tau_a;
    *v_pa_out = v_a;
}}
"""
    return header, body


def _test_program(header_name, prefix, real):
    p = prefix
    tol = _TEST_TOLERANCE[real]
    return f"""/* test program: runs {p}_step over a test-vector file and compares its commands
 * with the Python controller's (relative to each command's peak; {tol:g} for {real}).
 * usage: ./controller_test controller_vectors.csv   (exit status 0: equal) */
#include <math.h>
#include <stdio.h>
#include "{header_name}"

int main(int argc, char **argv)
{{
    FILE *f;
    char line[512];
    double th, vp, tau_ref, v_ref, err_tau = 0, err_v = 0, peak_tau = 0, peak_v = 0;
    long k, n = 0;
    {p}_state st;
    {p}_real tau, v;
    if (argc < 2 || !(f = fopen(argv[1], "r"))) {{
        fprintf(stderr, "usage: %s VECTORS.csv\\n", argv[0]);
        return 2;
    }}
    {p}_init(&st);
    while (fgets(line, sizeof line, f)) {{
        if (sscanf(line, "%ld,%lf,%lf,%lf,%lf", &k, &th, &vp, &tau_ref, &v_ref) != 5)
            continue;  /* the header */
        {p}_step(&st, ({p}_real)th, ({p}_real)vp, &tau, &v);
        if (fabs(tau - tau_ref) > err_tau) err_tau = fabs(tau - tau_ref);
        if (fabs(v - v_ref) > err_v) err_v = fabs(v - v_ref);
        if (fabs(tau_ref) > peak_tau) peak_tau = fabs(tau_ref);
        if (fabs(v_ref) > peak_v) peak_v = fabs(v_ref);
        ++n;
    }}
    fclose(f);
    err_tau /= peak_tau > 0 ? peak_tau : 1;
    err_v /= peak_v > 0 ? peak_v : 1;
    printf("%ld samples: max |tau - tau_ref| / peak = %.3e, max |v_pa - v_ref| / peak = %.3e\\n",
           n, err_tau, err_v);
    return (n > 0 && err_tau <= {tol!r} && err_v <= {tol!r}) ? 0 : 1;
}}
"""


def write_c_controller(data, path, *, real="double", prefix="sb", vectors=None):
    """Write the C99 controller of an exported document: ``path`` (the source, ``.c``),
    its header beside it (``.h``) and, with ``vectors``, a test-vector file
    (``_vectors.csv``) and a test program (``_test.c``).

    Parameters
    ----------
    data : dict
        An exported controller (see :func:`c_controller`).
    path : str or path-like
        The source file; the other files take its stem.
    real, prefix : str, optional
        As in :func:`c_controller`.
    vectors : mapping, optional
        ``theta_m``, ``v_ps_m`` (the measurements of samples 0, 1, ...) and ``tau``,
        ``v_pa`` (the Python controller's commands at those samples).

    Returns
    -------
    dict
        ``{"source", "header"[, "vectors", "test"]}``: the paths written (atomically).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from smartbeam import paper_loop
    >>> from smartbeam.loop.export import export_controller
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     sorted(write_c_controller(data, pathlib.Path(tmp) / "ctl.c"))
    ['header', 'source']
    """
    path = Path(path)
    if path.suffix != ".c":
        raise ValueError(f"path must name the C source (ending in .c), got {str(path)!r}")
    header_path = path.with_suffix(".h")
    header, source = c_controller(data, real=real, prefix=prefix,
                                  header_name=header_path.name)
    out = {"header": _files.write_text(header_path, header),
           "source": _files.write_text(path, source)}
    if vectors is not None:
        cols = [np.asarray(vectors[key], dtype=float).ravel()
                for key in ("theta_m", "v_ps_m", "tau", "v_pa")]
        if len({c.size for c in cols}) != 1:
            raise ValueError("vectors must hold one value per sample in each of theta_m, "
                             "v_ps_m, tau and v_pa")
        lines = ["k,theta_m,v_ps_m,tau,v_pa"]
        lines += [f"{k},{a!r},{b!r},{c!r},{d!r}" for k, (a, b, c, d)
                  in enumerate(zip(*(c.tolist() for c in cols), strict=True))]
        stem = path.with_suffix("")
        out["vectors"] = _files.write_text(stem.with_name(stem.name + "_vectors.csv"),
                                           "\n".join(lines) + "\n")
        out["test"] = _files.write_text(stem.with_name(stem.name + "_test.c"),
                                        _test_program(header_path.name, prefix, real))
    return {k: Path(v) for k, v in out.items()}
