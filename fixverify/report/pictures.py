"""Pictures: the fixture picture and the Q-trace plot (the HTML page is :mod:`.page`).

The picture is rendered headless with MuJoCo's renderer (``MUJOCO_GL=egl`` works on a
CPU-only machine through Mesa); where no GL context can be made it falls back to
matplotlib, and says which was used. Views are chosen so that every fixture faces at least
one camera (a greedy cover over 26 directions).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass

import numpy as np

from ..atomic import write_atomic
from ..geometry.holes import distinct_pins
from ..geometry.mesh import Part

__all__ = ["Picture", "cover_views", "draw_plan", "plot_trace", "render_plan"]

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

    One ray a contact and view (~180 rays: :class:`~fixverify.geometry.mesh.RayCaster`).
    """
    from ..geometry.mesh import RayCaster

    rays = RayCaster(part)
    out = np.zeros((len(points), len(_VIEW_DIRS)), bool)
    for k, (p, n) in enumerate(zip(points, outward)):
        origin = p + n * 0.03 * part.size
        for j, d in enumerate(_VIEW_DIRS):
            out[k, j] = rays.first_hit(origin, d) < np.inf
    return out


def _png(rgb: np.ndarray) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, rgb, format="png")
    return buf.getvalue()


_GL_FAILED = []  # set once a GL context could not be made: never retry in this process

#: Pins are drawn at least this thick (fraction of the part's size) so that a thin pin
#: still shows at 640 px; the title then says they are drawn enlarged.
MIN_DRAWN_RADIUS = 0.006
#: Drawn pin length: at least this fraction of the part's size (the approach length, 4 r,
#: is too short to read on a small pin).
MIN_DRAWN_LENGTH = 0.07
#: A fixture is visible in a view when it owns at least this many pixels of the
#: segmentation image (at the picture's resolution; scaled for the small cover renders).
MIN_PIXELS = 25
#: Resolution of the renders that choose the views.
_COVER_SIZE = (200, 150)
_LOCATOR_RGBA = (0.85, 0.12, 0.08, 1.0)
_CLAMP_RGBA = (0.95, 0.55, 0.05, 1.0)
#: A built fixture's base plate and its supports (fixverify build).
_PLATE_RGBA = (0.55, 0.57, 0.6, 1.0)
_SUPPORT_RGBA = (0.72, 0.74, 0.78, 1.0)
#: A pin in a hole (round or diamond): a locator whatever its contacts' roles.
_HOLE_RGBA = (0.15, 0.4, 0.85, 1.0)


def pin_colour(plan, k: int, locators) -> tuple:
    """RGBA of fixture ``k``'s drawn pin: a pin in a hole's, a locator's or a clamp's."""
    holes = getattr(plan, "hole_of", ()) or ()
    if holes and holes[k] is not None:
        return _HOLE_RGBA
    return _LOCATOR_RGBA if k in locators else _CLAMP_RGBA
_PART_RGBA = (0.66, 0.71, 0.78, 1.0)
#: The picture's directional lights: (direction, diffuse grey level).
_LIGHTS = (((-0.35, -0.55, -0.76), 0.45), ((0.6, 0.3, 0.74), 0.3), ((0.1, 0.7, -0.3), 0.15))


def fixture_names(plan) -> list[str]:
    """Names of the fixtures: a designer's fixture's own (``plan.names``), else c1..ck, as a
    fixture file written from the plan calls them."""
    names = getattr(plan, "names", None)
    if names:
        return list(names)
    own = getattr(plan, "contact_names", None)
    return list(own) if own else [f"c{k + 1}" for k in range(len(plan.contacts))]


def part_of(plan, part: Part | None = None) -> Part:
    """The part a plan's contacts lie on (checked against the plan), or a designer's
    fixture's own part (``plan.part``: its contacts are snapped, not barycentres)."""
    from ..planning.files import part_for_plan

    own = getattr(plan, "part", None)
    return own if own is not None else part_for_plan(plan, part)


