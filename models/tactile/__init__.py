"""Material recognition: tactile and visual features, the classifier, materials."""

from models.tactile._bag_of_features import (
    TactileBagOfFeatures,
)
from models.tactile._classifier import (
    METHODS,
    MaterialClassifier,
    fold_accuracy,
)
from models.tactile._embedding_metrics import (
    conditional_entropy,
    kmeans_labels,
    loo_nn_accuracy,
    pairwise_sq_dists,
    pca_weights,
)
from models.tactile._experiment_protocol import (
    compute_features,
    evaluate_split,
    load_materials_dataset,
    make_split,
    paired_drop,
    run_experiment,
    split_rng,
    with_robot_level,
)
from models.tactile._spectra import (
    log_power_spectra,
    magnitude_spectrum,
    spectral_correlation,
    spectral_peak,
)
from models.tactile._spectrum_baseline import (
    LogSpectrumNearestNeighbor,
    leave_one_fold_out_spectrum_accuracy,
)
from models.tactile._standardizer import (
    FeatureStandardizer,
)
from models.tactile._synthetic_materials import (
    DATASET_LAYOUT,
    make_materials_dataset,
)
from models.tactile._touch_features import (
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
    "LogSpectrumNearestNeighbor",
    "METHODS",
    "MaterialClassifier",
    "StripLBPFeatures",
    "TactileBagOfFeatures",
    "UNIFORM_PATTERNS",
    "compute_features",
    "conditional_entropy",
    "evaluate_split",
    "fit_codebook",
    "fold_accuracy",
    "kmeans_labels",
    "lbp_codes",
    "leave_one_fold_out_spectrum_accuracy",
    "load_materials_dataset",
    "log_power_spectra",
    "loo_nn_accuracy",
    "magnitude_spectrum",
    "make_materials_dataset",
    "make_split",
    "paired_drop",
    "pairwise_sq_dists",
    "pca_weights",
    "power_cepstrum",
    "run_experiment",
    "segment_signal",
    "spectral_correlation",
    "spectral_peak",
    "split_rng",
    "strip_histograms",
    "uniform_lbp_bins",
    "with_robot_level",
    "word_histograms",
]
