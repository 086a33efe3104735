"""Issue 10, export: the CLI's CSV byte for byte, GeoJSON and KML 2.2 read back by real parsers."""

from __future__ import annotations

import json
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import wsnav
import wsnav.export

from conftest import DATA

KML = "{http://www.opengis.net/kml/2.2}"


@pytest.mark.parametrize("filter_name", ["wheelspeed", "gyro"])
def test_to_csv_is_the_cli_csv_byte_for_byte(cli: pathlib.Path, tmp_path: pathlib.Path, filter_name: str) -> None:
    log = tmp_path / "garage.mcap"
    sim = subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", "3", "--duration", "40", "--out", str(log)],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    theirs = tmp_path / "cli.csv"
    proc = subprocess.run([str(cli), "run", str(log), "--filter", filter_name, "--gnss-outage", "20:-5", "--csv", str(theirs)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = wsnav.run(wsnav.read_mcap(log), filter=filter_name, gnss_outage_s=(20, -5), reference="gnss")
    ours = tmp_path / "python.csv"
    result.to_csv(ours)
    a, b = theirs.read_text().splitlines(), ours.read_text().splitlines()
    assert a[0] == b[0] and a[0].startswith("stamp_ns,time_utc,lat_deg,lon_deg,east_m,north_m")
    assert a[0].endswith(",origin_lat_deg,origin_lon_deg,origin_alt_m")
    assert len(a) == len(b) == len(result) + 1
    for i, (x, y) in enumerate(zip(a, b)):
        assert x == y, f"line {i + 1} differs:\n cli    {x}\n python {y}"


def test_to_csv_on_the_foreign_log_and_without_estimates(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    log = DATA / "ros2_foreign_zstd.mcap"
    theirs = tmp_path / "cli.csv"
    proc = subprocess.run([str(cli), "run", str(log), "--filter", "wheelspeed", "--csv", str(theirs)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    ours = tmp_path / "python.csv"
    wsnav.run(wsnav.read_mcap(log), filter="wheelspeed", reference="gnss").to_csv(ours)
    assert theirs.read_bytes() == ours.read_bytes()
    # No estimate (GNSS withheld over the whole drive): the header with an unknown origin, as
    # the CLI writes it, and a warning that says why.
    d = wsnav.simulate(duration_s=10)
    empty = tmp_path / "empty.csv"
    with pytest.warns(wsnav.WsnavWarning, match="no estimates: the GNSS outage .* covers the whole log"):
        r = wsnav.run(d, filter="wheelspeed", gnss_outage_s=(0, 100))
    assert len(r) == 0
    r.to_csv(empty)
    assert empty.read_text().splitlines() == [theirs.read_text().splitlines()[0]]  # the header alone


def test_to_geojson_is_a_linestring_with_the_outage_its_own_feature(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    r = wsnav.run(garage60, gnss_outage_s=(30, -5))
    path = tmp_path / "track.geojson"
    returned = r.to_geojson(path)
    doc = json.loads(path.read_text())
    assert doc == returned and doc["type"] == "FeatureCollection"
    track, outage = doc["features"]
    for f in (track, outage):
        assert f["type"] == "Feature" and f["geometry"]["type"] == "LineString"
        for lon, lat in f["geometry"]["coordinates"]:
            assert -180 <= lon <= 180 and -90 <= lat <= 90
    assert track["properties"]["part"] == "track" and len(track["geometry"]["coordinates"]) == np.isfinite(r.lat_deg).sum()
    # RFC 7946 order: [lon, lat].
    i = int(np.flatnonzero(np.isfinite(r.lat_deg))[0])
    assert track["geometry"]["coordinates"][0] == [r.lon_deg[i], r.lat_deg[i]]
    p = outage["properties"]
    assert p["part"] == "gnss_outage" and (p["start_ns"], p["end_ns"]) == r.outage_ns
    assert r.metrics is not None and p["position_error_m"] == pytest.approx(r.metrics["position_error_m"])
    inside = (r.stamp_ns >= p["start_ns"]) & (r.stamp_ns <= p["end_ns"])
    assert len(outage["geometry"]["coordinates"]) == inside.sum() > 100
    # Without an outage: one feature.
    assert len(wsnav.run(garage60).to_geojson(tmp_path / "plain.geojson")["features"]) == 1


def test_to_kml_is_kml_2_2(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    r = wsnav.run(garage60, filter="gyro", gnss_outage_s=(30, -5))
    path = tmp_path / "track.kml"
    r.to_kml(path)
    assert path.read_text(encoding="utf-8").startswith("<?xml version='1.0' encoding='UTF-8'?>")
    root = ET.parse(path).getroot()
    assert root.tag == f"{KML}kml"
    (doc,) = list(root)
    assert doc.tag == f"{KML}Document"
    children = [c.tag.replace(KML, "") for c in doc]
    # KML 2.2 order within a Document: name, then styles, then the features.
    assert children == ["name", "Style", "Style", "Placemark", "Placemark"]
    styles = {s.get("id") for s in doc.findall(f"{KML}Style")}
    assert styles == {"track", "gnss_outage"}
    for s in doc.findall(f"{KML}Style"):
        color = s.findtext(f"{KML}LineStyle/{KML}color")
        assert color is not None and len(color) == 8 and int(color, 16) >= 0
    placemarks = doc.findall(f"{KML}Placemark")
    for pm in placemarks:
        assert [c.tag.replace(KML, "") for c in pm] == ["name", "description", "styleUrl", "LineString"]
        assert pm.findtext(f"{KML}styleUrl", "").lstrip("#") in styles
        ls = pm.find(f"{KML}LineString")
        assert ls is not None and [c.tag.replace(KML, "") for c in ls] == ["tessellate", "altitudeMode", "coordinates"]
    coords = [t.split(",") for t in placemarks[0].findtext(f"{KML}LineString/{KML}coordinates", "").split()]
    assert all(len(c) == 3 for c in coords) and len(coords) == np.isfinite(r.lat_deg).sum()
    lon, lat = np.array([[float(c[0]), float(c[1])] for c in coords]).T
    ok = np.isfinite(r.lat_deg)
    np.testing.assert_array_equal(lon, r.lon_deg[ok])
    np.testing.assert_array_equal(lat, r.lat_deg[ok])
    assert placemarks[1].findtext(f"{KML}name") == "GNSS outage"
    assert "error at its end" in placemarks[1].findtext(f"{KML}description", "")
