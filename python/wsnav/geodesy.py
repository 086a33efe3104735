"""WGS-84 geodesy by the core's functions (the frame the filters use), shaped like pymap3d.

Every function takes scalars or N-D arrays (anything numpy converts), broadcasts them against
each other, and returns arrays of the broadcast shape (``numpy.float64`` scalars for scalar
input). Altitudes and heights are optional (0). ``origin`` is ``(lat_deg, lon_deg[, alt_m])``.
Matches pymap3d's ``geodetic2enu``, ``ecef2geodetic`` and ``enu2geodetic`` to 1e-9 deg and 1 mm
(a test checks it when pymap3d is installed).

>>> import wsnav
>>> e, n, u = wsnav.enu_from_geodetic(45.001, 10.0, origin=(45.0, 10.0))
>>> round(float(n), 2), abs(float(e)) < 1e-6
(111.13, True)
>>> lat, lon, alt = wsnav.geodetic_from_enu(e, n, u, origin=(45.0, 10.0))
>>> round(float(lat), 9), round(float(lon), 9), abs(float(alt)) < 1e-6
(45.001, 10.0, True)
"""

from __future__ import annotations

from typing import Any, Callable, List, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

from . import _wsnav
from ._wsnav import InputError

__all__ = ["enu_from_ecef_vector", "enu_from_geodetic", "geodetic_from_ecef", "geodetic_from_enu"]

FloatArray = npt.NDArray[np.float64]
Origin = Sequence[float]
Triple = Tuple[FloatArray, FloatArray, FloatArray]
ScalarTriple = Tuple[np.float64, np.float64, np.float64]
Scalar = Union[float, int, np.floating[Any], np.integer[Any]]


def _origin(origin: Any) -> Tuple[float, float, float]:
    try:
        lat, lon, *alt = origin
        if len(alt) > 1:
            raise ValueError
        return float(lat), float(lon), float(alt[0]) if alt else 0.0
    except (TypeError, ValueError):
        raise InputError(f"origin must be (lat_deg, lon_deg[, alt_m]), not {origin!r}") from None


def _apply(
    fn: Callable[..., List[FloatArray]], names: Sequence[str], values: Sequence[Any], *extra: Any
) -> Any:
    """``fn`` over the broadcast, flattened inputs; the outputs in the broadcast shape."""
    arrays = []
    for name, v in zip(names, values):
        try:
            a = np.asarray(0.0 if v is None else v, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(f"{name}: cannot be converted to float64: {e}") from None
        if not np.all(np.isfinite(a)):
            i = np.unravel_index(int(np.flatnonzero(~np.isfinite(a))[0]), a.shape)
            raise InputError(f"{name} is not finite at index {tuple(int(x) for x in i)} ({a[i]})")
        arrays.append(a)
    try:
        b = np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise InputError(f"the inputs do not broadcast together: {shapes}") from None
    shape = b[0].shape
    flat = [np.ascontiguousarray(x, dtype=np.float64).ravel() for x in b]
    out = fn(*flat, *extra)
    if shape == ():
        return tuple(np.float64(o[0]) for o in out)
    return tuple(np.asarray(o).reshape(shape) for o in out)


@overload
def enu_from_geodetic(lat_deg: Scalar, lon_deg: Scalar, alt_m: Optional[Scalar] = None, *, origin: Origin) -> ScalarTriple: ...
@overload
def enu_from_geodetic(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, alt_m: Optional[npt.ArrayLike] = None, *, origin: Origin) -> Triple: ...
def enu_from_geodetic(lat_deg: Any, lon_deg: Any, alt_m: Any = None, *, origin: Origin) -> Any:
    """``(east_m, north_m, up_m)`` of geodetic points (WGS-84, height above the ellipsoid, 0 if
    omitted) in the tangent frame at ``origin``: pymap3d's ``geodetic2enu``."""
    o = _origin(origin)
    return _apply(lambda a, b, c: _wsnav._enu(a, b, c, *o, False), ("lat_deg", "lon_deg", "alt_m"), (lat_deg, lon_deg, alt_m))


@overload
def geodetic_from_enu(east_m: Scalar, north_m: Scalar, up_m: Optional[Scalar] = None, *, origin: Origin) -> ScalarTriple: ...
@overload
def geodetic_from_enu(east_m: npt.ArrayLike, north_m: npt.ArrayLike, up_m: Optional[npt.ArrayLike] = None, *, origin: Origin) -> Triple: ...
def geodetic_from_enu(east_m: Any, north_m: Any, up_m: Any = None, *, origin: Origin) -> Any:
    """``(lat_deg, lon_deg, alt_m)`` of ENU points (up 0 if omitted) in the tangent frame at
    ``origin``: pymap3d's ``enu2geodetic``, the inverse of :func:`enu_from_geodetic`."""
    o = _origin(origin)
    return _apply(lambda a, b, c: _wsnav._geodetic_from_enu(a, b, c, *o), ("east_m", "north_m", "up_m"), (east_m, north_m, up_m))


@overload
def geodetic_from_ecef(x_m: Scalar, y_m: Scalar, z_m: Scalar) -> ScalarTriple: ...
@overload
def geodetic_from_ecef(x_m: npt.ArrayLike, y_m: npt.ArrayLike, z_m: npt.ArrayLike) -> Triple: ...
def geodetic_from_ecef(x_m: Any, y_m: Any, z_m: Any) -> Any:
    """WGS-84 ``(lat_deg, lon_deg, alt_m)`` of ECEF positions (m): pymap3d's ``ecef2geodetic``.

    >>> import wsnav
    >>> lat, lon, alt = wsnav.geodetic_from_ecef([6378137.0], [0.0], [0.0])
    >>> float(lat[0]), float(lon[0]), round(float(alt[0]), 9)
    (0.0, 0.0, 0.0)
    """
    return _apply(_wsnav._geodetic_from_ecef, ("x_m", "y_m", "z_m"), (x_m, y_m, z_m))


@overload
def enu_from_ecef_vector(x: Scalar, y: Scalar, z: Scalar, *, origin: Origin) -> ScalarTriple: ...
@overload
def enu_from_ecef_vector(x: npt.ArrayLike, y: npt.ArrayLike, z: npt.ArrayLike, *, origin: Origin) -> Triple: ...
def enu_from_ecef_vector(x: Any, y: Any, z: Any, *, origin: Origin) -> Any:
    """ECEF vectors (e.g. velocities, m/s) rotated into the ENU frame at ``origin``: pymap3d's
    ``ecef2enuv``."""
    o = _origin(origin)
    return _apply(lambda a, b, c: _wsnav._enu(a, b, c, *o, True), ("x", "y", "z"), (x, y, z))
