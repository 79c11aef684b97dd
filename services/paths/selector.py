"""The planner selector (`auto`): K-nearest neighbours, K = 3, as in the paper.

Features: zones crossed by the straight line, straight distance (m), battery (%), each scaled
with the training set's mean and standard deviation (unscaled, metres would swamp the rest).
The model is data: `selector.json` beside this module holds the scaler, the training points and
their labels (written by `python -m harpia.bench.selector_train`; no pickle). A query computes
the features and a brute-force vote in numpy (the same rule as scikit-learn's
KNeighborsClassifier with uniform weights: ties go to the first class in sorted order).

This module only computes: the file is read by selector_file.py when a core is built, and the
parsed model is handed to `choose`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import FloatArray
from harpia.schemas.routing.route import XY

FALLBACK = "visgraph"


@dataclass(frozen=True)
class KnnModel:
    k: int
    classes: tuple[str, ...]
    mean: FloatArray
    scale: FloatArray
    points: FloatArray  # scaled training features
    labels: np.ndarray  # index into classes

    def predict_index(self, x: FloatArray) -> int:
        z = (np.asarray(x, dtype=np.float64) - self.mean) / self.scale
        d2 = ((self.points - z) ** 2).sum(1)
        near = np.argsort(d2, kind="stable")[: self.k]
        votes = np.bincount(self.labels[near], minlength=len(self.classes))
        return int(np.argmax(votes))

    def predict(self, x: FloatArray) -> str:
        return self.classes[self.predict_index(x)]


def features(cmodel: CollisionModel, o: XY, d: XY, battery_pct: float) -> FloatArray:
    return np.array([float(cmodel.crossings(o, d)), math.dist(o, d), float(battery_pct)])


def model_from_dict(doc: dict[str, object]) -> KnnModel:
    """The model from its JSON form: {k, classes, scaler: {mean, scale}, points (raw), labels}."""
    sc = doc["scaler"]
    raw_classes = doc["classes"]
    raw_labels = doc["labels"]
    assert isinstance(sc, dict) and isinstance(raw_classes, list) and isinstance(raw_labels, list)
    classes = tuple(str(c) for c in raw_classes)
    mean = np.asarray(sc["mean"], dtype=np.float64)
    scale = np.asarray(sc["scale"], dtype=np.float64)
    raw = np.asarray(doc["points"], dtype=np.float64)
    k = doc["k"]
    assert isinstance(k, int)
    return KnnModel(
        k=k,
        classes=classes,
        mean=mean,
        scale=scale,
        points=(raw - mean) / scale,
        labels=np.asarray([classes.index(str(x)) for x in raw_labels], dtype=np.int64),
    )


def choose(model: KnnModel | None, cmodel: CollisionModel, origin_xy: XY, dest_xy: XY, battery_pct: float) -> str:
    """`auto`: the model's choice, or the visibility graph when no model was trained."""
    if model is None:
        return FALLBACK
    return model.predict(features(cmodel, origin_xy, dest_xy, battery_pct))
