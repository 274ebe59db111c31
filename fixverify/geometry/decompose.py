"""Convex decomposition of a part with CoACD, seeded and cached on disk.

The cache key is the SHA-256 of the part's vertices and faces (as float64 / int64 bytes),
the CoACD parameters and CoACD's version; entries are ``.npz`` files written to a temporary
name and renamed, so a killed run or two concurrent runs never leave or read half a file.
Default folder ``~/.cache/fixverify``, overridden by ``FIXVERIFY_CACHE``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import asdict, dataclass

import numpy as np

from ..atomic import write_atomic
from ..errors import OptionError
from ..memo import KeptByIdentity
from ..tolerances import CONVEX_RTOL
from .prisms import PRISM_MAX_PIECES, loft_pieces, prisms_and_axis

__all__ = ["CoacdOptions", "cache_dir", "decompose", "decompose_part", "pieces_said"]


@dataclass(frozen=True)
class CoacdOptions:
    """CoACD parameters exposed to users (see CoACD's README for their meaning)."""

    threshold: float = 0.05
    max_convex_hull: int = -1
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_iterations: int = 60  # CoACD default 150; 60 gives the same pieces on our parts at half the time
    #: CoACD default 3. At 2 the corpus decomposes 1.2 to 7 times faster (bracket_boss.step:
    #: 35.6 s, 44 pieces -> 4.9 s, 16 pieces), and the share of the surface a pin can take
    #: on the pieces moves by -0.04 (calib_cube) to +0.15 (housing), the same on bracket_boss
    #: (0.715) and ring_bracket (0.553): scripts/corpus_run.py
    mcts_max_depth: int = 2
    max_ch_vertex: int = 256
    seed: int = 0
    #: a prismatic part (:mod:`fixverify.geometry.prisms`) takes its exact pieces, not
    #: CoACD's; False decomposes it with CoACD too (to compare, or where the prisms are
    #: too many). Not part of the cache key: CoACD's pieces do not depend on it.
    prisms: bool = True

    @classmethod
    def from_dict(cls, d: dict) -> CoacdOptions:
        """The options a plan recorded (keys this version does not know are ignored)."""
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    def check(self) -> CoacdOptions:
        if not (0.01 <= self.threshold <= 1.0):
            raise OptionError(f"coacd threshold={self.threshold}: choose a value in [0.01, 1]")
        if self.max_convex_hull == 0 or self.max_convex_hull < -1:
            raise OptionError("coacd max_convex_hull: give -1 (no limit) or a positive count")
        return self


#: More lofted slabs than this and CoACD decomposes instead (PRISM_MAX_PIECES' reason).
LOFT_MAX_PIECES = 2500


def cache_dir() -> str:
    return os.environ.get("FIXVERIFY_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "fixverify"
    )


def _key(vertices: np.ndarray, faces: np.ndarray, opts: CoacdOptions) -> str:
    import coacd

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    version = getattr(coacd, "__version__", "unknown")
    coacd_opts = {k: val for k, val in asdict(opts).items() if k != "prisms"}
    h.update(json.dumps({"opts": coacd_opts, "coacd": version, "preprocess": "off"},
                        sort_keys=True).encode())
    return h.hexdigest()


def _load(path: str):
    try:
        with np.load(path) as z:
            count = int(z["count"])
            return [(z[f"v{i}"], z[f"f{i}"]) for i in range(count)]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError):
        return None  # unreadable entry: recompute (and overwrite) it


def _store(path: str, pieces) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    arrays = {"count": np.array(len(pieces))}
    for i, (v, f) in enumerate(pieces):
        arrays[f"v{i}"] = v
        arrays[f"f{i}"] = f
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_atomic(path, buf.getvalue())


def decompose(vertices, faces, options: CoacdOptions | None = None, use_cache: bool = True,
              announce=None):
    """Convex pieces of a closed mesh.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    options : CoacdOptions
    use_cache : bool
    announce : callable(), optional
        Called once just before CoACD runs (not when the cache has the pieces): a
        command line says what it waits for.

    Returns
    -------
    pieces : list of ((n, 3) float, (m, 3) int)
        Convex hulls, in the same frame as ``vertices``.
    info : dict
        ``{"pieces", "cached", "key"}``.
    """
    opts = (options or CoacdOptions()).check()
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    key = _key(v, f, opts)
    path = os.path.join(cache_dir(), "coacd", key[:2], key + ".npz")
    if use_cache and os.path.exists(path):
        pieces = _load(path)
        if pieces:
            return pieces, {"pieces": len(pieces), "cached": True, "key": key}
    import coacd

    if announce is not None:
        announce()
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(v, f),
        # the intake has checked the surface closed, manifold and consistently wound;
        # CoACD's own check also refuses touching slivers as "self-intersection" and then
        # rebuilds the part from voxels, every piece 1/200 of the size too large (a fine
        # CAD export of the corpus block: no triangle was left contactable)
        preprocess_mode="off",
        threshold=opts.threshold,
        max_convex_hull=opts.max_convex_hull,
        preprocess_resolution=opts.preprocess_resolution,
        resolution=opts.resolution,
        mcts_iterations=opts.mcts_iterations,
        mcts_max_depth=opts.mcts_max_depth,
        max_ch_vertex=opts.max_ch_vertex,
        seed=opts.seed,
    )
    pieces = [(np.asarray(pv, dtype=np.float64), np.asarray(pf, dtype=np.int64)) for pv, pf in parts]
    pieces = [(pv, pf) for pv, pf in pieces if len(pv) >= 4 and len(pf) >= 4]
    if use_cache:
        try:
            _store(path, pieces)
        except OSError:
            pass  # a read-only cache must not stop verification
    return pieces, {"pieces": len(pieces), "cached": False, "key": key}


