"""The three tactile experiments of Kroemer's thesis, section 6.4.3, plus WMCA/uMCA learning speed.

Experiments (each repeated ``--repetitions`` times with a new seed, for q = 1 .. ``--q-max``):

1. Performance: a random half of each material's strokes and images is the learning set, weakly
   paired by material (g = n_materials); the other half of the strokes is the testing set.
   Leave-one-out 1-NN classification accuracy and k-means clustering (c = n_materials) scored by
   the conditional entropy H(material | cluster) in bits (Algorithm 6).
2. Generalisation: learn on all data of 10 random materials (g = 10); test on the strokes of the
   other materials (leave-one-out 1-NN).
3. Robustness: as 1, but the samples (strokes and visual strips) are allocated to g = n_materials
   groups at random, so every group mixes materials. The seed: "the testing set is the same as in
   the first experiment": repetition r of experiment 3 uses the learning halves and the testing
   strokes of repetition r of experiment 1 (same seed), and only the groups differ, so the
   experiment-3 minus experiment-1 accuracy is a paired difference (reported with its s.e.m.).
   All learning samples are re-allocated (the seed mixes every group, no fraction is kept), in
   balanced groups (3-4 strokes and ~98 strips each) so that all g groups exist in both modalities.

Methods: naive (standardised histograms, no projection), PCA, uMCA (q is capped at g), WMCA (ten
annealing steps) and scikit-learn's CCA (on random strong pairings drawn inside each group) as an
extra baseline. Features are computed once per data set (seed 6.4.2): the codebook is learned
without labels from the segments of all strokes, and every feature dimension is standardised over
all samples, as the seed describes.

Data set (``--dataset PATH``): an npz with the arrays of
``models.tactile.DATASET_LAYOUT``:
``tactile_signals`` (n_strokes, n_samples) float, ``tactile_fs`` () float, ``stroke_material``,
``stroke_surface``, ``stroke_region`` (n_strokes,) int, ``images`` (n_images, H, W) uint8,
``image_surface``, ``image_material`` (n_images,) int; optional ``synthetic`` () bool. Without
``--dataset`` the seeded synthetic generator ``models.tactile.make_materials_dataset``
is used and every output says so.

Usage: ``python benchmarks/tactile_experiments.py [--quick] [--dataset PATH | --simulated]
[--repetitions N]`` (``--simulated``: the full Drake data set, built and cached on first use);
writes ``benchmarks/results/tactile_experiments{_synthetic}{_quick}.{md,json,png}``
(``_synthetic`` without ``--dataset``).
"""

from __future__ import annotations

import os

# One BLAS thread: the small SVDs gain nothing from threads and an oversubscribed shared machine
# makes multi-threaded timings meaningless. Set before numpy is imported; override from outside.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from models.mca import MeanMCA, WeaklyPairedMCA  # noqa: E402
from models.tactile import (  # noqa: E402  # noqa: E402
    FeatureStandardizer,
    StripLBPFeatures,
    TactileBagOfFeatures,
    conditional_entropy,
    kmeans_labels,
    loo_nn_accuracy,
    make_materials_dataset,  # noqa: E402
    pca_weights,
    segment_signal,  # noqa: E402
)

RESULTS = Path(__file__).resolve().parent / "results"
METHODS = ("naive", "pca", "umca", "wmca", "cca")
SEED_NUMBERS = {  # thesis section 6.4.4, experiment 1 (best over q)
    "accuracy": {"umca": 95.15, "wmca": None, "pca": 90.85, "naive": 72.14},
    "entropy": {"umca": 0.262, "wmca": 0.335, "pca": 0.520, "naive": 0.900},
    "exp2_accuracy": {"umca": 96.5, "wmca": 96.5, "pca": 96.5, "naive": 92.0},
    "learning_ms": {"wmca": 1617.0, "umca": 22.0, "pca": 19.0, "naive": 0.0},
}


# --------------------------------------------------------------------------- data and features
def load_dataset(path: str | None, seed: int = 0, small: bool = False,
                 **synthetic: float) -> dict[str, np.ndarray]:
    """Read a data-set npz, or generate the synthetic one (``small``: 6 materials, for tests).

    ``synthetic`` keyword arguments go to ``make_materials_dataset`` (e.g. ``hum_level``).
    """
    if path is None:
        if small:
            return make_materials_dataset(n_materials=6, n_surfaces=8, n_similar=1,
                                          duration=1.0, image_shape=(96, 96), random_state=seed,
                                          **synthetic)
        return make_materials_dataset(random_state=seed, **synthetic)
    with np.load(path, allow_pickle=False) as f:
        ds = {k: f[k] for k in f.files}
    missing = [k for k in ("tactile_signals", "tactile_fs", "stroke_material", "images",
                           "image_material") if k not in ds]
    if missing:
        raise ValueError(f"{path} lacks the arrays {missing} (see DATASET_LAYOUT)")
    ds.setdefault("synthetic", np.array(False))
    return ds


