"""A noise study in a notebook, in a few lines: docs/studies/errata's figure
(study_vs_sigma.svg: direction error against noise for the closed form, the
circle fit and the chain, with the Cramér–Rao bound), reproduced from Python.

Run it as a script (`python docs/python/noise_study.py`) or paste the cells
into a notebook. It prints the figure's numbers and checks them against
docs/studies/errata/study.csv (written by `axcal study --config
studies/errata.toml`): the same seed gives the same trials, so they agree to
the file's printed digits (within 1 % allowed, for a figure regenerated at
another engine commit). CI runs it.
"""

# %% The study: the fields of studies/errata.toml, as a dict
import sys
import time
from pathlib import Path

import numpy as np

import axcal

config = {
    "seed": 2026,
    "trials": 500,
    "estimators": ["closed-form", "circle", "chain"],
    "robot": "industrial6",
    "grid": {"sigma": [0.005, 0.02, 0.08], "poses": [50]},
}
t0 = time.perf_counter()
result = axcal.study(config)  # 4,500 calibrations on all cores; shard=(i, n) splits it
print(f"{len(result)} rows in {time.perf_counter() - t0:.1f} s")
table = result.to_numpy()  # or result.to_pandas() with pandas installed


# %% The figure's numbers: mean over the six axes of the direction error RMS and of the bound (µrad)
def figure(t: np.ndarray) -> dict:
    dir_cols = [c for c in t.dtype.names if c.startswith("dir_rms_urad_")]
    bound_cols = [c for c in t.dtype.names if c.startswith("dir_bound_urad_")]
    out = {}
    for row in t:
        sigma = float(row["noise"].split(":")[1])
        out[(row["estimator"], sigma)] = float(np.mean([row[c] for c in dir_cols]))
        out[("Cramér–Rao bound", sigma)] = float(np.mean([row[c] for c in bound_cols]))
    return out


mine = figure(table)
print(f"{'series':<18}" + "".join(f"{f'σ = {s} mm':>16}" for s in config["grid"]["sigma"]))
for name in ["closed-form", "circle", "chain", "Cramér–Rao bound"]:
    print(f"{name:<18}" + "".join(f"{mine[(name, s)]:>16.2f}" for s in config["grid"]["sigma"]))

# %% The same numbers from the committed figure's table
docs_csv = Path(__file__).resolve().parents[1] / "studies" / "errata" / "study.csv"
if not docs_csv.is_file():
    sys.exit(f"{docs_csv} is missing: nothing to compare the figure with")
docs = figure(axcal.StudyResult(docs_csv.read_text(), "").to_numpy())
worst = max(abs(mine[k] / docs[k] - 1.0) for k in docs)
same_bytes = docs_csv.read_text() == result.csv
print(f"largest deviation from docs/studies/errata: {100 * worst:.4f} % (study.csv {'identical' if same_bytes else 'differs in some digits'})")
assert set(mine) == set(docs), "the study's grid differs from the figure's"
assert worst <= 0.01, f"the figure's numbers moved by {100 * worst:.2f} %: regenerate docs/studies/errata or find out why"
# The chain reaches the bound, the circle fit is ~1.5× above, the closed form far above (ERRATA).
for s in config["grid"]["sigma"]:
    b = mine[("Cramér–Rao bound", s)]
    assert 0.9 < mine[("chain", s)] / b < 1.1 and mine[("circle", s)] / b > 1.2 and mine[("closed-form", s)] / b > 10
print("ok")
