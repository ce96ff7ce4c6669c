"""Each future's ADE and FDE, the one definition minADE/minFDE are the minima of (evaluation,
batch scoring and the experiments all use it), on a hand-computed case."""

from __future__ import annotations

import numpy as np

from sfmgnet.evaluate.metrics import mode_displacement_errors


def test_each_futures_errors_by_hand():
    truth = np.zeros((1, 2, 2))  # one target standing at the origin for two steps
    futures = np.array([[[[3.0, 4.0], [0.0, 1.0]],     # 5 m then 1 m off: ADE 3, FDE 1
                         [[0.0, 0.0], [6.0, 8.0]]]])   # 0 then 10 m off: ADE 5, FDE 10
    ade, fde = mode_displacement_errors(futures, truth)
    np.testing.assert_allclose(ade, [[3.0, 5.0]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fde, [[1.0, 10.0]], rtol=0, atol=1e-12)
    assert ade.min(1)[0] == 3.0 and fde.min(1)[0] == 1.0  # minADE and minFDE: other futures