def compute_features(ds: dict, n_words: int = 1000, n_strips: int = 32, seed: int = 0,
                     log_compress: bool = False, overlap: float = 0.0125,
                     n_coefficients: int | None = None) -> dict[str, np.ndarray]:
    """Standardised tactile histograms X (n_strokes, n_words), strip features Y (n_strips, 58)."""
    t0 = time.perf_counter()
    bag = TactileBagOfFeatures(float(ds["tactile_fs"]), n_words=n_words, overlap=overlap,
                               n_coefficients=n_coefficients, log_compress=log_compress,
                               random_state=seed)
    H = bag.fit_transform(list(ds["tactile_signals"]))
    t1 = time.perf_counter()
    V, strip_image = StripLBPFeatures(n_strips).transform(ds["images"],
                                                          np.arange(len(ds["images"])))
    t2 = time.perf_counter()
    return {"X": FeatureStandardizer().fit_transform(H),
            "Y": FeatureStandardizer().fit_transform(V),
            "stroke_material": np.asarray(ds["stroke_material"]),
            "strip_image": strip_image,
            "strip_material": np.asarray(ds["image_material"])[strip_image],
            "tactile_seconds": t1 - t0, "visual_seconds": t2 - t1}


# --------------------------------------------------------------------------- splits
def _half(rng: np.random.Generator, labels: np.ndarray) -> np.ndarray:
    """Boolean mask: a random half (rounded at random) of the items of every label."""
    mask = np.zeros(len(labels), dtype=bool)
    for lab in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == lab))
        n = len(idx) // 2 + (int(rng.integers(0, 2)) if len(idx) % 2 else 0)
        mask[idx[:max(n, 1)]] = True
    return mask


def make_split(exp: int, F: dict, rng: np.random.Generator, n_learned: int = 10) -> dict:
    """Learning/testing indices and weak-pairing groups for experiment 1, 2 or 3.

    Experiments 1 and 3 draw the learning halves with the same first draws of ``rng``, so a
    generator seeded alike gives both the same learning and testing samples; experiment 3 then
    re-allocates every learning stroke and strip to a random balanced group.
    """
    sm, im = F["stroke_material"], F["strip_material"]
    image_material = np.array([im[F["strip_image"] == i][0] for i in np.unique(F["strip_image"])])
    mats = np.unique(sm)
    if exp in (1, 3):
        learn_s = _half(rng, sm)
        learn_i = _half(rng, image_material)
        test_s = ~learn_s
        gx, gi = sm[learn_s], image_material[learn_i]
        if exp == 3:  # samples (strokes, strips) allocated at random to g groups, none empty
            g = len(mats)
            gx = rng.permutation(np.arange(learn_s.sum()) % g)
    elif exp == 2:
        learned = rng.choice(mats, size=min(n_learned, len(mats) - 2), replace=False)
        learn_s = np.isin(sm, learned)
        learn_i = np.isin(image_material, learned)
        test_s = ~learn_s
        gx, gi = sm[learn_s], image_material[learn_i]
    else:
        raise ValueError(f"exp must be 1, 2 or 3, got {exp}")
    strip_sel = learn_i[F["strip_image"]]
    if exp == 3:
        gy = rng.permutation(np.arange(strip_sel.sum()) % len(mats))
    else:
        gy = np.repeat(gi, np.bincount(F["strip_image"])[learn_i])  # strips follow their image
    return {"x_idx": np.flatnonzero(learn_s), "y_idx": np.flatnonzero(strip_sel), "gx": gx,
            "gy": gy, "test_idx": np.flatnonzero(test_s)}


def split_rng(exp: int, seed: int, repetition: int) -> np.random.Generator:
    """Generator of one repetition's split: experiment 3 shares experiment 1's (paired halves)."""
    return np.random.default_rng([seed, 1 if exp == 3 else exp, repetition])


