"""Custom routes: CSV/GeoJSON import and clear errors for broken files."""

import json

import numpy as np
import pytest

from auvsim.errors import RouteError
from auvsim.routes.io import load_route_file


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
        ("x,y\n0,0\n0.001,0\n", "the route is 0.001 m long; a route must be at least 5 m"),
        ("x,y\n0,0\n1e30,0\n", "point 1 lies 1e.30 m from the origin"),
        ("x,y\n0,0\n150000,0\n", "the route is 150.0 km long; this simulator takes routes up to 120 km"),
        ("x,y,z\n0,0,0\n10,0,-1e5\n", "beyond the deepest ocean"),
        ("lon,lat\n0,0\n90,0\n", "km long"),
    ],
)
def test_broken_csv_routes(tmp_path, text, fragment):
    with pytest.raises(RouteError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        load_route_file(_csv(tmp_path, text))


def test_unknown_crs_and_bad_geometry(tmp_path):
    doc = {
        "type": "LineString",
        "coordinates": [[0, 0], [1, 1]],
        "crs": {"type": "name", "properties": {"name": "EPSG:999999"}},
    }
    p = tmp_path / "utm.geojson"
    p.write_text(json.dumps(doc))
    with pytest.raises(RouteError, match="crs = 'EPSG:999999': not a coordinate reference system PROJ knows"):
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


@pytest.mark.parametrize(
    "encode",
    [
        lambda t: t.encode(),
        lambda t: t.replace("\n", "\r\n").encode(),
        lambda t: b"\xef\xbb\xbf" + t.replace("\n", "\r\n").encode(),  # a spreadsheet's "CSV UTF-8"
        lambda t: t.replace("\n", "\r").encode(),
    ],
    ids=["lf", "crlf", "bom-crlf", "cr"],
)
def test_bom_and_line_endings_are_accepted(tmp_path, encode):
    text = "x,y\n0,0\n20,1\n40,0\n"
    p = tmp_path / "r.csv"
    p.write_bytes(encode(text))
    r = load_route_file(p)
    assert r.length_m == pytest.approx(2 * np.hypot(20, 1), rel=1e-3)


def test_geojson_with_bom_is_accepted(tmp_path):
    doc = {"type": "LineString", "coordinates": [[-4.1, 50.3], [-4.099, 50.3]]}
    p = tmp_path / "r.geojson"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(doc).encode())
    assert load_route_file(p).length_m > 50


def test_self_crossing_check_matches_all_pairs_on_random_walks():
    """The k-d tree pruned check finds the same first crossing as testing every pair of segments."""
    from auvsim.routes.io import _first_crossing, _segments_cross

    def every_pair(xy):
        a, b = xy[:-1], xy[1:]
        for i in range(len(a)):
            j = np.arange(i + 2, len(a))
            hit = _segments_cross(a[i], b[i], a[j], b[j]) if len(j) else np.zeros(0, bool)
            if hit.any():
                return i, int(j[hit][0])
        return None

    rng = np.random.default_rng(5)
    found = 0
    for _ in range(200):
        xy = np.cumsum(rng.normal(size=(rng.integers(3, 40), 2)) * rng.uniform(0.1, 5), axis=0)
        want = every_pair(xy)
        found += want is not None
        assert _first_crossing(xy) == want
    assert 20 < found < 200  # both outcomes exercised
    # Dense files with a few long segments: the long ones are cut into pieces before the k-d tree.
    for seed in range(6):
        r = np.random.default_rng(seed)
        x = np.cumsum(r.uniform(0.05, 0.15, 1500))
        y = np.sin(x / 3.0)
        xy = np.column_stack([x, y])
        k = int(r.integers(200, 1300))
        xy[k] = [x[k - int(r.integers(5, 150))], r.choice([-1, 1]) * r.uniform(1.5, 6.0)]  # one long jump back
        assert _first_crossing(xy) == every_pair(xy)


def test_self_crossing_check_of_a_dense_file_with_one_long_segment():
    """300k points at 0.1 m (1e6 take ~2.5 s here); one 40 m segment no longer makes every point a neighbour."""
    from auvsim.routes.io import _first_crossing

    x = np.linspace(0.0, 30000.0, 300_000)
    xy = np.column_stack([x, 6.0 * np.sin(x / 60.0)])
    assert _first_crossing(xy) is None
    xy[150000] = [x[149990], 20.0]
    xy[150001] = [x[149990] + 0.05, -20.0]
    i, k = _first_crossing(xy)
    assert 149980 <= i < k <= 150001


def test_coordinate_range_checks_each_axis_and_burial_overlap(tmp_path):
    with pytest.raises(RouteError, match="longitude/latitude out of range"):
        load_route_file(_csv(tmp_path, "lon,lat\n0,91\n0,90.5\n"))
    with pytest.raises(RouteError, match="longitude/latitude out of range"):
        load_route_file(_csv(tmp_path, "lon,lat\n181,0\n180.5,0\n"))
    p = _csv(tmp_path, "x,y\n0,0\n30,0\n")
    with pytest.raises(RouteError, match="intervals overlap"):
        load_route_file(p, burial_intervals_m=[[1, 5], [4, 8]])
    r = load_route_file(p, burial_intervals_m=[[5, 8], [1, 5]])  # touching, given out of order
    assert r.buried_intervals_m.tolist() == [[1, 5], [5, 8]]
    with pytest.raises(RouteError, match="points 1 and 2 are duplicates"):
        load_route_file(_csv(tmp_path, "x,y\n0,0\n10,0\n10,0\n"))


def test_small_wiggle_back_along_the_axis_is_tolerated(tmp_path):
    """Turning back by less than 2 % of the along extent (survey noise) is accepted; more is refused."""
    ok = "x,y\n0,0\n100,0\n99,1\n200,1\n"  # 1 m back over ~200 m
    assert load_route_file(_csv(tmp_path, ok)).length_m > 200
    with pytest.raises(RouteError, match="turns back"):
        load_route_file(_csv(tmp_path, "x,y\n0,0\n100,0\n94,1\n200,1\n"))  # 6 m back, over 2 % of 200 m


@pytest.mark.parametrize(
    "setting",
    [
        "route.crs=EPSG:32630",
        "route.burial_intervals_m=[[10, 20]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=5",
    ],
)
def test_custom_route_knobs_without_a_route_file_are_refused(capsys, setting):
    # A reference path ignores them: without the error the default path would run as if it were the user's route.
    from auvsim.cli import main

    for cmd in (["routes"], ["run", "--no-progress"]):
        assert main([*cmd, "--set", setting]) == 2
        err = capsys.readouterr().err.strip()
        name = setting.split("=")[0]
        assert f"{name} = " in err and "route.file" in err and len(err.splitlines()) == 1


def test_custom_route_knobs_apply_with_a_route_file(tmp_path):
    from auvsim.config import load_config
    from auvsim.routes.io import route_from_config

    p = tmp_path / "r.csv"
    p.write_text("x,y\n0,0\n40,0\n")
    cfg = load_config(None, [f"route.file={p}", "route.depth_m=15", "route.burial_intervals_m=[[10, 20]]"])
    route = route_from_config(cfg.route)
    assert route.depth_m == 15
    assert route_from_config(load_config(None, ["route.path=1"]).route).path_id == 1
