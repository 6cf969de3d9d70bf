"""Generic robust-control layer: uncertain systems, LFTs, weights, generalized plants, H-infinity synthesis,
mu, margins, reduction, linear simulation and step metrics. It knows nothing of any one application (no vehicle,
no model of one, no publication's numbering) and can be lifted out as a library.

Every public name below can be imported from this package (``from helirobust.robust import mu_analysis``); the
submodule is loaded on first use, so numba kernels compile only when needed. Six functions share their
module's name and are reached through it, since importing a submodule binds its name on the package:
``freqresp.freqresp``, ``discretize.discretize``, ``margins.margins``, ``musyn.musyn``,
``step_metrics.step_metrics`` and ``pole_table.pole_table``.

Array orientation: frequency- or time-first, as in scipy.signal. A frequency response is ``(nf, ny, nu)``, a
time history ``(nt, m)`` (``(N, nt, m)`` for a batch): the transpose of python-control's ``(ny, nu, nf)`` and
``(m, nt)``.

Uncertain systems and LFTs
--------------------------
``structure``: Block structure of an uncertainty Delta, in the form mu analysis needs.
    Block, BlockStructure, MergedStructure, merge_structures
``lft``: upper and lower LFTs of certain systems and the Redheffer star product.
    DEFAULT_COND_LIMIT, lft_upper, lft_lower, lft_lower_data, star, check_invertible
``uncertain``: uncertain elements and systems kept as upper LFTs ``Fu(M, Delta)``.
    UReal, UComplex, UDynamic, UncertainSystem, AffineFactor, AffineUncertainty, as_uncertain, series, parallel,
    feedback, append, hstack, vstack, interconnect
``affine``: least-squares affine fit of models over a parameter, and model mismatch.
    AffineFit, fit_affine, ModelMismatch, model_mismatch, system_matrix

Frequency response and norms
----------------------------
``freqresp``: Fast frequency response and singular values of state-space systems.
    ss_data, ss_balance, freqresp, evaluate, sigma, singular_values, default_grid, MODAL_COND_MAX
``norms``: H-infinity, L-infinity and H2 norms of state-space systems.
    NormResult, UnstableSystemError, hinf_norm, linf_norm, h2_norm, is_stable, spectral_abscissa,
    bilinear_to_continuous, bilinear_to_discrete

Weights and generalized plants
------------------------------
``weights``: Weighting functions for mixed-sensitivity H-infinity design.
    performance_weight, control_weight, makeweight, as_weight, validate_weight, diagonal_weight, weight_gains
``plant``: The generalized plant of H-infinity synthesis, partitioned by signal name.
    GeneralizedPlant, PlantBlocks, named_ss, reorder, ss_to_dict
``mixsyn``: Mixed-sensitivity generalized plants (S/KS, S/T, S/KS/T) built by signal name.
    MixsynSpec, mixsyn_plant, sks_plant, st_plant, sksst_plant, scheme_name, channel_weight
``signal_based``: Signal-based H-infinity plants: named references, input disturbances and sensor noise.
    SignalBasedSpec, signal_based_plant, four_block_plant

Synthesis
---------
``hinf``: H-infinity synthesis (gamma search, controller, assumption checks).
    AssumptionCheck, HinfChecks, HinfTiming, HinfResult, check_assumptions, feedthrough_gamma_bound,
    hinf_suboptimal, hinfsyn
``loopshaping``: H-infinity loop-shaping (Glover-McFarlane) and the coprime-factor stability margin.
    LoopShapingResult, loopshaping_synthesis, ncf_margin
``loopshaping_plant``: loop-shaping as a generalized plant at the plant's signals, and the verified design.
    LoopShapingSpec, ncf_generalized_plant, loopshaping_design
``musyn``: mu-synthesis by D-K iteration.
    DKIteration, DStep, MusynResult, d_step, fitted_scaling_bound, musyn, pointwise_dscales, relaxed_structure,
    scaled_plant
``dscale``: rational D-scales (stable, minimum-phase fits of scaling magnitudes).
    DScaleFit, fit_dscale, constant_dscale
``lqr``: LQR with integral action (LQI) on chosen outputs, returned as a named output-feedback controller.
    LQIResult, bryson_weights, lqi, tracking_closed_loop
``reduction``: controller (or plant) order reduction.
    ReductionResult, stable_unstable_split, hankel_singular_values, balanced_truncation,
    normalized_coprime_factors, coprime_factor_reduction, reduce

Analysis
--------
``conditions``: the closed-loop maps of a mixed-sensitivity design against their weights.
    ROLES, ConditionCheck, LoopCrossover, ControllerReport, ConditionReport, loop_conditions,
    conditions_from_result, crossing
``mu``: structured singular value: matrix bounds, frequency sweep, destabilizing scale.
    MuResult, UpperMethod, mu_bounds, mu_analysis, upper_bound_certificate, structured_norm, delta_blocks,
    delta_from_blocks, lft_state_matrix, DestabilizingScale, destabilizing_scale
``mu_margins``: margins, robust performance and stability sampling built on mu.
    RealParameterMargin, real_parameter_margin_scan, RobustStabilityMargin, robust_stability_margin,
    RobustPerformanceResult, robust_performance, StabilitySampling, stability_sampling
``margins``: disk and classical stability margins of a feedback loop.
    DiskMargin, ClassicalMargins, LoopMargins, MultiloopDiskMargin, MarginsReport, disk_margin_from_alpha,
    disk_margin_siso, classical_margins, loop_transfer, sensitivity, loop_at_a_time, multiloop_disk_margin,
    margins
``pole_table``: closed-loop poles with damping, and the open-loop poles a controller keeps.
    Pole, PoleTable, pole_damping, pole_table

Simulation
----------
``exit_status``: why a run stopped (shared by the simulators).
    ExitStatus
``named_signals``: arrays of named signals and the read-only arrays of results (shared by the simulators).
    SignalNameError, NamedSignals, select_columns, readonly
``discretize``: exact zero- and first-order-hold discretization of one model.
    Discretization, discretize
``lsim``: linear simulation of one system or a batch on a uniform time grid.
    DEFAULT_DIVERGENCE_BOUND, time_step, LsimResult, simulate, StateSpaceBatch, BatchLsimResult, simulate_batch,
    iter_simulate_batch, batch_memory_bytes

Metrics
-------
``step_metrics``: Step-response metrics per tracked channel and per reference step.
    METRIC_KEYS, ReferenceStep, StepMetrics, StepMetricsBatch, piecewise_steps, step_metrics, step_metrics_batch,
    channel_step_metrics, metrics_table
``recovery``: peak deviation and recovery time after a disturbance step.
    RecoveryMetrics, recovery_metrics
"""