# --------------------------------------------------------------------------- methods
def _cca_weights(X: np.ndarray, Y: np.ndarray, gx: np.ndarray, gy: np.ndarray, q: int,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn CCA on strong pairings drawn at random inside each group (nested in q)."""
    from sklearn.cross_decomposition import CCA

    partner = np.array([rng.choice(np.flatnonzero(gy == g)) for g in gx])
    cca = CCA(n_components=q, scale=False, max_iter=200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cca.fit(X, Y[partner])
    return cca._x_mean, cca.x_rotations_


def evaluate_split(F: dict, split: dict, qs: list[int], rng: np.random.Generator,
                   methods: tuple[str, ...], clustering: bool, n_clusters: int,
                   anneal_to_zero: bool = False) -> dict:
    """Accuracy (and entropy) per method and q for one split; learning times in seconds.

    WMCA is fitted anew for every q (Algorithm 5 takes q as input: the pairing is inferred with
    the q-dimensional projections); ``anneal_to_zero`` is passed to ``WeaklyPairedMCA``.
    """
    X, Y = F["X"], F["Y"]
    Xl, Yl = X[split["x_idx"]], Y[split["y_idx"]]
    gx, gy = split["gx"], split["gy"]
    Xt, lt = X[split["test_idx"]], F["stroke_material"][split["test_idx"]]
    g = len(np.unique(gx))
    out = {m: {"accuracy": [], "entropy": [], "seconds": []} for m in methods}
    if "wmca" in methods:  # fraction of WMCA's inferred pairs joining the same material
        out["wmca"]["pairing"] = []
        xm = F["stroke_material"][split["x_idx"]]
        ym = F["strip_material"][split["y_idx"]]
        # chance: a stroke paired to a random strip of its group
        out["wmca"]["pairing_chance"] = float(np.mean(
            [np.mean(ym[gy == gx[k]] == xm[k]) for k in range(len(xm))]))

    def score(m: str, Z: np.ndarray) -> None:
        out[m]["accuracy"].append(loo_nn_accuracy(Z, lt))
        if clustering:
            c = kmeans_labels(Z, n_clusters, n_init=3, random_state=rng)
            out[m]["entropy"].append(conditional_entropy(lt, c))

    q_max = max(qs)
    nested = {}
    if "naive" in methods:  # q-independent: scored once
        score("naive", Xt)
        out["naive"]["seconds"].append(0.0)
    if "pca" in methods:
        t = time.perf_counter()
        nested["pca"] = pca_weights(Xl, min(q_max, min(Xl.shape)))
        out["pca"]["seconds"].append(time.perf_counter() - t)
    if "umca" in methods:
        t = time.perf_counter()
        u = MeanMCA(min(q_max, g)).fit(Xl, Yl, gx, gy)
        out["umca"]["seconds"].append(time.perf_counter() - t)
        nested["umca"] = (u.x_mean_, u.x_weights_)
    if "cca" in methods:
        t = time.perf_counter()
        nested["cca"] = _cca_weights(Xl, Yl, gx, gy, min(q_max, Yl.shape[1], len(Xl) - 1), rng)
        out["cca"]["seconds"].append(time.perf_counter() - t)
    for q in qs:
        for m in ("pca", "umca", "cca"):
            if m in nested:
                mean, w = nested[m]
                score(m, (Xt - mean) @ w[:, :min(q, w.shape[1])])
        if "wmca" in methods:
            t = time.perf_counter()
            w = WeaklyPairedMCA(min(q, len(Xl), Yl.shape[1]),
                                anneal_to_zero=anneal_to_zero).fit(Xl, Yl, gx, gy)
            out["wmca"]["seconds"].append(time.perf_counter() - t)
            out["wmca"]["pairing"].append(float(np.mean(xm[w.x_pairs_] == ym[w.y_pairs_])))
            score("wmca", w.transform(Xt))
    return out


def run_experiment(exp: int, F: dict, qs: list[int], repetitions: int, seed: int,
                   methods: tuple[str, ...] = METHODS, progress: bool = True,
                   anneal_to_zero: bool = False) -> dict:
    """Mean and standard error over repetitions of accuracy (and entropy for exp 1) per q."""
    n_mat = len(np.unique(F["stroke_material"]))
    runs = []
    for r in tqdm(range(repetitions), desc=f"experiment {exp}", disable=not progress):
        rng = split_rng(exp, seed, r)
        split = make_split(exp, F, rng)
        n_clusters = len(np.unique(F["stroke_material"][split["test_idx"]]))
        runs.append(evaluate_split(F, split, qs, rng, methods, clustering=(exp == 1),
                                   n_clusters=n_clusters, anneal_to_zero=anneal_to_zero))
    res = {"qs": qs, "n_materials": n_mat, "repetitions": repetitions, "methods": {}}
    for m in methods:
        entry = {}
        for key in ("accuracy", "entropy", "pairing"):
            if key not in runs[0][m]:
                continue
            vals = np.array([run[m][key] for run in runs], dtype=float)
            if vals.size == 0 or vals.shape[1] == 0:
                continue
            if m == "naive":
                vals = np.repeat(vals, len(qs), axis=1)
            entry[key] = {"mean": vals.mean(0).tolist(),
                          "sem": (vals.std(0, ddof=1) / np.sqrt(len(vals))).tolist()
                          if len(vals) > 1 else [0.0] * len(qs)}
            if key == "accuracy":  # per repetition, for paired differences (not written out)
                entry["_accuracy_runs"] = vals
        if "pairing_chance" in runs[0][m]:
            entry["pairing_chance"] = float(np.mean([run[m]["pairing_chance"] for run in runs]))
        secs = np.concatenate([run[m]["seconds"] for run in runs])
        entry["learning_ms_median"] = float(np.median(secs) * 1e3)
        res["methods"][m] = entry
    return res


def paired_drop(results: dict) -> dict:
    """Experiment 3 minus experiment 1 accuracy per method, paired over repetitions.

    Repetition r of both experiments has the same learning and testing samples (``split_rng``), so
    the difference per repetition is taken at each experiment's best q (the one the tables report)
    and at experiment 1's best q; means and standard errors in accuracy (fractions).
    """
    e1, e3 = results["experiment_1"], results["experiment_3"]
    qs = e1["qs"]
    out = {}
    for m in e1["methods"]:
        a1, a3 = e1["methods"][m]["_accuracy_runs"], e3["methods"][m]["_accuracy_runs"]
        i1 = int(np.argmax(a1.mean(0)))
        i3 = int(np.argmax(a3.mean(0)))
        n = min(len(a1), len(a3))
        entry = {"q_exp1": int(qs[i1]), "q_exp3": int(qs[i3]), "repetitions": n}
        for key, d in (("best_q", a3[:n, i3] - a1[:n, i1]), ("at_exp1_q", a3[:n, i1] - a1[:n, i1])):
            entry[key] = {"mean": float(d.mean()),
                          "sem": float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0}
        out[m] = entry
    return out


# --------------------------------------------------------------------------- speed
def time_learning(F: dict, repeats: int, seed: int, anneal_to_zero: bool = False) -> dict:
    """Median learning time of WMCA (q = 16 and q = max) and uMCA on an experiment-1 split."""
    rng = np.random.default_rng([seed, 99])
    split = make_split(1, F, rng)
    x_idx, gx = split["x_idx"], split["gx"]
    target = len(F["X"]) // 2  # exactly half the strokes (the seed: 65 of 130)
    while len(x_idx) > target:  # drop one stroke from the largest group
        big = np.flatnonzero(gx == np.bincount(gx).argmax())[0]
        x_idx, gx = np.delete(x_idx, big), np.delete(gx, big)
    Xl, Yl = F["X"][x_idx], F["Y"][split["y_idx"]]
    gy = split["gy"]
    g = len(np.unique(gx))
    out = {"x_shape": list(Xl.shape), "y_shape": list(Yl.shape), "groups": g}
    q_hi = min(55, len(Xl), Xl.shape[1], Yl.shape[1])
    q_lo = min(16, q_hi)
    fits = [(f"wmca_q{q_lo}", lambda: WeaklyPairedMCA(q_lo, anneal_to_zero=anneal_to_zero)),
            (f"wmca_q{q_hi}", lambda: WeaklyPairedMCA(q_hi, anneal_to_zero=anneal_to_zero)),
            (f"umca_q{min(16, g)}", lambda: MeanMCA(min(16, g)))]
    for name, make in dict(fits).items():
        ts = []
        for _ in range(repeats):
            est = make()
            t = time.perf_counter()
            est.fit(Xl, Yl, gx, gy)
            ts.append(time.perf_counter() - t)
        out[name + "_ms_median"] = float(np.median(ts) * 1e3)
        out[name + "_ms_all"] = [float(x * 1e3) for x in ts]
    return out


# --------------------------------------------------------------------------- report
def _best(entry: dict, key: str, qs: list[int], maximise: bool) -> tuple[float, int, float]:
    mean = np.array(entry[key]["mean"])
    sem = np.array(entry[key]["sem"])
    i = int(np.argmax(mean) if maximise else np.argmin(mean))
    return float(mean[i]), int(qs[i]), float(sem[i])


def _plateau(entry: dict, qs: list[int], points: float = 1.0) -> int:
    """Number of q values whose mean accuracy is within ``points`` % of the best."""
    acc = 100 * np.array(entry["accuracy"]["mean"])
    return int(np.sum(acc >= acc.max() - points))


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(20, 4.2))
    panels = [(1, "accuracy", "6.6A: exp. 1 classification error"),
              (1, "entropy", "6.6B: exp. 1 clustering H(material|cluster) [bits]"),
              (2, "accuracy", "6.7: exp. 2 error on unseen materials"),
              (3, "accuracy", "6.8: exp. 3 error with mixed groups")]
    for ax, (exp, key, title) in zip(axes, panels, strict=True):
        r = results[f"experiment_{exp}"]
        qs = np.array(r["qs"])
        for m, entry in r["methods"].items():
            if key not in entry:
                continue
            mean, sem = np.array(entry[key]["mean"]), np.array(entry[key]["sem"])
            y = 1 - mean if key == "accuracy" else mean
            ax.errorbar(qs, y, yerr=2 * sem, label=m, capsize=2, lw=1.2)
        if key == "accuracy":
            ax.set_yscale("log")
        ax.set_xlabel("output dimensions q")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(results["dataset_label"], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def findings(results: dict) -> list[str]:
    """The seed's findings (6.4.4), each checked on these results: 'reproduced' or 'NOT'."""
    e1, e2, e3 = (results[f"experiment_{k}"]["methods"] for k in (1, 2, 3))
    qs = results["experiment_1"]["qs"]
    acc1 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e1.items()}
    ent1 = {m: _best(e, "entropy", qs, False)[0] for m, e in e1.items()}
    acc2 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e2.items()}
    acc3 = {m: _best(e, "accuracy", qs, True)[0] for m, e in e3.items()}
    plateau = {m: _plateau(e, qs) for m, e in e1.items()}
    tail = {m: 100 * (acc1[m] - e["accuracy"]["mean"][-1]) for m, e in e1.items()}
    paired = results.get("paired_exp3_minus_exp1", {}).get("wmca")
    paired_txt = (f"; paired over {paired['repetitions']} repetitions: "
                  f"{100 * paired['best_q']['mean']:+.2f} +- {200 * paired['best_q']['sem']:.2f} "
                  f"points at the best q, {100 * paired['at_exp1_q']['mean']:+.2f} +- "
                  f"{200 * paired['at_exp1_q']['sem']:.2f} at exp. 1's q={paired['q_exp1']}"
                  if paired else "")

    def say(ok: bool, text: str) -> str:
        return f"- {'reproduced' if ok else 'NOT reproduced'}: {text}"

    out = [
        say(min(acc1["umca"], acc1["wmca"]) > max(acc1["pca"], acc1["naive"]),
            "exp. 1, uMCA and WMCA classify better than PCA and naive "
            f"({100 * acc1['umca']:.1f} / {100 * acc1['wmca']:.1f} vs {100 * acc1['pca']:.1f} / "
            f"{100 * acc1['naive']:.1f} %)"),
        say(max(ent1["umca"], ent1["wmca"]) < min(ent1["pca"], ent1["naive"]),
            "exp. 1, uMCA and WMCA cluster better (lower entropy) than PCA and naive "
            f"({ent1['umca']:.3f} / {ent1['wmca']:.3f} vs {ent1['pca']:.3f} / "
            f"{ent1['naive']:.3f})"),
        say(acc1["umca"] >= acc1["wmca"] and ent1["umca"] <= ent1["wmca"],
            "exp. 1, uMCA is the best method on both measures"),
        say(min(plateau["umca"], plateau["wmca"]) > plateau["pca"],
            f"plateau over q: q values within 1 point of the best: uMCA {plateau['umca']}, "
            f"WMCA {plateau['wmca']}, PCA {plateau['pca']} (fall from the best to q={qs[-1]}: "
            f"uMCA {tail['umca']:.1f}, WMCA {tail['wmca']:.1f}, PCA {tail['pca']:.1f} points; "
            f"uMCA's q is capped at g)"),
        say(max(acc2[m] for m in ("umca", "wmca", "pca")) - min(acc2[m] for m in
                                                                ("umca", "wmca", "pca")) < 0.03
            and min(acc2[m] for m in ("umca", "wmca", "pca")) > acc2["naive"],
            "exp. 2, uMCA, WMCA and PCA similar (within 3 points) and above naive "
            f"({100 * acc2['umca']:.1f} / {100 * acc2['wmca']:.1f} / {100 * acc2['pca']:.1f} vs "
            f"{100 * acc2['naive']:.1f} %)"),
        say(acc1["wmca"] - acc3["wmca"] <= 0.03,
            f"exp. 3, WMCA stays within 3 points of exp. 1 ({100 * acc3['wmca']:.1f} vs "
            f"{100 * acc1['wmca']:.1f} %{paired_txt})"),
        say(acc1["umca"] - acc3["umca"] > acc1["wmca"] - acc3["wmca"]
            and acc3["umca"] <= acc3["pca"] + 0.03,
            f"exp. 3, uMCA falls toward PCA ({100 * acc3['umca']:.1f} vs PCA "
            f"{100 * acc3['pca']:.1f} %, exp. 1 {100 * acc1['umca']:.1f} %)"),
    ]
    w3 = results["experiment_3"]["methods"].get("wmca", {})
    if "pairing" in w3:
        pm = 100 * np.array(w3["pairing"]["mean"])
        i3 = int(np.argmax(w3["accuracy"]["mean"]))
        out.append(f"- diagnostic: in exp. 3 WMCA pairs a stroke with a strip of its own material "
                   f"in {pm[i3]:.1f} % of its pairs at its best q={qs[i3]} ({pm.min():.1f}-"
                   f"{pm.max():.1f} % over q; a random strip of the stroke's mixed group: "
                   f"{100 * w3['pairing_chance']:.1f} %; exp. 1: 100 % by construction)")
        if pm[i3] < 2 * 100 * w3["pairing_chance"]:
            out.append(
                "- why (exp. 3): WMCA does not find the pairings inside the mixed groups here (its "
                "same-material rate stays near the random-strip rate), so the seed's mechanism "
                "(good pairings recovered from mixed groups) is absent: WMCA's exp. 3 projection "
                "is "
                "learned from essentially random pairs and its accuracy sits near PCA's "
                f"({100 * acc3['wmca']:.1f} vs {100 * acc3['pca']:.1f} %); whether it stays within "
                "3 points of exp. 1 then depends on how far exp. 1 WMCA is above PCA "
                f"({100 * (acc1['wmca'] - acc1['pca']):+.1f} points here), not on robustness")
    if not min(plateau["umca"], plateau["wmca"]) > plateau["pca"] and tail["wmca"] > 3.0:
        ib = int(np.argmax(e1["wmca"]["accuracy"]["mean"]))
        out.append(
            f"- why (plateau): WMCA peaks at q={qs[ib]} "
            f"(g = {results['experiment_1']['n_materials']} groups) and then falls "
            f"{tail['wmca']:.1f} points to q={qs[-1]}, as PCA falls "
            f"{tail['pca']:.1f}: likely cause (not isolated): inside a material group every "
            "strip is an equally right partner, so the directions WMCA adds beyond about g fit the "
            "covariance of arbitrary within-material pairings, which shares no material "
            "information between touch and vision; nothing in the objective keeps them out")
    return out


