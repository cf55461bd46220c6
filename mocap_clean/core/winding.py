"""Winding: an angle curve moved onto another curve's turns, for drawing one behind the other.

Two Euler curves of the same motion may differ by whole turns (360 degrees) on any frame: a
cleaner unwraps where the imported take jumps by 360, or the reverse. Drawn as they are, the
raw take's ghost then sits hundreds of degrees away from the cleaned curve for hundreds of
frames although the bone turns the same way. Adding, frame by frame, the whole number of turns
that brings the raw value nearest the cleaned one changes no rotation and makes the two curves
overlay wherever the motion is the same. Quaternions have the same ambiguity in their sign.
"""

from __future__ import annotations

import numpy as np


def wind_onto(values: np.ndarray, reference: np.ndarray, period: float = 2.0 * np.pi) -> np.ndarray:
    """Whole-period offsets that bring ``values`` nearest ``reference``, frame by frame.

    Parameters
    ----------
    values : ndarray, shape (n,)
        Angles to move (rad with the default period).
    reference : ndarray, shape (n,)
        Angles on the same frames, on the winding wanted.
    period : float
        One turn in the angles' unit (2 pi rad; 360 for degrees).

    Returns
    -------
    ndarray, shape (n,)
        ``period * k`` with integer ``k`` per frame; ``values + offset`` lies within half a
        period of ``reference`` (ties round to even ``k``, as numpy's ``rint``).
    """
    values = np.asarray(values, float)
    reference = np.asarray(reference, float)
    return period * np.rint((reference - values) / period)


def quaternion_signs(quats: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """+1 or -1 per frame so that ``sign * quats`` lies in ``reference``'s hemisphere.

    Parameters
    ----------
    quats, reference : ndarray, shape (n, 4)
        Quaternions (w, x, y, z) on the same frames; q and -q are the same rotation.

    Returns
    -------
    ndarray, shape (n,)
        -1 where the dot product with ``reference`` is negative, else +1.
    """
    dots = np.einsum("ij,ij->i", np.asarray(quats, float), np.asarray(reference, float))
    return np.where(dots < 0.0, -1.0, 1.0)
