"""Feature standardisation for material learning: zero mean and unit variance per dimension.

The thesis normalises the tactile and visual histograms this way because it "reduces the
artifacts caused by having some histogram partitions being more populated than others" [1]_.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 6.4.2.
"""

from __future__ import annotations

import numpy as np

from models.validation import check_array

__all__ = ["FeatureStandardizer"]


class FeatureStandardizer:
    """Zero mean, unit variance per feature dimension.

    Dimensions whose learning-set standard deviation is below ``min_std`` (e.g. codebook words never
    used) are only centred (scale 1), so they never produce NaN or huge values.

    Parameters
    ----------
    min_std : float
        Threshold under which a dimension is treated as constant.

    Attributes
    ----------
    mean_ : numpy.ndarray, shape (n_features,)
    scale_ : numpy.ndarray, shape (n_features,)
    """

    def __init__(self, min_std: float = 1e-12) -> None:
        self.min_std = min_std

    def fit(self, X: np.ndarray) -> FeatureStandardizer:
        """Learn mean and scale from ``X``, shape (n_samples, n_features), n_samples >= 1."""
        x = check_array(X, "X", ndim=2, min_rows=1)
        self.mean_ = x.mean(axis=0)
        std = x.std(axis=0)
        self.scale_ = np.where(std > self.min_std, std, 1.0)
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Standardised copy of ``X``, shape (n_samples, n_features)."""
        if not hasattr(self, "mean_"):
            raise ValueError("FeatureStandardizer is not fitted: call fit first")
        x = check_array(X, "X", shape=(None, self.mean_.shape[0]))
        return (x - self.mean_) / self.scale_

    def fit_transform(self, X: np.ndarray) -> np.ndarray:
        return self.fit(X).transform(X)
