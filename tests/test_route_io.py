"""Custom routes: CSV/GeoJSON import and clear errors for broken files."""

import json

import numpy as np
import pytest

from auvsim.errors import RouteError
from auvsim.route_io import geodetic_to_enu, load_route_file


def _csv(tmp_path, text, name="r.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_local_csv_with_burial(tmp_path):
    x = np.linspace(0, 50, 26)
    rows = "\n".join(f"{a},{np.sin(a / 10):.4f}" for a in x)
    r = load_route_file(
        _csv(tmp_path, "x,y\n" + rows), burial_intervals_m=[[10, 20]], depth_m=100, initial_uncertainty_m=10
    )
    assert r.length_m == pytest.approx(np.sum(np.hypot(np.diff(x), np.diff(np.sin(x / 10)))), rel=1e-3)
    assert r.buried_fraction == pytest.approx(10 / r.length_m)
    assert np.max(np.diff(r.arc_m)) <= 0.1


def test_wgs84_csv_matches_local_distances(tmp_path):
    # 0.001 deg of latitude is ~110.6 m at 50 deg N.
    p = _csv(tmp_path, "lon,lat,depth\n-4.1,50.300,15\n-4.1,50.301,15\n-4.1,50.302,16\n")
    r = load_route_file(p, depth_m=15)
    assert r.length_m == pytest.approx(2 * 111.2, rel=0.01)
    enu = geodetic_to_enu(np.array([0.001]), np.array([0.0]), np.array([0.0]), (0.0, 0.0, 0.0))
    assert enu[0, 0] == pytest.approx(111.32, rel=1e-3)


def test_geojson_linestring(tmp_path):
    doc = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [[-4.1, 50.3], [-4.099, 50.3], [-4.098, 50.3005]]},
    }
    p = tmp_path / "r.geojson"
    p.write_text(json.dumps(doc))
    r = load_route_file(p)
    assert r.length_m > 100


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty route file"),
        ("x,y\n1,2\n", "1 point(s)"),
        ("x,y\n0,0\n1,nan\n2,0\n", "not finite"),
        ("x,y\n0,0\n1,0\n1,0\n2,0\n", "duplicates"),
        ("a,b\n0,0\n1,0\n", "columns a,b not understood"),
        ("x,y\n0,0\n1,0,3\n", "line 3 has 3 values"),
        ("x,y\n0,0\n10,0\n10,10\n5,-5\n", "crosses itself"),
        ("x,y\n0,0\n50,0\n50,1\n20,2\n", "turns back"),
    ],
)
def test_broken_csv_routes(tmp_path, text, fragment):
    with pytest.raises(RouteError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        load_route_file(_csv(tmp_path, text))


def test_unknown_crs_and_bad_geometry(tmp_path):
    doc = {
        "type": "LineString",
        "coordinates": [[0, 0], [1, 1]],
        "crs": {"type": "name", "properties": {"name": "EPSG:32630"}},
    }
    p = tmp_path / "utm.geojson"
    p.write_text(json.dumps(doc))
    with pytest.raises(RouteError, match="crs 'EPSG:32630' not supported"):
        load_route_file(p)
    p.write_text(json.dumps({"type": "Point", "coordinates": [0, 0]}))
    with pytest.raises(RouteError, match="expected a LineString"):
        load_route_file(p)
    p.write_text("{not json")
    with pytest.raises(RouteError, match="not valid JSON"):
        load_route_file(p)


def test_burial_past_end_and_unknown_format(tmp_path):
    p = _csv(tmp_path, "x,y\n0,0\n10,0\n")
    with pytest.raises(RouteError, match="past the route length"):
        load_route_file(p, burial_intervals_m=[[5, 20]])
    with pytest.raises(RouteError, match="unknown format"):
        load_route_file(_csv(tmp_path, "x", name="r.kml"))
