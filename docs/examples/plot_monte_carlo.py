"""
Monte Carlo robustness of the nominal design
============================================

The paper shows one nominal run. Here the gains stay those designed for the
nominal arm while the *plant* varies: hub inertia, tip payload, beam modulus
and density, PZT coefficients, modal damping, sensor noise and a disturbance
torque, each drawn from :func:`smartbeam.studies.default_distributions`. Every
run is reproducible from the study seed, whatever the chunking or executor.
"""

# %%
# Run a small study
# -----------------
# 40 runs of the 60-degree maneuver on the 10-mode plant at 10 kHz, batched
# (all runs advance together, vectorised over the batch). Pass
# ``executor="process"`` and ``jobs=2``, or a Dask ``client.get_executor()``,
# for large studies; ``out=`` writes results chunk by chunk and resumes.
from smartbeam.studies import monte_carlo, plot_histograms, plot_tip_envelope

result = monte_carlo(40, seed=1, chunk_size=20, t_end=4.0, traces=True)
summary = result.summary()
print(f"{summary['n_runs']} runs, {summary['n_diverged']} diverged")
for key in ("max_tracking_error_deg", "tip_rms_after_tf_mm", "peak_voltage_V"):
    stats = summary["metrics"][key]
    print(f"{key:26s} median {stats['p50']:.4g}  p95 {stats['p95']:.4g}  max {stats['max']:.4g}")

# %%
# Tip-response envelope
# ---------------------
# The median tip deflection and the 5-95 % band across the runs. The band
# after t_f is the residual vibration the PZT loop has to remove on plants it
# was not designed for.
fig_envelope = plot_tip_envelope(result)

# %%
# Distributions of the metrics
# ----------------------------
fig_hist = plot_histograms(result)
