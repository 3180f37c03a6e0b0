"""Pure numpy/scipy learning code: no pydrake import anywhere in this package.

Modules
-------
- ``dmp``, ``retiming``, ``policy_search``: dynamic movement primitives and their improvement.
- ``starhmm``: the state-based-transition autoregressive HMM (phase model).
- ``npdp``, ``value_baselines``: non-parametric dynamic programming and its baselines.
- ``mca``, ``features``: maximum covariance analysis and tactile/visual features.
- ``contact_kernel``: kernels between Gaussian contact distributions.
- ``persistence``, ``validation``: shared ``np.savez`` + JSON storage and input checks.
"""
