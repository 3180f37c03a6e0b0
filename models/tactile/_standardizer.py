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
    """Zero mean, unit variance per feature dimension [1]_.

    Dimensions whose learning-set standard deviation is below ``min_std`` (e.g. codebook words never
    used) are only centred (scale 1), so they never produce NaN or huge values.

    Parameters
    ----------
    min_std : float
        Threshold under which a dimension is treated as constant.

    Attributes
    ----------
    mean_ : numpy.ndarray, shape (n_features,)
        Per-dimension mean of the learning set.
    scale_ : numpy.ndarray, shape (n_features,)
        Per-dimension standard deviation, or 1 for a constant dimension.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
       PhD thesis, TU Darmstadt, 2015, section 6.4.2.

    Examples
    --------
    >>> import numpy as np
    >>> from models.tactile import FeatureStandardizer
    >>> X = np.array([[0.0, 1.0, 5.0], [2.0, 3.0, 5.0], [4.0, 5.0, 5.0]])
    >>> std = FeatureStandardizer().fit(X)
    >>> std.mean_, std.scale_
    (array([2., 3., 5.]), array([1.633, 1.633, 1.   ]))
    >>> std.transform(X)  # the constant last column is only centred
    array([[-1.2247, -1.2247,  0.    ],
           [ 0.    ,  0.    ,  0.    ],
           [ 1.2247,  1.2247,  0.    ]])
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
        """:meth:`fit` on ``X``, then its standardised copy, shape (n_samples, n_features)."""
        return self.fit(X).transform(X)