def _roles(plan) -> tuple[set[int], set[int]]:
    """(locators, clamps): a designer's fixture's own roles (its ``locators_and_clamps``),
    else the six best-conditioned contacts locate and the rest clamp."""
    from ..geometry.locating import choose_locators

    if hasattr(plan, "locators_and_clamps"):
        loc, clamps = plan.locators_and_clamps()
        return set(loc), set(clamps)
    k = len(plan.contacts)
    if k < 6:
        return set(range(k)), set()
    loc = set(choose_locators(plan.points, plan.normals, np.asarray(plan.reference_point),
                              plan.rho))
    return loc, set(range(k)) - loc


def _pin_geometry(part: Part, plan) -> tuple[np.ndarray, np.ndarray, float]:
    """(real radii (k,), drawn radii (k,), drawn length), metres."""
    real = plan.pin_radii
    drawn = np.maximum(real, MIN_DRAWN_RADIUS * part.size)
    return real, drawn, max(4.0 * float(drawn.max()), MIN_DRAWN_LENGTH * part.size)


def drawn_pins(part: Part, plan) -> tuple[np.ndarray, np.ndarray, list]:
    """(starts (k, 3), ends (k, 3), labels (k,)) of each fixture's drawn pin, metres, in the
    part's frame: a pin on a face from its contact out along its normal; the contacts of a
    pin in a hole (``plan.hole_of``) share its one pin, along the hole's axis from its end
    in the hole out of the entry, each contact a stretch of it, the pin labelled once with
    its locator's name (None for the other stretches)."""
    _, _, length = _pin_geometry(part, plan)
    starts = np.array(plan.points, dtype=np.float64).reshape(-1, 3)
    ends = starts - np.asarray(plan.normals) * length
    labels: list = list(fixture_names(plan))
    holes = getattr(plan, "hole_of", ()) or ()
    for hp in distinct_pins(holes):
        ks = [k for k, h in enumerate(holes) if h is hp]
        entry, out = np.asarray(hp.hole.entry), np.asarray(hp.hole.entry) - np.asarray(hp.hole.direction) * length
        cut = np.linspace(0.0, 1.0, len(ks) + 1)
        for j, k in enumerate(ks):
            starts[k] = hp.tip if j == 0 else entry + (out - entry) * cut[j]
            ends[k] = entry + (out - entry) * cut[j + 1]
            labels[k] = hp.name if j == len(ks) - 1 else None
    return starts, ends, labels


class _View:
    """A camera of the picture: MuJoCo's free camera, framed on the part, and its
    projection of world points to pixels (read back from the scene MuJoCo rendered)."""

    def __init__(self, direction, width: int, height: int, offset=(0.0, 0.0, 0.0)):
        self.direction = np.asarray(direction, dtype=float)
        self.width, self.height = width, height
        self.offset = np.asarray(offset, dtype=float)  # world position of the model's origin

    def camera(self, lookat, distance):
        import mujoco

        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat
        cam.distance = float(distance)
        v = self.direction  # from the part towards the camera: MuJoCo looks along -v
        cam.azimuth = float(np.degrees(np.arctan2(-v[1], -v[0])))
        cam.elevation = float(-np.degrees(np.arcsin(np.clip(v[2], -1, 1))))
        return cam

    def read(self, scene) -> None:
        import mujoco

        # the two stereo eyes sit ipd apart; a mono render uses their average
        g = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
        self.pos = np.array(g.pos, dtype=float)
        self.forward = np.array(g.forward, dtype=float)
        self.up = np.array(g.up, dtype=float)
        self.right = np.cross(self.forward, self.up)
        self.near = float(g.frustum_near)
        self.bottom, self.top = float(g.frustum_bottom), float(g.frustum_top)
        self.center = float(g.frustum_center)

    def project(self, points) -> np.ndarray:
        """(n, 2) pixel coordinates (column, row) of world points (n, 3)."""
        rel = np.atleast_2d(points) - self.pos
        depth = rel @ self.forward
        x = self.near * (rel @ self.right) / depth
        y = self.near * (rel @ self.up) / depth
        half_h = 0.5 * (self.top - self.bottom)
        half_w = half_h * self.width / self.height
        col = (x - (self.center - half_w)) / (2 * half_w) * self.width
        row = (1.0 - (y - self.bottom) / (self.top - self.bottom)) * self.height
        return np.stack([col, row], axis=1)

    def pixels_per_metre(self, at) -> float:
        """Image scale at the depth of the world point ``at``."""
        depth = float((np.asarray(at) - self.pos) @ self.forward)
        return self.near / depth / (self.top - self.bottom) * self.height