from __future__ import annotations

from helirobust._lazy import lazy_exports

#: Public name -> submodule that defines it.
_EXPORTS = {
    "DKIteration": "musyn",
    "DStep": "musyn",
    "MusynResult": "musyn",
    "d_step": "musyn",
    "fitted_scaling_bound": "musyn",
    "pointwise_dscales": "musyn",
    "relaxed_structure": "musyn",
    "scaled_plant": "musyn",
    "DScaleFit": "dscale",
    "fit_dscale": "dscale",
    "constant_dscale": "dscale",
    "AffineFit": "affine",
    "ModelMismatch": "affine",
    "fit_affine": "affine",
    "model_mismatch": "affine",
    "system_matrix": "affine",
    "ConditionCheck": "conditions",
    "ConditionReport": "conditions",
    "ControllerReport": "conditions",
    "LoopCrossover": "conditions",
    "ROLES": "conditions",
    "conditions_from_result": "conditions",
    "crossing": "conditions",
    "loop_conditions": "conditions",
    "Discretization": "discretize",
    "MODAL_COND_MAX": "freqresp",
    "default_grid": "freqresp",
    "evaluate": "freqresp",
    "sigma": "freqresp",
    "singular_values": "freqresp",
    "ss_balance": "freqresp",
    "ss_data": "freqresp",
    "AssumptionCheck": "hinf",
    "HinfChecks": "hinf",
    "HinfResult": "hinf",
    "HinfTiming": "hinf",
    "check_assumptions": "hinf",
    "feedthrough_gamma_bound": "hinf",
    "hinf_suboptimal": "hinf",
    "hinfsyn": "hinf",
    "DEFAULT_COND_LIMIT": "lft",
    "check_invertible": "lft",
    "lft_lower": "lft",
    "lft_lower_data": "lft",
    "lft_upper": "lft",
    "star": "lft",
    "LQIResult": "lqr",
    "bryson_weights": "lqr",
    "lqi": "lqr",
    "tracking_closed_loop": "lqr",
    "BatchLsimResult": "lsim",
    "DEFAULT_DIVERGENCE_BOUND": "lsim",
    "LsimResult": "lsim",
    "StateSpaceBatch": "lsim",
    "batch_memory_bytes": "lsim",
    "iter_simulate_batch": "lsim",
    "simulate": "lsim",
    "simulate_batch": "lsim",
    "time_step": "lsim",
    "ClassicalMargins": "margins",
    "DiskMargin": "margins",
    "LoopMargins": "margins",
    "MarginsReport": "margins",
    "MultiloopDiskMargin": "margins",
    "classical_margins": "margins",
    "disk_margin_from_alpha": "margins",
    "disk_margin_siso": "margins",
    "loop_at_a_time": "margins",
    "loop_transfer": "margins",
    "multiloop_disk_margin": "margins",
    "sensitivity": "margins",
    "MixsynSpec": "mixsyn",
    "channel_weight": "mixsyn",
    "mixsyn_plant": "mixsyn",
    "scheme_name": "mixsyn",
    "sks_plant": "mixsyn",
    "sksst_plant": "mixsyn",
    "SignalBasedSpec": "signal_based",
    "signal_based_plant": "signal_based",
    "four_block_plant": "signal_based",
    "LoopShapingResult": "loopshaping",
    "loopshaping_synthesis": "loopshaping",
    "ncf_margin": "loopshaping",
    "LoopShapingSpec": "loopshaping_plant",
    "ncf_generalized_plant": "loopshaping_plant",
    "loopshaping_design": "loopshaping_plant",
    "Pole": "pole_table",
    "PoleTable": "pole_table",
    "pole_damping": "pole_table",
    "RecoveryMetrics": "recovery",
    "recovery_metrics": "recovery",
    "st_plant": "mixsyn",
    "DestabilizingScale": "mu",
    "MuResult": "mu",
    "UpperMethod": "mu",
    "delta_blocks": "mu",
    "delta_from_blocks": "mu",
    "destabilizing_scale": "mu",
    "lft_state_matrix": "mu",
    "mu_analysis": "mu",
    "mu_bounds": "mu",
    "structured_norm": "mu",
    "upper_bound_certificate": "mu",
    "NormResult": "norms",
    "UnstableSystemError": "norms",
    "bilinear_to_continuous": "norms",
    "bilinear_to_discrete": "norms",
    "h2_norm": "norms",
    "hinf_norm": "norms",
    "is_stable": "norms",
    "linf_norm": "norms",
    "spectral_abscissa": "norms",
    "GeneralizedPlant": "plant",
    "PlantBlocks": "plant",
    "named_ss": "plant",
    "reorder": "plant",
    "ss_to_dict": "plant",
    "ReductionResult": "reduction",
    "balanced_truncation": "reduction",
    "coprime_factor_reduction": "reduction",
    "hankel_singular_values": "reduction",
    "normalized_coprime_factors": "reduction",
    "reduce": "reduction",
    "stable_unstable_split": "reduction",
    "RealParameterMargin": "mu_margins",
    "RobustPerformanceResult": "mu_margins",
    "RobustStabilityMargin": "mu_margins",
    "StabilitySampling": "mu_margins",
    "real_parameter_margin_scan": "mu_margins",
    "robust_performance": "mu_margins",
    "robust_stability_margin": "mu_margins",
    "stability_sampling": "mu_margins",
    "ExitStatus": "exit_status",
    "NamedSignals": "named_signals",
    "SignalNameError": "named_signals",
    "readonly": "named_signals",
    "select_columns": "named_signals",
    "METRIC_KEYS": "step_metrics",
    "ReferenceStep": "step_metrics",
    "StepMetrics": "step_metrics",
    "StepMetricsBatch": "step_metrics",
    "channel_step_metrics": "step_metrics",
    "metrics_table": "step_metrics",
    "piecewise_steps": "step_metrics",
    "step_metrics_batch": "step_metrics",
    "Block": "structure",
    "BlockStructure": "structure",
    "MergedStructure": "structure",
    "merge_structures": "structure",
    "AffineFactor": "uncertain",
    "AffineUncertainty": "uncertain",
    "UComplex": "uncertain",
    "UDynamic": "uncertain",
    "UReal": "uncertain",
    "UncertainSystem": "uncertain",
    "append": "uncertain",
    "as_uncertain": "uncertain",
    "feedback": "uncertain",
    "hstack": "uncertain",
    "interconnect": "uncertain",
    "parallel": "uncertain",
    "series": "uncertain",
    "vstack": "uncertain",
    "as_weight": "weights",
    "control_weight": "weights",
    "diagonal_weight": "weights",
    "makeweight": "weights",
    "performance_weight": "weights",
    "validate_weight": "weights",
    "weight_gains": "weights",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
