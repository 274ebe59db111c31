"""Pictures, plots and the HTML page: not blank, self-contained."""

from __future__ import annotations

import html
import io
import os
import re

import matplotlib.image as mpimg
import numpy as np
import pytest

from fixverify import plan
from fixverify.geometry.mesh import load_part
from fixverify.report.page import write_html
from fixverify.report.pictures import choose_views, plot_trace, render_plan
from fixverify.sim.verify import verify

from ..conftest import ROOT, SCENES

#: one worker runs this module, so that its module fixture (the bracket's plan) is made once
pytestmark = pytest.mark.xdist_group(__name__)


@pytest.fixture(scope="module")
def bracket_plan():
    part = load_part(f"{SCENES}/bracket.stl")
    return part, plan(part, max_visits=2000)


def _pixels(data: bytes) -> np.ndarray:
    return mpimg.imread(io.BytesIO(data), format="png")[..., :3]


def test_views_cover_every_fixture(bracket_plan):
    _, p = bracket_plan
    views = choose_views(p.normals)
    assert np.all(((-p.normals) @ views.T > 0.35).any(axis=1))


@pytest.mark.parametrize("backend", ["auto", "matplotlib"])
def test_render_is_not_blank(bracket_plan, tmp_path, backend):
    part, p = bracket_plan
    out = tmp_path / "fix.png"
    data, used = render_plan(p, str(out), part=part, backend=backend)
    assert out.read_bytes() == data
    img = _pixels(data)
    background = img[0, 0]
    differs = np.any(np.abs(img - background) > 0.05, axis=-1)
    assert differs.mean() > 0.05, used  # the part covers a real share of the picture
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.35) & (img[..., 2] < 0.35)
    assert red.sum() > 50, used  # the fixtures are drawn
    if backend == "matplotlib":
        assert used == "matplotlib"


def test_plot_is_not_blank(bracket_plan, tmp_path):
    _, p = bracket_plan
    img = _pixels(plot_trace(p, str(tmp_path / "t.png")))
    assert np.any(np.abs(img - img[0, 0]) > 0.1, axis=-1).mean() > 0.01


def test_html_is_self_contained(bracket_plan, tmp_path):
    part, p = bracket_plan
    r = verify(p, part=part, trials=2)
    path = tmp_path / "r.html"
    write_html(str(path), p, r, part)
    text = path.read_text()
    assert "data:image/png;base64," in text and r.verdict.name in text
    # the page's own HTML, without its embedded script, pictures and scene (the browser
    # test, test_page_browser.py, shows that no request leaves the page)
    body = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", text)
    body = re.sub(r"<script>.*?</script>", "", body, flags=re.S)
    assert not re.search(r"(https?:)?//[a-z]", body)
    assert not re.search(r"<(script|link|iframe)[ >]", body)
    assert not re.search(r"<script [^>]*src=|<link ", text)  # nothing loaded from outside
    # every check with its status and line, the contacts by the names the pictures use
    # (roles as conditioning chose them), settings with units, no absolute path
    for c in r.checks:
        assert f"<td>{c.name}</td>" in body and html.escape(c.line) in body
    for k in range(len(p.contacts)):
        assert f"<tr><td>c{k + 1}</td>" in body
    assert "locator (chosen)" in body and "clamp (chosen)" in body
    assert "<td>part mass m</td>" in body and "<td>kg</td>" in body
    assert "{'" not in body  # no raw Python dict
    rel = os.path.relpath(part.source["path"], tmp_path)
    assert f"<h1>fixverify: {rel}</h1>" in body and "<title>fixverify: bracket.stl</title>" in body


def test_the_scene_of_the_3d_view_names_its_nodes_as_the_table(bracket_plan):
    # the GLB the page embeds: node "part" and c1..c7, pins in their roles' colours
    import trimesh

    from fixverify.report.page import contact_roles, scene_glb

    part, p = bracket_plan
    r = verify(p, part=part, trials=1)
    names = [f"c{k + 1}" for k in range(7)]
    roles = contact_roles(p, r.as_dict())
    scene = trimesh.load(io.BytesIO(scene_glb(part, p, names, roles)), file_type="glb")
    assert set(scene.graph.nodes_geometry) == {"part", *names}
    body = scene.geometry["part"]
    assert len(body.faces) == part.triangle_count
    assert np.allclose(body.vertices, part.vertices - part.center_mass, atol=1e-6)
    for k, n in enumerate(names):
        pin = scene.geometry[n]
        # the pin starts at its contact and runs out along the outward normal
        axis = pin.vertices - (p.points[k] - part.center_mass)
        assert np.all(axis @ p.normals[k] <= 1e-6)
        red = pin.visual.material.baseColorFactor[1] < 100
        assert red == roles[k].startswith("locator")