def _fit(points: np.ndarray, view: _View, fovy_deg: float, margin: float = 1.08):
    """(lookat, distance) framing ``points`` (n, 3) in the view (a little margin): centred
    on their extent across the view, far enough for the larger of its two spans."""
    v = view.direction
    up0 = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(-v, up0)
    right /= np.linalg.norm(right)
    up = np.cross(right, -v)
    x, y, z = points @ right, points @ up, points @ v
    cx, cy = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
    half_y = 0.5 * (y.max() - y.min())
    half_x = 0.5 * (x.max() - x.min())
    t = np.tan(np.radians(fovy_deg) / 2)
    aspect = view.width / view.height
    c = cx * right + cy * up
    front = float((z - c @ v).max())
    distance = front + margin * max(half_y / t, half_x / (t * aspect))
    return c, distance


def _picture_spec(part: Part, plan, width: int, height: int):
    """The picture's MuJoCo model (:mod:`fixverify.sim.model`, the scene's builder): the
    part as one mesh, each fixture a cylinder (locators red, clamps orange), a light
    background and soft lights; nothing collides."""
    import mujoco

    from ..sim.model import add_meshes, add_pin, new_spec

    spec = new_spec(offwidth=width, offheight=height)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.quality.shadowsize = 0
    sky = spec.add_texture()
    sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
    sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.rgb1, sky.rgb2 = [1.0, 1.0, 1.0], [0.86, 0.88, 0.91]
    sky.width = sky.height = 64
    for direction, diffuse in _LIGHTS:
        light = spec.worldbody.add_light()
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.dir = direction
        light.diffuse = [diffuse] * 3
        light.castshadow = False
    c = part.center_mass
    add_meshes(spec, spec.worldbody, [(part.vertices - c, part.faces)], "part",
               rgba=_PART_RGBA)
    _, r, _ = _pin_geometry(part, plan)
    loc, _ = _roles(plan)
    starts, ends, _ = drawn_pins(part, plan)
    for k, (a, b) in enumerate(zip(starts, ends)):
        add_pin(spec.worldbody, a - c, b - c, radius=r[k], shaft=f"f{k}",
                rgba=pin_colour(plan, k, loc), group=0)
    for piece in getattr(plan, "hardware", None) or ():  # a built fixture's plate and supports
        if piece.kind == "pin":
            continue  # drawn above, as the plan's pins
        g = spec.worldbody.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX if piece.shape == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = list(piece.half) if piece.shape == "box" else [piece.half[0], piece.half[2], 0.0]
        g.pos = list(np.asarray(piece.centre) - c)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, np.asarray(piece.axes, dtype=np.float64).reshape(-1))
        g.quat = q
        g.rgba = _PLATE_RGBA if piece.kind == "plate" else _SUPPORT_RGBA
        g.contype = g.conaffinity = 0
    return spec