def write_markdown(results: dict, path: Path, command: str) -> None:
    e1, e2, e3 = (results[f"experiment_{k}"] for k in (1, 2, 3))
    lines = [f"# Tactile experiments (thesis 6.4.3): {results['dataset_label']}", "",
             f"Command: `{command}`", "",
             f"{e1['repetitions']} repetitions, q in {e1['qs'][0]} .. {e1['qs'][-1]} "
             f"({len(e1['qs'])} values), {e1['n_materials']} materials, "
             f"{results['n_strokes']} strokes, {results['n_strips']} visual strips, "
             f"{results['n_words']} codebook words, {results['segments_per_stroke']} segments "
             f"per stroke. Accuracy: leave-one-out 1-NN on the test "
             "strokes (mean over repetitions, best q; +- 2 s.e.m.). Entropy: k-means with c = "
             "n_materials clusters, H(material | cluster) in bits.", "",
             *([results["dataset_summary"], ""] if results.get("dataset_summary") else []),
             *([results["wmca_schedule"] + ".", ""] if results.get("wmca_schedule") else []),
             "## Experiment 1 (performance) beside the seed", "",
             "| method | accuracy % (best q) | seed % | entropy (best q) | seed | "
             "q within 1 pt of best | learning ms (median) | seed ms |",
             "|---|---|---|---|---|---|---|---|"]
    for m, entry in e1["methods"].items():
        acc, qa, sa = _best(entry, "accuracy", e1["qs"], True)
        ent, qe, se = _best(entry, "entropy", e1["qs"], False)
        sa_ = SEED_NUMBERS["accuracy"].get(m)
        se_ = SEED_NUMBERS["entropy"].get(m)
        st_ = SEED_NUMBERS["learning_ms"].get(m)
        lines.append(
            f"| {m} | {100 * acc:.2f} +- {200 * sa:.2f} (q={qa}) | "
            f"{'-' if sa_ is None else ('~95 (similar to uMCA)' if m == 'wmca' else sa_)} | "
            f"{ent:.3f} +- {2 * se:.3f} (q={qe}) | {'-' if se_ is None else se_} | "
            f"{_plateau(entry, e1['qs'])} | {entry['learning_ms_median']:.1f}"
            f"{' per q' if m == 'wmca' else ''} | {'-' if st_ is None else st_} |")
    lines += ["", "(seed WMCA accuracy: \"similar\" to uMCA's, no number given.)", "",
              "## Experiments 2 (unseen materials) and 3 (mixed groups)", "",
              "| method | exp 1 acc % | exp 2 acc % (seed) | exp 3 acc % | exp 3 - exp 1 (pts) | "
              "paired exp 3 - exp 1 (pts, +- 2 s.e.m.) |",
              "|---|---|---|---|---|---|"]
    paired = results.get("paired_exp3_minus_exp1", {})
    for m in e1["methods"]:
        a1, q1, _ = _best(e1["methods"][m], "accuracy", e1["qs"], True)
        a2, q2, _ = _best(e2["methods"][m], "accuracy", e2["qs"], True)
        a3, q3, _ = _best(e3["methods"][m], "accuracy", e3["qs"], True)
        seed2 = SEED_NUMBERS["exp2_accuracy"].get(m, "-")
        pd_ = paired.get(m)
        ptxt = (f"{100 * pd_['best_q']['mean']:+.2f} +- {200 * pd_['best_q']['sem']:.2f}"
                if pd_ else "-")
        lines.append(f"| {m} | {100 * a1:.2f} (q={q1}) | {100 * a2:.2f} (q={q2}) ({seed2}) | "
                     f"{100 * a3:.2f} (q={q3}) | {100 * (a3 - a1):+.2f} | {ptxt} |")
    lines += ["", "Experiment 3 reuses experiment 1's learning halves and testing strokes in every "
              "repetition (the seed: \"the testing set is the same as in the first experiment\"); "
              "only the groups are mixed, so the last column is a paired difference."]
    lines += ["", "## The seed's findings on these data", "", *findings(results)]
    sp = results["speed"]
    lines += ["", "## Learning speed (median of repeated fits, one process)", "",
              f"Learning-set size: tactile {sp['x_shape'][0]} x {sp['x_shape'][1]}, visual "
              f"{sp['y_shape'][0]} x {sp['y_shape'][1]}, {sp['groups']} groups, WMCA with 10 "
              "annealing steps (seed size: 65 x 1000, 1664 x 58, 17 groups).", "",
              "| fit | median ms | target | seed |", "|---|---|---|---|"]
    for key, val in sp.items():
        if key.endswith("_ms_median"):
            name = key[: -len("_ms_median")]
            target = "<= 100 ms" if name.startswith("wmca") else "<= 5 ms"
            seed = "1617 ms (WMCA)" if name.startswith("wmca") else "22 ms"
            lines.append(f"| {name} | {val:.2f} | {target} | {seed} |")
    lines += ["", f"Features: tactile bag of words {results['feature_seconds']['tactile']:.1f} s, "
              f"visual strips {results['feature_seconds']['visual']:.2f} s.",
              f"Data set: {results['dataset_seconds']:.1f} s to load or generate "
              f"({1e3 * results['dataset_seconds'] / results['n_strokes']:.1f} ms per stroke).",
              "", f"Machine: {results['machine']}. Figure: `{results['figure']}`.", ""]
    path.write_text("\n".join(lines))