def test_every_fixture_is_visible_in_the_picture(bracket_plan):
    # independent of the view choice: MuJoCo's segmentation rendering of the chosen views
    from fixverify.report.pictures import _render_mujoco, visible_fixtures

    part, p = bracket_plan
    assert visible_fixtures(p, part=part) == set(range(7))
    # and the check can fail: some camera on the far side of the part from a fixture
    # (along its inward normal) does not see every fixture
    fewest = 7
    for n in p.normals:
        (seg,) = _render_mujoco(part, p, n[None, :], 320, 240, segmentation=True)
        fewest = min(fewest, len({k for k in range(7) if (seg == 1 + k).sum() >= 25}))
    assert fewest < 7


def test_views_look_from_where_they_say():
    # a view direction points from the part towards the camera: MuJoCo's camera must
    # look along minus it (a sign slip once put every camera on the mirror side)
    from fixverify.report.pictures import _render_mujoco

    part = load_part(f"{SCENES}/bracket.stl")
    p = plan(part, max_visits=400, kicks=0)
    views = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0.6, 0.8]])
    cams = []
    _render_mujoco(part, p, views, 160, 120, segmentation=True, cameras=cams)
    for v, cam in zip(views, cams):
        np.testing.assert_allclose(cam.forward, -v, atol=1e-9)


def test_fixture_names_sit_on_their_pins(bracket_plan):
    # the projection that places the names matches where MuJoCo drew each pin: every pixel
    # MuJoCo drew of a pin (segmentation) lies within the pin's drawn radius (projected) of
    # its projected axis, and its visible pixels reach within a few pixels of that axis;
    # whether the part hides the pin's middle or its end does not matter
    from fixverify.report.pictures import _pin_geometry, _render_mujoco

    part, p = bracket_plan
    views = np.array([[1.0, 0, 0], [0, 0.6, 0.8], [-0.6, -0.8, 0]])
    cams = []
    segs = _render_mujoco(part, p, views, 640, 480, segmentation=True, cameras=cams)
    _, drawn, length = _pin_geometry(part, p)
    checked = 0
    for seg, cam, v in zip(segs, cams, views):
        tip = cam.project(p.points - part.center_mass)
        end = cam.project(p.points - p.normals * length - part.center_mass)
        side = np.cross(v, [0.0, 0.0, 1.0]) if abs(v[2]) < 0.9 else np.array([1.0, 0, 0])
        side /= np.linalg.norm(side)
        for k in range(7):
            rows, cols = np.nonzero(seg == 1 + k)
            if len(rows) < 150:  # a sliver: too few pixels to judge
                continue
            a, b = tip[k, :2], end[k, :2]
            px = np.stack([cols, rows], axis=1).astype(float)
            s = np.clip((px - a) @ (b - a) / max((b - a) @ (b - a), 1e-12), 0.0, 1.0)
            off = np.linalg.norm(px - (a + s[:, None] * (b - a)), axis=1)
            mid = p.points[k] - p.normals[k] * length / 2 - part.center_mass
            radius_px = np.linalg.norm(cam.project(mid + side * drawn[k])[:2] - cam.project(mid)[:2])
            assert np.percentile(off, 95) < radius_px + 2.0, (k, np.percentile(off, 95), radius_px)
            assert off.min() < 2.0, (k, off.min())
            checked += 1
    assert checked >= 6


def test_picture_shows_every_fixture_on_a_housing():
    # housing.step hid a fixture in every view before the views were chosen from
    # MuJoCo's own renders
    from fixverify.report.pictures import draw_plan

    part = load_part(os.path.join(ROOT, "tests", "data", "corpus", "housing.step"))
    p = plan(part)
    pic = draw_plan(p, part=part, verdict="PASS")
    if pic.backend == "matplotlib":
        pytest.skip("no GL context here")
    assert pic.hidden == () and 2 <= len(pic.views) <= 4
    cols = {2: 2, 3: 3, 4: 2}[len(pic.views)]  # no empty tile
    assert _pixels(pic.png).shape[1] == 640 * cols


def test_a_designers_fixture_keeps_its_names_on_the_page(tmp_path):
    # fixverify verify --fixture F --html: the file's names and roles in the table, the
    # 3-D view's scene and buttons; no search section (nothing was searched)
    import json

    from fixverify.cli import main

    page = tmp_path / "f.html"
    code = main(["verify", "--fixture", f"{SCENES}/block_fixture.toml", "--trials", "2",
                 "--html", str(page), "-o", str(tmp_path / "r.json")])
    assert code == 0
    text = page.read_text()
    names = ["A1", "A2", "A3", "B1", "B2", "C1", "K1"]
    for n, role in zip(names, ["locator"] * 6 + ["clamp"]):
        assert f"<tr><td>{n}</td><td>{role}</td>" in text
    meta = json.loads(re.search(r'"fv-view"\), "[^"]+", (\{.*\})\);</script>', text).group(1))
    assert [c["name"] for c in meta["contacts"]] == names
    assert [c["role"] for c in meta["contacts"]] == ["locator"] * 6 + ["clamp"]
    assert json.loads((tmp_path / "r.json").read_text())["contacts"]["names"] == names
    assert "<h2>Search</h2>" not in text and "block_fixture.toml" in text
