"""Pure numpy/scipy learning code: no pydrake import anywhere in this package.

Modules
-------
- ``dmp`` (estimator), ``dmp_core`` (pure step/batch functions), ``orientation_dmp``,
  ``task_frame``, ``primitive_library``, ``retiming`` (toppra), ``policy_search`` (REPS):
  dynamic movement primitives, their retiming and improvement.
- ``starhmm``, ``hmm_inference``, ``ar_dynamics``, ``transition_model``, ``phase_init``,
  ``phase_sampling``, ``sequence_checks``, ``online_filter``, ``phase_metrics``: the
  state-based-transition autoregressive HMM (phase model), its online filter and scores.
- ``npdp``, ``npdp_kernels``, ``npdp_grid``, ``npdp_policy``, ``value_baselines``:
  non-parametric dynamic programming, policy iteration and the value-function baselines.
- ``mca``, ``kernel_mca``, ``multimodal_mca``, ``features``, ``tactile_features``,
  ``visual_features``, ``material_classifier``, ``synthetic_materials``: maximum covariance
  analysis, tactile/visual features and the material classifier.
- ``contact_kernel``: kernels between Gaussian contact distributions.
- ``persistence``, ``validation``: shared ``np.savez`` + JSON storage and input checks.
"""
