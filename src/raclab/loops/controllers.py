"""The controller structures: what ω, and so θ̂, mean (state feedback; output feedback, Rohrs's)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._values import ValueEquality
from .plant import Regressor


# -- controller structures ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StateFeedback(ValueEquality):
    """u = −K̂x + k̂_r r − Θ̂ᵀφ(x); θ̂ = [K̂ (n), k̂_r, Θ̂ (p)], e = x − x_m.

    ``regressor`` is the φ the controller cancels (usually the plant's).
    """

    regressor: Regressor = field(default_factory=Regressor)

    kind = "state"

    def parameter_count(self, n: int) -> int:
        return n + 1 + self.regressor.size(n)

    def parameter_names(self, n: int) -> list[str]:
        return ([f"K[{i}]" for i in range(n)] + ["k_r"]
                + [f"Theta[{i}]" for i in range(self.regressor.size(n))])

    def feedback_gain(self, theta: np.ndarray, n: int) -> np.ndarray:
        """The linear state feedback the frozen controller applies: K̄ + Θ̄ᵀ∂φ/∂x(0).

        Parameters
        ----------
        theta : numpy.ndarray
            θ̄ = [K̄, k̄_r, Θ̄], one row per frozen loop (or one vector).
        n : int
            The plant order.

        Returns
        -------
        numpy.ndarray
            The gains on x, shape (..., n).
        """
        theta = np.asarray(theta, dtype=float)
        return theta[..., :n] + theta[..., n + 1:] @ self.regressor.jacobian_at_zero(n)


@dataclass(frozen=True, eq=False)
class OutputFeedback(ValueEquality):
    """u = k̂_r r + k̂_y y (the Rohrs form); θ̂ = [k̂_r, k̂_y], e = y − y_m."""

    kind = "output"

    def parameter_count(self, n: int) -> int:
        return 2

    def parameter_names(self, n: int) -> list[str]:
        return ["k_r", "k_y"]
