"""Material recognition: tactile and visual features, the classifier, materials."""

from models.tactile._classifier import (
    METHODS,
    MaterialClassifier,
    conditional_entropy,
    fold_accuracy,
    kmeans_labels,
    loo_nn_accuracy,
    pairwise_sq_dists,
    pca_weights,
)
from models.tactile._standardizer import (
    FeatureStandardizer,
)
from models.tactile._synthetic_materials import (
    DATASET_LAYOUT,
    make_materials_dataset,
)
from models.tactile._touch_features import (
    TactileBagOfFeatures,
    fit_codebook,
    power_cepstrum,
    segment_signal,
    word_histograms,
)
from models.tactile._visual_features import (
    UNIFORM_PATTERNS,
    StripLBPFeatures,
    lbp_codes,
    strip_histograms,
    uniform_lbp_bins,
)

__all__ = [
    "DATASET_LAYOUT",
    "FeatureStandardizer",
    "METHODS",
    "MaterialClassifier",
    "StripLBPFeatures",
    "TactileBagOfFeatures",
    "UNIFORM_PATTERNS",
    "conditional_entropy",
    "fit_codebook",
    "fold_accuracy",
    "kmeans_labels",
    "lbp_codes",
    "loo_nn_accuracy",
    "make_materials_dataset",
    "pairwise_sq_dists",
    "pca_weights",
    "power_cepstrum",
    "segment_signal",
    "strip_histograms",
    "uniform_lbp_bins",
    "word_histograms",
]