def _dataset_summary(ds: dict) -> str:
    """One line on a simulated data set from its JSON metadata (``diagrams.tactile``)."""
    if "__metadata__" not in ds:
        return ""
    meta = json.loads(str(ds["__metadata__"]))
    c, cost = meta.get("config", {}), meta.get("cost", {})
    if not c:
        return ""
    return (f"Simulated data set: {len(meta['material_names'])} materials, "
            f"{len(meta['surfaces'])} surfaces x {c['n_regions']} lines, strokes of "
            f"{100 * c['stroke_length']:g} cm at {100 * c['stroke_speed']:g} cm/s "
            f"({c['stroke_length'] / c['stroke_speed']:g} s kept per stroke), robot hum "
            f"{c['hum_hz_range'][0]:g}-{c['hum_hz_range'][1]:g} Hz, {c['n_images']} images of "
            f"{c['image_pixels']} px per surface, seed {c['seed']}; generated in "
            f"{cost.get('wall_seconds', float('nan')):.0f} s wall on {cost.get('processes')} "
            f"processes ({cost.get('cpu_seconds_per_stroke', float('nan')):.1f} CPU s per stroke, "
            f"{cost.get('cpu_per_simulated_second', float('nan')):.1f} CPU s per simulated s).")


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", default=None, help="data-set npz (default: synthetic generator)")
    p.add_argument("--simulated", action="store_true",
                   help="the full simulated data set (diagrams.tactile.DatasetConfig()), "
                        "generated with 2 processes on first use, then read from its cache")
    p.add_argument("--repetitions", type=int, default=None, help="default 500 (--quick: 5)")
    p.add_argument("--q-max", type=int, default=55)
    p.add_argument("--n-words", type=int, default=1000)
    p.add_argument("--log-compress", action="store_true", help="log(1 + cepstrum) features")
    p.add_argument("--overlap", type=float, default=0.0125,
                   help="segment overlap in s (seed: 0.0125 with 50 ms segments)")
    p.add_argument("--n-coefficients", type=int, default=None,
                   help="cepstrum quefrencies kept (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hum-level", type=float, default=None,
                   help="synthetic data only: motor hum relative to the texture (default 1)")
    p.add_argument("--quick", action="store_true", help="5 repetitions, 12 values of q")
    p.add_argument("--anneal-to-zero", action="store_true",
                   help="WMCA levels from 1 to 0 inclusive, projections of the hard pairing (not "
                        "the seed's Algorithm 5, which stops at eta = 0.1); file stem "
                        "*_anneal_to_zero")
    p.add_argument("--small", action="store_true", help="small synthetic set (tests)")
    p.add_argument("--name", default=None, help="output file stem")
    p.add_argument("--speed-repeats", type=int, default=21)
    p.add_argument("--note", default="", help="a paragraph added to the markdown report")
    args = p.parse_args(argv)
    reps = args.repetitions if args.repetitions is not None else (5 if args.quick else 500)
    qs = list(range(1, args.q_max + 1))
    if args.quick:
        qs = sorted({q for q in (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 45, 55) if q <= args.q_max})
    if args.simulated:
        if args.dataset is not None:
            raise ValueError("give --dataset or --simulated, not both")
        from diagrams.tactile import DatasetConfig, build_dataset

        args.dataset = str(build_dataset(DatasetConfig(processes=2)))
    t = time.perf_counter()
    synthetic_kw = {} if args.hum_level is None else {"hum_level": args.hum_level}
    ds = load_dataset(args.dataset, seed=args.seed, small=args.small, **synthetic_kw)
    ds_seconds = time.perf_counter() - t
    synthetic = bool(ds.get("synthetic", False))
    # simulated results are the main report; synthetic ones go to *_synthetic
    name = args.name or ("tactile_experiments" + ("_synthetic" if synthetic else "")
                         + ("_anneal_to_zero" if args.anneal_to_zero else "")
                         + ("_quick" if args.quick else ""))
    label = ("SYNTHETIC data (models.tactile, not the Drake simulation"
             + (f", hum_level={args.hum_level})" if args.hum_level is not None else ")")
             if synthetic else
             f"SIMULATED data (Drake tactile_bench, diagrams.tactile): {args.dataset}")
    print(label, flush=True)
    F = compute_features(ds, n_words=args.n_words, seed=args.seed, log_compress=args.log_compress,
                         overlap=args.overlap, n_coefficients=args.n_coefficients)
    q_cap = min(len(F["X"]) // 2, F["X"].shape[1], F["Y"].shape[1])
    qs = [q for q in qs if q <= q_cap]
    results = {"dataset_label": label, "synthetic": synthetic, "dataset": args.dataset,
               "n_strokes": int(len(F["X"])), "n_strips": int(len(F["Y"])),
               "n_words": int(F["X"].shape[1]), "dataset_seconds": ds_seconds,
               "segments_per_stroke": len(segment_signal(
                   ds["tactile_signals"][0], float(ds["tactile_fs"]), 0.05, args.overlap)),
               "feature_seconds": {"tactile": F["tactile_seconds"], "visual": F["visual_seconds"]},
               "seed_numbers": SEED_NUMBERS,
               "machine": f"{platform.processor() or platform.machine()}, Python "
                          f"{platform.python_version()}, numpy {np.__version__}"}
    results["wmca_schedule"] = (
        "WMCA annealing: eta = 1, 0.889, ..., 0 (ten levels, 0 included), projections of the hard "
        "pairing (--anneal-to-zero; not the seed's Algorithm 5)" if args.anneal_to_zero else
        "WMCA annealing as Algorithm 5 ('while eta > 0'): eta = 1, 0.9, ..., 0.1, projections of "
        "the last level (0.1 Pi_bar + 0.9 Pi_a)")
    results["dataset_summary"] = " ".join(x for x in (_dataset_summary(ds), args.note) if x)
    for exp in (1, 2, 3):
        results[f"experiment_{exp}"] = run_experiment(exp, F, qs, reps, args.seed,
                                                      anneal_to_zero=args.anneal_to_zero)
    results["paired_exp3_minus_exp1"] = paired_drop(results)
    for exp in (1, 2, 3):
        for entry in results[f"experiment_{exp}"]["methods"].values():
            entry.pop("_accuracy_runs", None)
    results["speed"] = time_learning(F, args.speed_repeats, args.seed, args.anneal_to_zero)
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig = RESULTS / f"{name}.png"
    results["figure"] = str(fig.relative_to(RESULTS.parent.parent))
    plot(results, fig)
    (RESULTS / f"{name}.json").write_text(json.dumps(results, indent=1))
    command = "python benchmarks/tactile_experiments.py " + shlex.join(
        sys.argv[1:] if argv is None else argv)
    write_markdown(results, RESULTS / f"{name}.md", command.strip())
    print((RESULTS / f"{name}.md").read_text())
    return results


if __name__ == "__main__":
    main()
