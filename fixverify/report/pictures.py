"""Pictures and pages: the fixture picture, the Q-trace plot, the self-contained HTML report.

The picture is rendered headless with MuJoCo's renderer (``MUJOCO_GL=egl`` works on a
CPU-only machine through Mesa); where no GL context can be made it falls back to
matplotlib, and says which was used. Views are chosen so that every fixture faces at least
one camera (a greedy cover over 26 directions).
"""

from __future__ import annotations

import base64
import html
import io
import os

import numpy as np

from ..atomic import write_atomic
from ..geometry.mesh import Part

__all__ = ["plot_trace", "render_plan", "write_html"]

_VIEW_DIRS = np.array(
    [d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)], dtype=float
) - 1.0
_VIEW_DIRS /= np.linalg.norm(_VIEW_DIRS, axis=1, keepdims=True)
#: a fixture is seen from a view when its outward normal faces the camera this much
_FACING = 0.35


def choose_views(normals: np.ndarray, most: int = 4, part: Part | None = None,
                 points: np.ndarray | None = None) -> np.ndarray:
    """Camera directions (unit, from the part towards the camera) covering every fixture.

    A fixture is seen from a view when its outward normal faces the camera and, when the
    part and the contact points are given, the ray from just outside the contact towards
    the camera does not hit the part (a non-convex part can hide a fixture it faces).

    Parameters
    ----------
    normals : (k, 3) float, inward unit normals of the contacts
    part : Part, optional
    points : (k, 3) float, optional, the contact points
    """
    outward = -np.asarray(normals, dtype=float)
    seen = outward @ _VIEW_DIRS.T > _FACING  # (k, 26)
    if part is not None and points is not None:
        seen &= ~_occluded(part, np.asarray(points, dtype=float), outward)
    left = np.ones(len(outward), bool)
    views = []
    while left.any() and len(views) < most:
        gain = seen[left].sum(axis=0)
        j = int(np.argmax(gain))
        if gain[j] == 0:
            break
        views.append(_VIEW_DIRS[j])
        left &= ~seen[:, j]
    if not views:
        views.append(_VIEW_DIRS[0])
    return np.array(views)


def _occluded(part: Part, points: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """(k, 26) bool: the part lies between contact k and a camera along view j.

    Moller-Trumbore, one ray at a time against all triangles (numpy): ~180 rays, so no
    spatial index is needed (trimesh's would need rtree).
    """
    tri = part.vertices[part.faces]
    v0 = tri[:, 0]
    e1 = tri[:, 1] - v0
    e2 = tri[:, 2] - v0
    eps = 1e-12 * part.size
    out = np.zeros((len(points), len(_VIEW_DIRS)), bool)
    for k, (p, n) in enumerate(zip(points, outward)):
        origin = p + n * 0.03 * part.size
        for j, d in enumerate(_VIEW_DIRS):
            h = np.cross(d, e2)
            a = np.einsum("ij,ij->i", e1, h)
            ok = np.abs(a) > eps
            f = np.zeros_like(a)
            f[ok] = 1.0 / a[ok]
            s = origin - v0
            u = f * np.einsum("ij,ij->i", s, h)
            q = np.cross(s, e1)
            v = f * (q @ d)
            t = f * np.einsum("ij,ij->i", e2, q)
            out[k, j] = bool(np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)))
    return out


def _png(rgb: np.ndarray) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, rgb, format="png")
    return buf.getvalue()


_GL_FAILED = []  # set once a GL context could not be made: never retry in this process