def _render_mujoco(part: Part, plan, views, width: int, height: int,
                   segmentation: bool = False, cameras: list | None = None,
                   segmentation_out: list | None = None) -> list[np.ndarray]:
    """RGB images (or, with ``segmentation``, per-pixel geom ids: -1 background, 0 the
    part, 1 + k fixture k's pin) for each view direction; ``cameras`` receives each
    view's :class:`_View` (its projection), ``segmentation_out`` the segmentation of each
    RGB view too (one scene and camera for both)."""
    import mujoco

    m = _picture_spec(part, plan, width, height).compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    c = part.center_mass
    starts, pin_ends, _ = drawn_pins(part, plan)
    extra = [p.samples(max(p.half)) for p in getattr(plan, "hardware", None) or ()]
    ends = np.concatenate([part.vertices - c, starts - c, pin_ends - c] + [e - c for e in extra])
    geom = int(mujoco.mjtObj.mjOBJ_GEOM)  # an int: against the enum numpy compares pixel by pixel

    def seg(renderer):
        img = renderer.render()
        return np.where(img[..., 1] == geom, img[..., 0], -1)

    images = []
    with mujoco.Renderer(m, height, width) as renderer:
        if segmentation:
            renderer.enable_segmentation_rendering()
        for v in views:
            view = _View(v, width, height, offset=c)
            lookat, distance = _fit(ends, view, float(m.vis.global_.fovy))
            renderer.update_scene(d, camera=view.camera(lookat, distance))
            view.read(renderer.scene)
            images.append(seg(renderer) if segmentation else renderer.render().copy())
            if segmentation_out is not None and not segmentation:
                renderer.enable_segmentation_rendering()
                segmentation_out.append(seg(renderer))
                renderer.disable_segmentation_rendering()
            if cameras is not None:
                cameras.append(view)
    return images


def _pixel_counts(plan, seg: list) -> np.ndarray:
    """(k, views) pixels each fixture owns in each segmentation image."""
    return np.array([[int((s == 1 + i).sum()) for s in seg] for i in range(len(plan.contacts))])


def _by_pin(plan, seen: np.ndarray) -> np.ndarray:
    """(k, views) bool: ``seen`` with each pin in a hole seen wherever any stretch of it is
    (its contacts share one drawn pin, :func:`drawn_pins`)."""
    holes = getattr(plan, "hole_of", ()) or ()
    out = seen.copy()
    for k, h in enumerate(holes):
        if h is not None:
            out[k] = seen[[j for j, o in enumerate(holes) if o is h]].any(axis=0)
    return out


def _visibility(part: Part, plan, views, width: int, height: int) -> np.ndarray:
    """(k, views) pixel counts of each fixture in each view's segmentation render."""
    return _pixel_counts(plan, _render_mujoco(part, plan, views, width, height, segmentation=True))


