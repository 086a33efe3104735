"""Issue 10, geodesy like pymap3d: scalars and N-D arrays, broadcasting, optional altitude, the
inverse; against pymap3d to 1e-9 deg and 1 mm when it is installed."""

from __future__ import annotations

import numpy as np
import pytest

import wsnav

ORIGIN = (37.4275, -122.1697, 30.0)


def _points(shape: tuple) -> tuple:
    rng = np.random.default_rng(7)
    lat = ORIGIN[0] + rng.uniform(-0.2, 0.2, shape)  # +-22 km
    lon = ORIGIN[1] + rng.uniform(-0.2, 0.2, shape)
    alt = rng.uniform(-50, 500, shape)
    return lat, lon, alt


def test_scalars_give_scalars_and_arrays_keep_their_shape() -> None:
    e, n, u = wsnav.enu_from_geodetic(37.43, -122.17, 31.0, origin=ORIGIN)
    assert all(isinstance(x, float) and np.ndim(x) == 0 for x in (e, n, u))
    lat, lon, alt = _points((3, 4, 5))
    E, N, U = wsnav.enu_from_geodetic(lat, lon, alt, origin=ORIGIN)
    assert E.shape == N.shape == U.shape == (3, 4, 5)
    flat = wsnav.enu_from_geodetic(lat.ravel(), lon.ravel(), alt.ravel(), origin=ORIGIN)
    np.testing.assert_array_equal(E.ravel(), flat[0])
    # Broadcasting: a column of latitudes against a row of longitudes, one altitude.
    la, lo = np.array([[37.4], [37.5]]), np.array([-122.2, -122.1, -122.0])
    E2, N2, _ = wsnav.enu_from_geodetic(la, lo, 10.0, origin=ORIGIN)
    assert E2.shape == (2, 3)
    assert E2[1, 2] == wsnav.enu_from_geodetic(37.5, -122.0, 10.0, origin=ORIGIN)[0]
    # Altitude optional (0), origin altitude optional (0).
    a = wsnav.enu_from_geodetic(lat, lon, origin=ORIGIN[:2])
    b = wsnav.enu_from_geodetic(lat, lon, np.zeros_like(lat), origin=(ORIGIN[0], ORIGIN[1], 0.0))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(wsnav.InputError, match="broadcast"):
        wsnav.enu_from_geodetic(np.zeros(3), np.zeros(4), origin=ORIGIN)
    with pytest.raises(wsnav.InputError, match=r"lat_deg is not finite at index \(1, 0\)"):
        wsnav.enu_from_geodetic(np.array([[1.0], [np.nan]]), 0.0, origin=ORIGIN)
    with pytest.raises(wsnav.InputError, match="origin"):
        wsnav.enu_from_geodetic(1.0, 2.0, origin=(1.0,))


def test_geodetic_from_enu_inverts_enu_from_geodetic() -> None:
    lat, lon, alt = _points((50, 2))
    e, n, u = wsnav.enu_from_geodetic(lat, lon, alt, origin=ORIGIN)
    la, lo, al = wsnav.geodetic_from_enu(e, n, u, origin=ORIGIN)
    np.testing.assert_allclose(la, lat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lo, lon, rtol=0, atol=1e-9)
    np.testing.assert_allclose(al, alt, rtol=0, atol=1e-3)
    lat0, lon0, alt0 = wsnav.geodetic_from_enu(0.0, 0.0, origin=ORIGIN)
    assert (lat0, lon0) == pytest.approx(ORIGIN[:2], abs=1e-12) and alt0 == pytest.approx(ORIGIN[2], abs=1e-6)


def test_against_pymap3d() -> None:
    pm = pytest.importorskip("pymap3d")
    lat, lon, alt = _points((40, 3))
    e, n, u = wsnav.enu_from_geodetic(lat, lon, alt, origin=ORIGIN)
    pe, pn, pu = pm.geodetic2enu(lat, lon, alt, *ORIGIN)
    for ours, theirs in ((e, pe), (n, pn), (u, pu)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-3)
    la, lo, al = wsnav.geodetic_from_enu(e, n, u, origin=ORIGIN)
    pla, plo, pal = pm.enu2geodetic(e, n, u, *ORIGIN)
    np.testing.assert_allclose(la, pla, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lo, plo, rtol=0, atol=1e-9)
    np.testing.assert_allclose(al, pal, rtol=0, atol=1e-3)
    x, y, z = pm.geodetic2ecef(lat, lon, alt)
    gla, glo, gal = wsnav.geodetic_from_ecef(x, y, z)
    qla, qlo, qal = pm.ecef2geodetic(x, y, z)
    np.testing.assert_allclose(gla, qla, rtol=0, atol=1e-9)
    np.testing.assert_allclose(glo, qlo, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gal, qal, rtol=0, atol=1e-3)
    # Far from the origin and near the poles too (ECEF is global).
    far = (np.array([-89.9, -45.0, 0.0, 45.0, 89.9]), np.array([-179.0, -90.0, 0.0, 90.0, 179.0]), np.array([0.0, 1e3, -100.0, 8848.0, 35786e3]))
    x, y, z = pm.geodetic2ecef(*far)
    gla, glo, gal = wsnav.geodetic_from_ecef(x, y, z)
    np.testing.assert_allclose(gla, far[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(glo, far[1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(gal, far[2], rtol=0, atol=1e-3)
    # Scalars as pymap3d takes them.
    se, sn, su = wsnav.enu_from_geodetic(37.43, -122.17, 31.0, origin=ORIGIN)
    assert (se, sn, su) == pytest.approx(pm.geodetic2enu(37.43, -122.17, 31.0, *ORIGIN), abs=1e-3)
    # ECEF vectors: pymap3d's ecef2enuv.
    v = wsnav.enu_from_ecef_vector(10.0, -3.0, 2.0, origin=ORIGIN)
    assert v == pytest.approx(pm.ecef2enuv(10.0, -3.0, 2.0, ORIGIN[0], ORIGIN[1]), abs=1e-9)
