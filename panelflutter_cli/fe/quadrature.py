"""Triangle quadrature in area coordinates."""
import numpy as np


def dunavant4() -> tuple[np.ndarray, np.ndarray]:
    """6-point rule exact for polynomials of degree 4.

    Returns
    -------
    L : ndarray, shape (6, 3)
        Area coordinates of the points.
    w : ndarray, shape (6,)
        Weights summing to 1 (multiply by the element area).
    """
    a1, b1, w1 = 0.445948490915965, 0.108103018168070, 0.223381589678011
    a2, b2, w2 = 0.091576213509771, 0.816847572980459, 0.109951743655322
    L = np.array([[a1, a1, b1], [a1, b1, a1], [b1, a1, a1], [a2, a2, b2], [a2, b2, a2], [b2, a2, a2]])
    w = np.array([w1, w1, w1, w2, w2, w2])
    return L, w