def decompose_part(part, options: CoacdOptions | None = None, use_cache: bool = True,
                   announce=None):
    """Convex pieces of a Part, by the first of four ways that applies:

    * a convex part (volume within CONVEX_RTOL of its hull's): the hull;
    * a prismatic part (every face across or along one axis: plates, flanges, keys,
      pocketed housings; :mod:`fixverify.geometry.prisms`), unless ``options.prisms`` is
      False: its exact pieces, slabs of convex prisms, in milliseconds;
    * a layered part (walls that also slope: drafts, chamfers, fillets, holes across the
      axis), unless ``options.prisms`` is False: its exact lofted slabs, in 0.03 to 3 s;
    * any other: CoACD, of the surface before remeshing (same shape, far fewer triangles:
      CoACD took 27-134 s on remeshed real parts and cut a box into 53 pieces), cached.

    Returns (pieces, info) as :func:`decompose`; ``info["method"]`` says which ("hull",
    "prisms", "lofts" or "coacd"), ``info["convex"]`` whether the part is convex.
    ``announce`` as :func:`decompose` (only CoACD calls it).
    """
    from scipy.spatial import ConvexHull

    # in the input's own numbers, so that the pieces are the same in any unit
    if part.unit_original_vertices is not None:
        v, f, scale = part.unit_original_vertices, part.original_faces, part.scale
    else:
        v, f, scale = part.vertices, part.faces, 1.0
    from .mesh import mass_properties

    hull = ConvexHull(v)
    # the outer surface's volume (part.volume leaves out any closed inner void)
    if hull.volume <= mass_properties(v, f)[0] * (1.0 + CONVEX_RTOL):
        used = np.unique(hull.simplices)
        remap = np.full(len(v), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        pieces = [(np.asarray(v[used], dtype=np.float64), remap[hull.simplices])]
        info = {"pieces": 1, "cached": False, "key": None, "convex": True, "method": "hull"}
    elif (options or CoacdOptions()).prisms and (prisms := _prisms_of(part)) is not None:
        return prisms, {"pieces": len(prisms), "cached": False, "key": None, "convex": False,
                        "method": "prisms"}
    elif (options or CoacdOptions()).prisms and (lofts := _lofts_of(part)) is not None:
        return lofts, {"pieces": len(lofts), "cached": False, "key": None, "convex": False,
                       "method": "lofts"}
    else:
        pieces, info = decompose(v, f, options, use_cache=use_cache, announce=announce)
        info["convex"] = False
        info["method"] = "coacd"
    return [(pv * scale, pf) for pv, pf in pieces], info


#: The last two parts' (prisms or None, prism axis or None), by identity.
_PRISMS = KeptByIdentity(2)


def _prisms_of(part):
    """Exact pieces of a prismatic part (:mod:`fixverify.geometry.prisms`) in metres, of
    the surface the planner samples (where an over-fine input was decimated, CoACD's
    surface is coarser still), cut in the file's own numbers (the same pieces in any unit);
    None when the part is not prismatic or would take more than PRISM_MAX_PIECES. Made
    once for a part: ``fixverify run`` asks for them to check its plan and then to verify
    it."""

    return _prisms_and_axis(part)[0]


def _prisms_and_axis(part):
    """(``_prisms_of``'s pieces or None, the part's prism axis or None), made once."""

    def make():
        if part.unit_vertices is None:
            v, scale = part.vertices, 1.0
        else:
            v, scale = part.unit_vertices, part.scale
        pieces, axis = prisms_and_axis(v, part.faces)
        if pieces is None or len(pieces) > PRISM_MAX_PIECES:
            return None, axis
        return [(pv * scale, pf) for pv, pf in pieces], axis

    return _PRISMS.get(part, make)


#: The last two parts' lofted slabs (or None), by identity.
_LOFTS = KeptByIdentity(2)


def _lofts_of(part):
    """Exact pieces of a layered part (:func:`~fixverify.geometry.prisms.loft_pieces`) in
    metres, of the surface before remeshing (the same shape with fewer corners, so fewer
    levels: bisection puts corners at new heights), cut in the file's own numbers. None
    when the part is prismatic (its prisms were too many), not layered, would take more
    than LOFT_MAX_PIECES, or was decimated from an over-fine input (its corners stand at
    heights of their own: on a 113,032-triangle export of block_bores, 26 s to find no
    lofts). Made once for a part."""

    def make():
        if part.decimated:  # an over-fine input: no CAD tessellation's few levels left
            return None
        if part.unit_original_vertices is not None:
            v, f, scale = part.unit_original_vertices, part.original_faces, part.scale
        else:
            v, f, scale = part.vertices, part.faces, 1.0
        if _prisms_and_axis(part)[1] is not None:
            return None  # prismatic, and more prisms than PRISM_MAX_PIECES: no fewer lofts
        pieces = loft_pieces(v, f)
        if pieces is None or len(pieces) > LOFT_MAX_PIECES:
            return None
        return [(pv * scale, pf) for pv, pf in pieces]

    return _LOFTS.get(part, make)


def pieces_said(info: dict) -> str:
    """How the part collides, for a report: "417 exact prisms", "its convex hull",
    "53 convex pieces (CoACD)", from ``decompose_part``'s ``info``."""
    count, method = info.get("pieces"), info.get("method")
    if method == "prisms":
        return f"{count} exact prisms"
    if method == "lofts":
        return f"{count} exact lofted slabs"
    if method == "hull" or (method is None and info.get("convex")):  # or a report of before
        return "its convex hull"                                       # the methods were named
    return f"{count} convex pieces" + (" (CoACD)" if method == "coacd" else "")
