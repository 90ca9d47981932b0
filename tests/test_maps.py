"""Harbour maps: the bundled Trondheim conversion, the loaders and their validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import shared_path
from planner_service import DEFAULT_MAP
from planner_service.maps import PIREN_ORIGIN, from_geojson, load_map, map_to_json, save_map
from sim.errors import InputError

GEOJSON = ("external", "maps", "trondheim_harbour_polygons_psbmpc.geojson")


def test_bundled_map_round_trips(harbour, tmp_path):
    out = tmp_path / "again.json"
    save_map(harbour, out)
    again = load_map(out)
    assert again == harbour  # name, frame, origin and every polygon's id, kind and vertices
    assert map_to_json(again) == map_to_json(harbour)


def test_bundled_map_is_the_conversion_of_the_shared_geojson(harbour):
    doc = json.loads(shared_path(*GEOJSON).read_text())
    fresh = from_geojson(doc, "x", PIREN_ORIGIN, crop=harbour.provenance["crop_n_n_e_e_m"], name="trondheim")
    assert [p.id for p in fresh.polygons] == [p.id for p in harbour.polygons]
    for a, b in zip(fresh.polygons, harbour.polygons):
        np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)


def test_map_frame_and_extent(harbour):
    info = harbour.info()
    assert info["frame"] == "piren"
    assert (info["origin"]["lat"], info["origin"]["lon"]) == PIREN_ORIGIN
    ext = info["extent"]
    assert ext["north_min"] >= -1500 and ext["north_max"] <= 1500
    assert ext["east_min"] >= -1500 and ext["east_max"] <= 2500
    assert info["polygons"] > 40 and info["vertices"] > 5000


def test_open_water_and_quay_points(harbour):
    # open water in the Ravnkloa canal basin, between the pontoons
    assert harbour.polygon_at(-440.0, -320.0) is None
    assert harbour.polygon_at(-480.0, -300.0) is None
    # on the Ravnkloa quay (land polygon 26, just west of its straight quay edge)
    quay = harbour.polygon_at(-452.0, -368.0)
    assert quay is not None and quay.id == "26"


def test_geojson_loader_matches_tangent_plane(tmp_path):
    """GeoJSON lon/lat converts to the tangent plane at the origin (pymap3d geodetic2ned)."""
    import pymap3d

    lat0, lon0 = PIREN_ORIGIN
    n_e = [(-100.0, -50.0), (-100.0, 50.0), (80.0, 40.0)]
    ring = [list(pymap3d.ned2geodetic(n, e, 0.0, lat0, lon0, 0.0)[1::-1]) for n, e in n_e]
    doc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"index": 7},
                "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]},
            }
        ],
    }
    path = tmp_path / "tri.geojson"
    path.write_text(json.dumps(doc))
    m = load_map(path)
    np.testing.assert_allclose(m.polygons[0].vertices, n_e, atol=1e-3)  # order kept, tangent plane
    assert m.polygons[0].id == "7"


def _write_map(tmp_path, polygons):
    doc = {"name": "t", "frame": {"name": "ned", "origin": {"lat": 63.4, "lon": 10.4}}, "polygons": polygons}
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    "vertices, reason",
    [
        ([[0, 0], [1, 0]], "needs at least 3"),
        ([[0, 0], [1, 0], [float("nan"), 1]], "NaN or inf"),
        ([[0, 0], [2, 2], [0, 2], [2, 0]], "invalid geometry"),
        ([[0, 0], [1, 1], [2, 2]], "invalid geometry|zero area"),
    ],
)
def test_invalid_polygons_name_the_polygon(tmp_path, run_cli, vertices, reason):
    path = _write_map(
        tmp_path, [{"id": "ok", "vertices": [[0, 0], [0, 5], [5, 5]]}, {"id": "pier-7", "vertices": vertices}]
    )
    with pytest.raises(InputError, match=f"polygon pier-7: .*({reason})"):
        load_map(path)
    code, out, err = run_cli("map", "info", path)
    assert code == 2
    assert "pier-7" in err and len(err.strip().splitlines()) == 1


def test_duplicated_closing_vertex_is_accepted(tmp_path):
    path = _write_map(tmp_path, [{"id": "a", "vertices": [[0, 0], [0, 5], [5, 5], [0, 0]]}])
    assert len(load_map(path).polygons[0].vertices) == 3


def test_map_info_json(run_cli):
    code, out, err = run_cli("map", "info", DEFAULT_MAP, "--json")
    assert code == 0
    info = json.loads(out)
    assert info["polygons"] == len(load_map(DEFAULT_MAP).polygons)
    assert info["land_area_m2"] > 1e6


def test_map_show_writes_png(run_cli, tmp_path):
    out = tmp_path / "map.png"
    code, _, err = run_cli("map", "show", DEFAULT_MAP, "-o", out, "--around=-460,-330", "--radius", "80")
    assert code == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_map_import_cli(run_cli, tmp_path):
    src = shared_path(*GEOJSON)
    out = tmp_path / "crop.json"
    code, _, err = run_cli("map", "import", src, "-o", out, "--crop=-600,-300,-500,-200")
    assert code == 0, err
    m = load_map(out)
    allv = np.concatenate([p.vertices for p in m.polygons])
    assert allv[:, 0].min() >= -600 - 1e-6 and allv[:, 1].max() <= -200 + 1e-6
    assert m.provenance["source_sha256"]
