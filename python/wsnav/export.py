"""Export a run's estimates: the CLI's CSV, GeoJSON (geojson.io, QGIS) and KML 2.2 (Google Earth).

The methods :meth:`wsnav.Result.to_csv`, :meth:`~wsnav.Result.to_geojson` and
:meth:`~wsnav.Result.to_kml` call these.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

import numpy as np

from . import _wsnav

if TYPE_CHECKING:
    from . import PathLike, Result

__all__ = ["to_csv", "to_parquet", "to_geojson", "to_kml", "KML_NAMESPACE"]

KML_NAMESPACE = "http://www.opengis.net/kml/2.2"

def to_csv(result: "Result", path: "PathLike", *, filters: Optional[List[str]] = None) -> None:
    """Write the estimates as ``wsnav-cli run --csv`` does for the same run, byte for byte: the
    header, one line per estimate (``stamp_ns`` and ``time_utc``, ISO 8601 UTC; shortest
    round-trip numbers, empty cells for NaN, ``gnss_used`` as 0/1, the ``var_<state>`` columns;
    in a smoothed run the forward pass's ``fwd_`` columns; the ENU origin of ``east_m``/``north_m``
    in ``origin_lat_deg``, ``origin_lon_deg``, ``origin_alt_m``; with several filters their rows by
    stamp and a ``filter`` column): ``pandas.read_csv(path)`` reads it as it is. ``filters`` writes those of the run's filters only. The CLI's writer writes it,
    through a temporary file renamed into place."""
    names = list(result.results) if filters is None else list(filters)
    for n in names:
        if n not in result.results:
            raise _wsnav.InputError(f"to_csv: filter {n!r} is not one of the run's ({list(result.results)})")
    _wsnav._write_csv(os.fsdecode(path), [result.results[n]._csv_columns() for n in names])


def to_parquet(result: "Result", path: "PathLike", *, filters: Optional[List[str]] = None) -> None:
    """Write the estimates as ``wsnav-cli run --parquet`` does: the columns of :func:`to_csv`
    (the engine's one layout) in its row order, typed: ``stamp_ns`` int64, ``time_utc``
    timestamp[ns, UTC] (the full stamp), ``gnss_used`` (and ``fwd_gnss_used``) bool, ``filter``
    string, the rest float64, empty cells null. Needs pyarrow (``pip install ".[pandas]"``);
    ``pandas.read_parquet(path)`` reads it."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError('to_parquet needs pyarrow: pip install ".[pandas]" (or pip install pyarrow)') from None
    names = list(result.results) if filters is None else list(filters)
    for n in names:
        if n not in result.results:
            raise _wsnav.InputError(f"to_parquet: filter {n!r} is not one of the run's ({list(result.results)})")
    columns = _wsnav._estimate_table([result.results[n]._csv_columns() for n in names])
    arrays = []
    for name, kind, values in columns:
        if kind == "stamp":
            arrays.append(pa.array(values, type=pa.int64()))
        elif kind == "time":
            arrays.append(pa.array(values, type=pa.timestamp("ns", tz="UTC")))
        elif kind == "bool":
            v = np.asarray(values)
            arrays.append(pa.array(v == 1.0, mask=~np.isfinite(v), type=pa.bool_()))
        elif kind == "text":
            arrays.append(pa.array(values, type=pa.string()))
        else:
            v = np.asarray(values, dtype=np.float64)
            arrays.append(pa.array(v, mask=~np.isfinite(v), type=pa.float64()))
    table = pa.Table.from_arrays(arrays, names=[c[0] for c in columns])
    table = table.replace_schema_metadata({"wsnav.command": "wsnav.Result.to_parquet", "wsnav.version": _wsnav.__version__})
    target = os.fsdecode(path)
    tmp = f"{target}.wsnav-tmp-{os.getpid()}"
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _lines(result: "Result") -> Tuple[List[List[float]], Optional[List[List[float]]]]:
    """``[lon, lat]`` of every estimate with a position, and of those inside the outage."""
    ok = np.isfinite(result.lat_deg) & np.isfinite(result.lon_deg)
    track = np.column_stack([result.lon_deg[ok], result.lat_deg[ok]]).tolist()
    outage = None
    if result.outage_ns is not None:
        start, end = result.outage_ns
        inside = ok & (result.stamp_ns >= start) & (result.stamp_ns <= end)
        if np.count_nonzero(inside) >= 2:
            outage = np.column_stack([result.lon_deg[inside], result.lat_deg[inside]]).tolist()
    return track, outage


def _metrics(result: "Result") -> Dict[str, float]:
    return {k: float(v) for k, v in (result.metrics or {}).items()}


def to_geojson(result: "Result", path: "PathLike") -> Dict[str, Any]:
    """Write (and return) a GeoJSON FeatureCollection (RFC 7946, ``[lon, lat]``): the estimated
    track as a LineString feature (``"part": "track"``), and the stretch driven without GNSS as
    its own LineString feature (``"part": "gnss_outage"``, with the outage stamps and the
    outage metrics as properties) when the run had an outage."""
    track, outage = _lines(result)
    if len(track) < 2:
        raise _wsnav.InputError("to_geojson: fewer than two estimates with a position")
    features: List[Dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": track},
            "properties": {
                "part": "track",
                "filter": result.filter,
                "start_ns": int(result.stamp_ns[0]),
                "end_ns": int(result.stamp_ns[-1]),
            },
        }
    ]
    if outage is not None and result.outage_ns is not None:
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": outage},
                "properties": {
                    "part": "gnss_outage",
                    "filter": result.filter,
                    "start_ns": int(result.outage_ns[0]),
                    "end_ns": int(result.outage_ns[1]),
                    **_metrics(result),
                },
            }
        )
    doc = {"type": "FeatureCollection", "features": features}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, allow_nan=False)
    return doc