def cover_views(plan, part: Part, most: int = 4, least: int = 2) -> np.ndarray:
    """View directions in which MuJoCo's own renders show every fixture: a greedy cover
    over 26 directions of what segmentation renders measure (so a pocket or a boss that
    hides a pin is seen, not guessed); ties go to views where the fixtures are larger,
    then to views from above. At least ``least`` views (one view of a 3-D part reads
    flat: the next shows the most fixtures from at least 90 deg away), at most ``most``,
    or 6 when ``most`` cannot cover every fixture. Fixtures no direction shows are left
    out (the picture's note names them)."""
    w, h = _COVER_SIZE
    need = max(4, MIN_PIXELS * (w * h) // (640 * 480))
    px = _visibility(part, plan, _VIEW_DIRS, w, h)
    seen = _by_pin(plan, px >= need)
    left = seen.any(axis=1)
    size = np.where(seen, px, 0)
    views: list[int] = []
    while len(views) < 6:
        if left.any():
            gain = seen[left].sum(axis=0)
            j = int(np.lexsort((_VIEW_DIRS[:, 2], size[left].sum(axis=0), gain))[-1])
            if gain[j] == 0:
                break
        elif len(views) < least:
            apart = np.all(_VIEW_DIRS @ _VIEW_DIRS[views].T <= 1e-9, axis=1)
            if not apart.any():
                break
            score = np.where(apart, seen.sum(axis=0), -1)
            j = int(np.lexsort((_VIEW_DIRS[:, 2], size.sum(axis=0), score))[-1])
        else:
            break
        views.append(j)
        left &= ~seen[:, j]
    views.sort(key=lambda j: -_VIEW_DIRS[j, 2])  # from above first, as a designer looks
    return _VIEW_DIRS[views] if views else _VIEW_DIRS[:1]


def visible_fixtures(plan, part: Part | None = None, width: int = 640,
                     height: int = 480, views: np.ndarray | None = None) -> set[int]:
    """Indices of the fixtures that own at least MIN_PIXELS pixels in some view of the
    picture (MuJoCo segmentation rendering at the picture's size)."""
    part = part_of(plan, part)
    if views is None:
        views = cover_views(plan, part)
    seen = _by_pin(plan, _visibility(part, plan, views, width, height) >= MIN_PIXELS)
    return {k for k in range(len(plan.contacts)) if seen[k].any()}


def _render_matplotlib(part: Part, plan, views, width: int, height: int) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    c = part.center_mass
    tri = part.vertices[part.faces] - c
    step = max(1, len(tri) // 40000)  # every triangle up to 40k: subsampling leaves holes
    loc, _ = _roles(plan)
    starts, ends, names = drawn_pins(part, plan)
    images = []
    for v in views:
        fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
        ax = fig.add_axes((0, 0, 1, 1), projection="3d")
        light = np.clip(-part.normals[::step] @ v, 0.15, 1.0)
        poly = Poly3DCollection(tri[::step], facecolors=plt.cm.Blues(0.3 + 0.5 * light), linewidths=0)
        ax.add_collection3d(poly)
        for k, (p, end) in enumerate(zip(starts - c, ends - c)):
            colour = pin_colour(plan, k, loc)[:3]
            ax.plot(*np.stack([p, end]).T, color=colour, lw=4, solid_capstyle="butt")
            if names[k]:
                ax.text(*end, names[k], color="black", fontsize=9)
        lim = 0.55 * np.abs(tri).max()
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.view_init(elev=float(np.degrees(np.arcsin(v[2]))), azim=float(np.degrees(np.arctan2(v[1], v[0]))))
        ax.set_axis_off()
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    return images


def _round_length(target: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``target`` (> 0)."""
    e = 10.0 ** np.floor(np.log10(target))
    return float(max(m * e for m in (1.0, 2.0, 5.0) if m * e <= target * (1 + 1e-9)))


def _direction_label(v) -> str:
    axes = [f"{'+' if x > 0 else '-'}{n}" for x, n in zip(v, "xyz") if abs(x) > 1e-9]
    return "view from " + " ".join(axes)


def _free_spot(end: np.ndarray, u: np.ndarray, placed: list) -> np.ndarray:
    """Where a name goes (pixels): 13 px beyond a pin's end along its direction ``u``,
    or farther out, or to either side, whichever first keeps clear of the names in
    ``placed`` (a name is about 24 x 16 px)."""
    side = np.array([-u[1], u[0]])
    tries = [end + u * d for d in (13, 30, 47)] + [end + u * 13 + side * s for s in (26, -26)]
    for at in tries:
        if all(abs(at[0] - p[0]) > 26 or abs(at[1] - p[1]) > 17 for p in placed):
            return at
    return tries[0]


def _triad(ax, view: _View, origin: np.ndarray) -> None:
    """The world axes as ``view`` sees them, at ``origin`` (pixels): solid when an axis
    points out of the picture towards the viewer, dashed when into it; a label pushed
    aside when two axes project onto one line."""
    placed = []
    for axis, colour in zip(np.eye(3), ("#c62828", "#2e7d32", "#1565c0")):
        d = np.array([axis @ view.right, -(axis @ view.up)]) * 26
        away = float(axis @ view.forward) > 0.3
        if np.hypot(*d) < 3:
            ax.plot(*origin, "o" if not away else "x", color=colour, ms=4)
            label = origin + np.array([7.0, -7.0])
        else:
            ax.annotate("", origin + d, origin, arrowprops=dict(
                arrowstyle="-|>", color=colour, lw=1.5, ls="--" if away else "-"))
            label = origin + d * 1.35
        for other in placed:
            if np.hypot(*(label - other)) < 9:
                label = label + np.array([10.0, 0.0])
        placed.append(label)
        ax.text(*label, "xyz"[int(np.argmax(axis))], color=colour, fontsize=8, ha="center",
                va="center")


def _title(part: Part, plan, verdict: str | None, visible: np.ndarray | None) -> tuple[str, str]:
    """(title, note) of the picture."""
    name = os.path.basename(str(plan.mesh.get("path") or "part"))
    unit = plan.mesh.get("units") or "m"
    reals, drawns, _ = _pin_geometry(part, plan)
    real, drawn = float(reals.max()), float(drawns.max())
    closure = "" if plan.form_closure else " (NOT form closure)"
    title = f"{name}: Q = {plan.quality:.4g}{closure}"
    if verdict:
        title += f", verify {verdict}"
    if getattr(plan, "title_note", None):  # a built fixture drawn in its plate's frame
        title += f" ({plan.title_note})"
    if reals.min() > 0 and reals.min() < real:  # mixed pins: each its own radius
        pin = f"pins r = {reals.min() / part.scale:.3g} to {real / part.scale:.3g} {unit}"
        if np.any(drawns > reals * (1 + 1e-9)):
            pin += f" (the thinnest drawn {drawns.min() / reals.min():.2g}x thicker)"
    elif real > 0:
        pin = f"pins r = {real / part.scale:.3g} {unit}"
        if drawn > real * (1 + 1e-9):
            pin += f" (drawn {drawn / real:.2g}x thicker)"
    else:
        pin = f"point contacts (drawn r = {drawn / part.scale:.3g} {unit})"
    note = f"{pin}; part {part.size / part.scale:.4g} {unit} across"
    if visible is not None:
        hidden = [fixture_names(plan)[k] for k in range(len(visible)) if not visible[k].any()]
        if hidden:
            note += f"; {', '.join(hidden)} hidden in every view"
    return title, note


def _sheet(images, views, cameras, part: Part, plan, verdict: str | None,
           visible: np.ndarray | None) -> bytes:
    """The picture: one tile per view with fixture names (where the view shows them), an
    axis triad and a scale bar; the title above and the legend below (matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    n = len(images)
    cols = n if n <= 3 else (2 if n == 4 else 3)
    rows = int(np.ceil(n / cols))
    h, w = images[0].shape[:2]
    dpi = 100
    top, bottom = 0.55, 0.45  # inches for the title and the legend
    fig = plt.figure(figsize=(cols * w / dpi, rows * h / dpi + top + bottom), dpi=dpi)
    fig.patch.set_facecolor("white")
    H = rows * h / dpi + top + bottom
    loc, _ = _roles(plan)
    unit = plan.mesh.get("units") or "m"
    scale = part.scale
    starts, pin_ends, names = drawn_pins(part, plan)
    for i, im in enumerate(images):
        rr, cc = divmod(i, cols)
        ax = fig.add_axes((cc / cols, (bottom + (rows - 1 - rr) * h / dpi) / H, 1 / cols, h / dpi / H))
        ax.imshow(im, interpolation="nearest")
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_axis_off()
        ax.add_patch(plt.Rectangle((0, 0), w - 1, h - 1, fill=False, ec="#b0b4ba", lw=1))
        view = cameras[i] if cameras else None
        ax.text(8, 18, _direction_label(views[i]), fontsize=9, color="#333")
        if view is None:
            continue
        tips = view.project(starts - view.offset)
        ends = view.project(pin_ends - view.offset)
        placed: list[np.ndarray] = []
        for k in range(len(ends)):
            if names[k] is None:  # a stretch of a pin in a hole, labelled at its last
                continue
            if visible is not None and not visible[k, i]:
                continue
            colour = pin_colour(plan, k, loc)[:3]
            along = ends[k] - tips[k]
            reach = float(np.hypot(*along))
            # beyond the pin's outer end, so that the name never covers the pin, and clear
            # of the names already placed
            u = along / reach if reach > 4 else np.array([0.7071, -0.7071])
            at = _free_spot(ends[k], u, placed)
            placed.append(at)
            ax.annotate(names[k], at, ha="center", va="center", fontsize=9, fontweight="bold",
                        color="black", bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=colour,
                                                 lw=1.5, alpha=0.9))
        _triad(ax, view, np.array([42.0, h - 38.0]))
        # scale bar, bottom right, true at the depth of the part's centre
        ppm = view.pixels_per_metre(np.zeros(3))
        bar = _round_length(0.22 * w / ppm / scale)
        px = bar * scale * ppm
        x1, y1 = w - 16, h - 22
        ax.plot([x1 - px, x1], [y1, y1], color="#222", lw=3, solid_capstyle="butt")
        ax.text(x1 - px / 2, y1 - 8, f"{bar:g} {unit}", ha="center", va="bottom", fontsize=8,
                color="#222")
    title, note = _title(part, plan, verdict, visible)
    fig.text(0.5, 1 - 0.30 / H, title, ha="center", va="center", fontsize=11, fontweight="bold")
    handles = [Line2D([], [], color=_LOCATOR_RGBA[:3], lw=6, label="locator pin"),
               Line2D([], [], color=_CLAMP_RGBA[:3], lw=6, label="clamp pin")]
    if any(h is not None for h in getattr(plan, "hole_of", ()) or ()):
        handles.append(Line2D([], [], color=_HOLE_RGBA[:3], lw=6, label="pin in a hole"))
    fig.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.01, 0.04 / H * 0), ncol=len(handles),
               frameon=False, fontsize=9)
    fig.text(0.99, 0.22 / H, note, ha="right", va="center", fontsize=8.5, color="#333")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    plt.close(fig)
    return buf.getvalue()


@dataclass(frozen=True)
class Picture:
    """A rendered fixture picture."""

    png: bytes
    backend: str  # "mujoco-egl" (or another MUJOCO_GL) or "matplotlib"
    views: np.ndarray  # (v, 3) float, unit directions from the part towards each camera
    hidden: tuple[int, ...] | None  # fixtures no view shows (None: not measured, matplotlib)


def draw_plan(plan, part: Part | None = None, backend: str = "auto", width: int = 640,
              height: int = 480, views: np.ndarray | None = None,
              verdict: str | None = None) -> Picture:
    """The part with its fixtures as pins: one tile per view (chosen by :func:`cover_views`
    so that every fixture shows in some tile), each fixture named where its tile shows it
    (c1..c7, as in a fixture file written from the plan), an axis triad and a scale bar per
    tile, Q (and ``verdict`` when given) in the title."""
    part = part_of(plan, part)
    images, used, cameras, visible = None, backend, [], None
    if backend == "mujoco" or (backend == "auto" and not _GL_FAILED):
        try:
            if views is None:
                views = cover_views(plan, part)
            seg: list = []
            images = _render_mujoco(part, plan, views, width, height, cameras=cameras,
                                    segmentation_out=seg)
            visible = _by_pin(plan, _pixel_counts(plan, seg) >= MIN_PIXELS)
            used = "mujoco-" + os.environ.get("MUJOCO_GL", "default")
        except Exception:  # no GL context on this machine: fall back
            _GL_FAILED.append(True)
            if backend == "mujoco":
                raise
            images, cameras, visible = None, [], None
    if images is None:
        if views is None:
            views = choose_views(plan.normals, part=part, points=plan.points)
        images = _render_matplotlib(part, plan, views, width, height)
        used = "matplotlib"
    png = _sheet(images, views, cameras, part, plan, verdict, visible)
    hidden = None if visible is None else tuple(int(k) for k in np.flatnonzero(~visible.any(axis=1)))
    return Picture(png, used, np.asarray(views), hidden)


def render_plan(plan, path: str | None = None, part: Part | None = None, backend: str = "auto",
                width: int = 640, height: int = 480, views: np.ndarray | None = None,
                verdict: str | None = None) -> tuple[bytes, str]:
    """:func:`draw_plan`, written to ``path`` when given (atomically); returns (PNG bytes,
    backend used)."""
    pic = draw_plan(plan, part, backend, width, height, views, verdict)
    if path:
        write_atomic(path, pic.png)
    return pic.png, pic.backend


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
