#!/usr/bin/env python3
"""Write tests/data/sklearn_roc_fixture.json: ROC curves and AUCs computed by scikit-learn.

The Rust tests in src/detect/roc.rs compare railfault's ROC and AUC with these numbers, so the
reference is scikit-learn itself rather than railfault's earlier output. Run once from the repo
root (python3 tests/data/make_sklearn_fixture.py); the output is committed.

Thresholds are written as strings (Python repr) because JSON has no infinity and the first
threshold of roc_curve is +inf.
"""
import json
import pathlib

import numpy as np
import sklearn
from sklearn.metrics import roc_auc_score, roc_curve


def case(name, scores, labels):
    scores = np.asarray(scores, dtype=float)
    labels = np.asarray(labels, dtype=int)
    fpr, tpr, thr = roc_curve(labels, scores, drop_intermediate=False)
    return {
        "name": name,
        "scores": [float(s) for s in scores],
        "labels": [int(l) for l in labels],
        "auc": float(roc_auc_score(labels, scores)),
        "fpr": [float(v) for v in fpr],
        "tpr": [float(v) for v in tpr],
        "thresholds": [repr(float(v)) for v in thr],
    }


def main():
    rng = np.random.default_rng(20220516)
    cases = []
    # Heavy ties: scores on a coarse grid, overlapping classes.
    n = 60
    labels = rng.integers(0, 2, n)
    scores = np.round(rng.normal(0.0, 1.0, n) + 0.8 * labels, 1)
    cases.append(case("ties_grid", scores, labels))
    # Continuous scores, unequal class sizes, one tie across classes.
    neg = rng.lognormal(0.0, 0.3, 35)
    pos = rng.lognormal(0.25, 0.3, 12)
    pos[0] = neg[3]
    cases.append(case("lognormal_unbalanced", np.r_[neg, pos], np.r_[np.zeros(35), np.ones(12)]))
    # Small hand-made case with every kind of tie.
    cases.append(case("tiny", [0.1, 0.4, 0.35, 0.8, 0.4, 0.4, 0.1], [0, 0, 1, 1, 1, 0, 1]))
    out = {"sklearn_version": sklearn.__version__, "cases": cases}
    path = pathlib.Path(__file__).with_name("sklearn_roc_fixture.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