def to_kml(result: "Result", path: "PathLike") -> None:
    """Write a KML 2.2 document (Google Earth): the estimated track as a LineString placemark
    and the stretch driven without GNSS as a second placemark in a contrasting style."""
    track, outage = _lines(result)
    if len(track) < 2:
        raise _wsnav.InputError("to_kml: fewer than two estimates with a position")
    ET.register_namespace("", KML_NAMESPACE)
    q = lambda tag: f"{{{KML_NAMESPACE}}}{tag}"  # noqa: E731
    kml = ET.Element(q("kml"))
    doc = ET.SubElement(kml, q("Document"))
    ET.SubElement(doc, q("name")).text = f"wsnav {result.filter}"
    for style_id, color in (("track", "ffff7f00"), ("gnss_outage", "ff0000ff")):  # aabbggrr
        style = ET.SubElement(doc, q("Style"), id=style_id)
        line = ET.SubElement(style, q("LineStyle"))
        ET.SubElement(line, q("color")).text = color
        ET.SubElement(line, q("width")).text = "3"

    def placemark(name: str, description: str, style: str, coords: List[List[float]]) -> None:
        pm = ET.SubElement(doc, q("Placemark"))
        ET.SubElement(pm, q("name")).text = name
        ET.SubElement(pm, q("description")).text = description
        ET.SubElement(pm, q("styleUrl")).text = f"#{style}"
        ls = ET.SubElement(pm, q("LineString"))
        ET.SubElement(ls, q("tessellate")).text = "1"
        ET.SubElement(ls, q("altitudeMode")).text = "clampToGround"
        ET.SubElement(ls, q("coordinates")).text = " ".join(f"{lon!r},{lat!r},0" for lon, lat in coords)

    placemark(f"{result.filter} track", f"{len(track)} estimates", "track", track)
    if outage is not None:
        m = _metrics(result)
        what = f"GNSS removed; error at its end {m['position_error_m']:.2f} m" if "position_error_m" in m else "GNSS removed"
        placemark("GNSS outage", what, "gnss_outage", outage)
    ET.ElementTree(kml).write(os.fsdecode(path), encoding="UTF-8", xml_declaration=True)
