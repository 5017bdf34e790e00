#!/usr/bin/env python3
"""Reference totals from SciPy for rovmap's optimal assignment (assignment.rs).

Regenerate the fixture with

    python3 tools/assignment_reference.py

(needs `pip install scipy numpy`). It writes
`fixtures/scipy/assignment_reference.json` (relative to this script's parent
folder), which the tests in `assignment.rs` load with `include_str!`. The file
records the SciPy and NumPy versions.

Each case is a random rectangular cost matrix (1..30 rows and columns,
independently) of one of three kinds: uniform reals in [0, 10), small
integers in 1..9 (many ties, several optima), or reals in [-50, 50). About
half the cases forbid some pairs: single entries at random (10 % to 60 % of
them), sometimes whole rows or columns as well.

`scipy.optimize.linear_sum_assignment` rejects a matrix whose forbidden
(infinite) entries leave no complete assignment, and rovmap's semantics differ
there anyway: it keeps the largest possible number of allowed pairs and, among
those assignments, the cheapest. The script gets exactly that from SciPy by
replacing every forbidden entry with one large finite cost M and dropping the
returned pairs that land on a forbidden entry. With the allowed costs in
[lo, hi] (range R = hi - lo) and m = min(rows, cols) pairs in every complete
assignment, an assignment with k + 1 allowed pairs beats any with k as soon as

    M > (k + 1) * hi - k * lo  (the most the k + 1 allowed pairs can cost more),

which M = |hi| + (m + 1) * R + 1 guarantees for every k < m. Among
assignments with the same number of allowed pairs the M terms are equal, so
SciPy minimises the allowed total. M stays small (a few thousand at most),
so the large-cost trick costs no precision.

For each case the fixture holds the matrix (row-major, `null` for a
forbidden entry), SciPy's number of allowed pairs and their total cost,
summed in row order with Python floats, written with the shortest round-trip
repr.
"""

import json
import os

import numpy as np
import scipy
from scipy.optimize import linear_sum_assignment

SEED = 20240611
CASES = 50


def make_case(rng, index):
    rows = int(rng.integers(1, 31))
    cols = int(rng.integers(1, 31))
    kind = ["uniform", "integer", "signed"][index % 3]
    if kind == "uniform":
        cost = rng.uniform(0.0, 10.0, size=(rows, cols))
    elif kind == "integer":
        cost = rng.integers(1, 10, size=(rows, cols)).astype(float)
    else:
        cost = rng.uniform(-50.0, 50.0, size=(rows, cols))
    forbidden = np.zeros((rows, cols), dtype=bool)
    if index % 2 == 1:
        density = rng.uniform(0.1, 0.6)
        forbidden = rng.uniform(size=(rows, cols)) < density
        if index % 4 == 3:
            forbidden[int(rng.integers(0, rows)), :] = True
            forbidden[:, int(rng.integers(0, cols))] = True
    return kind, cost, forbidden


def solve(cost, forbidden):
    allowed = cost[~forbidden]
    if allowed.size == 0:
        return 0, 0.0, []
    lo, hi = float(allowed.min()), float(allowed.max())
    m = min(cost.shape)
    big = abs(hi) + (m + 1) * (hi - lo) + 1.0
    padded = np.where(forbidden, big, cost)
    row_ind, col_ind = linear_sum_assignment(padded)
    pairs = [(int(r), int(c)) for r, c in zip(row_ind, col_ind) if not forbidden[r, c]]
    total = 0.0
    for r, c in pairs:
        total += float(cost[r, c])
    return len(pairs), total, pairs


def main():
    rng = np.random.default_rng(SEED)
    cases = []
    for index in range(CASES):
        kind, cost, forbidden = make_case(rng, index)
        count, total, _ = solve(cost, forbidden)
        rows, cols = cost.shape
        cases.append(
            {
                "kind": kind,
                "rows": rows,
                "cols": cols,
                "cost": [
                    None if forbidden[r, c] else float(cost[r, c])
                    for r in range(rows)
                    for c in range(cols)
                ],
                "scipy_pairs": count,
                "scipy_total": total,
            }
        )
    fixture = {
        "generator": "tools/assignment_reference.py",
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "forbidden": "null entries; solved by SciPy with a large finite cost M, pairs on M dropped",
        "cases": cases,
    }
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out_dir = os.path.join(root, "fixtures", "scipy")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "assignment_reference.json")
    with open(path, "w") as f:
        # One case per line keeps diffs of a regenerated fixture readable.
        head = {k: v for k, v in fixture.items() if k != "cases"}
        f.write(json.dumps(head, allow_nan=False)[:-1] + ', "cases": [\n')
        f.write(",\n".join(json.dumps(c, allow_nan=False) for c in cases))
        f.write("\n]}\n")
    print(f"wrote {len(cases)} cases to {path}")


if __name__ == "__main__":
    main()