def _render_mujoco(part: Part, plan, views, width: int, height: int,
                   segmentation: bool = False) -> list[np.ndarray]:
    """RGB images (or, with ``segmentation``, per-pixel geom ids: -1 background,
    0 the part, 1..7 the fixture spheres, larger ids the push arrows) for each view."""
    import mujoco

    from ..sim.scene import _stl, _vec

    c = part.center_mass
    size = part.size
    r = 0.02 * size
    fx = []
    for k, (p, n) in enumerate(zip(plan.points, plan.normals)):
        tail = p - n * 0.12 * size
        fx.append(f'<geom name="f{k}" type="sphere" size="{r:.6g}" pos="{_vec(p - n * r - c)}" rgba="0.9 0.15 0.1 1"/>')
        fx.append(f'<geom type="capsule" size="{0.35 * r:.6g}" fromto="{_vec(tail - c)} {_vec(p - n * 2 * r - c)}" rgba="0.95 0.6 0.1 1"/>')
    xml = f"""<mujoco><visual><global offwidth="{width}" offheight="{height}"/>
<headlight ambient="0.25 0.25 0.25" diffuse="0.3 0.3 0.3"/></visual>
<asset><mesh name="part" file="part.stl"/></asset>
<worldbody>
<light directional="true" dir="-0.35 -0.55 -0.76" diffuse="0.55 0.55 0.55" castshadow="false"/>
<light directional="true" dir="0.6 0.3 0.74" diffuse="0.25 0.25 0.25" castshadow="false"/>
<geom type="mesh" mesh="part" rgba="0.62 0.68 0.78 1" contype="0" conaffinity="0"/>
{''.join(fx)}</worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml, {"part.stl": _stl(part.vertices - c, part.faces)})
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    images = []
    with mujoco.Renderer(m, height, width) as renderer:
        if segmentation:
            renderer.enable_segmentation_rendering()
        for v in views:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = 0.0
            cam.distance = 1.9 * size
            cam.azimuth = float(np.degrees(np.arctan2(v[1], v[0])))
            cam.elevation = float(-np.degrees(np.arcsin(np.clip(v[2], -1, 1))))
            renderer.update_scene(d, camera=cam)
            img = renderer.render().copy()
            if segmentation:
                geom = mujoco.mjtObj.mjOBJ_GEOM
                img = np.where(img[..., 1] == geom, img[..., 0], -1)
            images.append(img)
    return images


def visible_fixtures(plan, part: Part | None = None, width: int = 640,
                     height: int = 480, views: np.ndarray | None = None) -> set[int]:
    """Indices of the fixtures that own pixels in the picture's views (MuJoCo
    segmentation rendering: an independent check of the view choice)."""
    from ..planning.files import part_for_plan

    part = part_for_plan(plan, part)
    if views is None:
        views = choose_views(plan.normals, part=part, points=plan.points)
    seg = _render_mujoco(part, plan, views, width, height, segmentation=True)
    ids = set(np.unique(np.concatenate([s.ravel() for s in seg])).tolist())
    # geom ids: 0 is the part; fixture k is a sphere (1 + 2k) followed by its arrow
    return {k for k in range(len(plan.contacts)) if 1 + 2 * k in ids}


def _render_matplotlib(part: Part, plan, views, width: int, height: int) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    c = part.center_mass
    tri = part.vertices[part.faces] - c
    step = max(1, len(tri) // 40000)  # every triangle up to 40k: subsampling leaves holes
    images = []
    for v in views:
        fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
        ax = fig.add_subplot(projection="3d")
        light = np.clip(-part.normals[::step] @ v, 0.15, 1.0)
        poly = Poly3DCollection(tri[::step], facecolors=plt.cm.Blues(0.3 + 0.5 * light), linewidths=0)
        ax.add_collection3d(poly)
        p = plan.points - c
        n = plan.normals
        ax.scatter(*(p - n * 0.02 * part.size).T, color="red", s=40, depthshade=False)
        ax.quiver(*(p - n * 0.12 * part.size).T, *(n * 0.1 * part.size).T, color="orange")
        lim = 0.4 * part.size
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.view_init(elev=float(np.degrees(np.arcsin(v[2]))), azim=float(np.degrees(np.arctan2(v[1], v[0]))))
        ax.set_axis_off()
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    return images


def render_plan(plan, path: str | None = None, part: Part | None = None, backend: str = "auto",
                width: int = 640, height: int = 480,
                views: np.ndarray | None = None) -> tuple[bytes, str]:
    """Picture of the part with its seven fixtures and push directions.

    Returns (PNG bytes, backend used: "mujoco-egl" or "matplotlib"); writes ``path`` when
    given (atomically).
    """
    from ..planning.files import part_for_plan

    part = part_for_plan(plan, part)
    if views is None:
        views = choose_views(plan.normals, part=part, points=plan.points)
    images, used = None, backend
    if backend == "mujoco" or (backend == "auto" and not _GL_FAILED):
        try:
            images = _render_mujoco(part, plan, views, width, height)
            used = "mujoco-" + os.environ.get("MUJOCO_GL", "default")
        except Exception:  # no GL context on this machine: fall back
            _GL_FAILED.append(True)
            if backend == "mujoco":
                raise
            images = None
    if images is None:
        images = _render_matplotlib(part, plan, views, width, height)
        used = "matplotlib"
    cols = 2 if len(images) > 1 else 1
    rows = int(np.ceil(len(images) / cols))
    h, w = images[0].shape[:2]
    sheet = np.full((rows * h, cols * w, 3), 255, np.uint8)
    for i, im in enumerate(images):
        rr, cc = divmod(i, cols)
        sheet[rr * h:(rr + 1) * h, cc * w:(cc + 1) * w] = im[:h, :w]
    data = _png(sheet)
    if path:
        write_atomic(path, data)
    return data, used


def plot_trace(plan, path: str | None = None) -> bytes:
    """Q against visits (the paper's Fig. 6/8) with the 90 % point marked; PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = plan.search
    x = np.append(plan.trace_visit, s.visits)
    y = np.append(plan.trace_quality, plan.trace_quality[-1] if len(plan.trace_quality) else 0)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.step(x, y, where="post", color="C0", label=f"{s.mode} mode")
    if s.refine_passes:
        ax.axhline(plan.quality, color="C3", ls="--", lw=1,
                   label=f"after refinement: {plan.quality:.4g}")
    if s.visits_to_90pct:
        ax.axvline(s.visits_to_90pct, color="grey", ls=":", lw=1)
        ax.plot([s.visits_to_90pct], [0.9 * plan.quality], "o", color="C1",
                label=f"90 % of Q at visit {s.visits_to_90pct}")
    ax.set_xlabel("visited triangles")
    ax.set_ylabel("Q")
    ax.set_title(f"Q during the search (lam = {plan.lam:.4g}, seed {s.seed})")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    data = buf.getvalue()
    if path:
        write_atomic(path, data)
    return data


def write_html(path: str, plan, report, part: Part | None = None) -> None:
    """One self-contained page: plan, verdict, trials and both pictures (no network)."""
    picture, backend = render_plan(plan, part=part)
    trace = plot_trace(plan)
    rd = report.as_dict()
    e = html.escape

    def img(data):
        return f'<img alt="" src="data:image/png;base64,{base64.b64encode(data).decode()}">'

    rows = "".join(
        f"<tr><td>{i}</td><td>{c.triangle}</td><td>{' '.join(f'{v:+.4f}' for v in c.point)}</td>"
        f"<td>{' '.join(f'{v + 0.0:+.3f}' for v in c.normal)}</td></tr>"
        for i, c in enumerate(plan.contacts)
    )
    modes = ""
    for m in ("rigid", "capped"):
        if rd[m]:
            x = rd[m]
            modes += (f"<tr><td>{m}</td><td>{x['held']}/{x['trials']}</td>"
                      f"<td>{x['max_translation_fraction']:.2g} L</td><td>{x['max_rotation']:.2g} rad</td>"
                      f"<td>{x['drift_bound_fraction']:.2g} L</td><td>{x['max_fixture_force']:.3g} N</td></tr>")
    ctrl = "".join(f"<tr><td>{e(c['kind'])}</td><td>{'moved' if not c['held'] else 'HELD'}</td>"
                   f"<td>{c['max_translation']:.3g} m</td></tr>" for c in rd["controls"] + rd["threshold"])
    colour = "#1a7f37" if report.passed else "#cf222e"
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>fixverify report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;font-size:90%}}
img{{max-width:100%}}.v{{font-size:150%;color:{colour};font-weight:bold}}</style></head><body>
<h1>fixverify: {e(str(plan.mesh.get('path')))}</h1>
<p class="v">{e(rd['verdict'])}: {e(rd['reason_message'])}</p>
<p>Q = {plan.quality:.6g}, Q_capped = {plan.quality_capped:.6g}, Q from MuJoCo's contacts = {rd['quality_sim'] if rd['quality_sim'] is None else format(rd['quality_sim'], '.6g')};
lam = {plan.lam:.6g} ({e(plan.lam_option)}); {plan.mesh.get('triangles')} triangles;
search {e(plan.search.mode)}, seed {plan.search.seed}, {plan.search.visits} visits, {plan.search.changes} changes.</p>
{''.join(f'<p>note: {e(n)}</p>' for n in rd['notes'])}
<h2>Fixtures</h2>{img(picture)}<p>rendered with {e(backend)}</p>
<table><tr><th>#</th><th>triangle</th><th>point (m)</th><th>inward normal</th></tr>{rows}</table>
<h2>Trials</h2><table><tr><th>mode</th><th>held</th><th>max drift</th><th>max rotation</th><th>bound</th><th>max fixture force</th></tr>{modes}</table>
<table><tr><th>control / threshold</th><th>outcome</th><th>max translation</th></tr>{ctrl}</table>
<h2>Search</h2>{img(trace)}
<p>MuJoCo {e(rd['mujoco_version'])}; settings: {e(str({k: v for k, v in rd['settings'].items() if k != 'coacd'}))}</p>
</body></html>
"""
    write_atomic(path, page.encode("utf-8"))
