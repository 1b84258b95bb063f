"""Disc weights of target sinks: one call per copy and the batched call agree."""

from __future__ import annotations

import numpy as np

from pursuit_env.fields.operators import batch_disc_weights, disc_weights
from pursuit_env.maps import make_map


def test_batch_disc_weights_equal_one_call_per_copy():
    ws = make_map("cluttered", cell_size=0.5)
    rng = np.random.default_rng(0)
    counts = np.array([1, 0, 3, 2, 1], dtype=np.int64)  # a copy without targets too
    centres = ws.random_free_points(rng, int(counts.sum()))
    centres[3] = centres[2] + 0.3  # overlapping discs: a shared cell takes the largest weight
    eligible = ws.free
    ptr, flat, w = batch_disc_weights(centres, counts, 0.8, ws.cell_size, eligible)
    assert ptr[0] == 0 and ptr[-1] == flat.size == w.size
    lo = 0
    for e, k in enumerate(counts):
        ref_f, ref_w = disc_weights(ws, centres[lo : lo + k], 0.8, eligible)
        lo += k
        np.testing.assert_array_equal(flat[ptr[e] : ptr[e + 1]], ref_f)
        np.testing.assert_array_equal(w[ptr[e] : ptr[e + 1]], ref_w)
    assert ptr[2] == ptr[1]  # no targets, no cells
    assert np.all((w > 0) & (w <= 1)) and eligible.ravel()[flat].all()
