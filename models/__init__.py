"""Pure numpy/scipy learning code: no pydrake import anywhere in this package.

Subpackages, one per method (each re-exports its public names):

- ``dmp``: dynamic movement primitives, orientation DMPs, task frames, primitive libraries,
  toppra retiming and REPS policy search;
- ``phase``: the multi-phase model (STARHMM), its inference, initialisation, sampling, online
  filter, scores, state features and demonstration data;
- ``npdp``: non-parametric dynamic programming, policy iteration and value baselines;
- ``sequencing``: primitive libraries cut from demonstrations, planning tasks on the phase model,
  the learned task bundle;
- ``mca``: maximum covariance analysis (MCA, uMCA, WMCA; kernel and multi-modal);
- ``tactile``: tactile and visual features, the material classifier, synthetic materials.

Flat modules: ``contact_kernel`` (kernels between Gaussian contact distributions),
``persistence`` (``np.savez`` + JSON storage) and ``validation`` (input checks).
"""
