"""A test helper shared by the solver tests: a vectorised function that records its batches."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Spy:
    """A vectorised function that remembers the batches it was called with."""

    def __init__(self, fun: Any) -> None:
        self.fun = fun
        self.batches: list[FloatArray] = []

    def __call__(self, X: FloatArray) -> Any:
        self.batches.append(X.copy())
        return self.fun(X)

    @property
    def sizes(self) -> list[int]:
        return [b.shape[0] for b in self.batches]
