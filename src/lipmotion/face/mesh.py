"""Triangle meshes: the plain value every face stage passes along.

Loading and saving go through trimesh (OBJ, PLY, STL, OFF, glTF/GLB) with the
vertex order of the file kept, so landmark indices stay valid:

- files are read with ``process=False`` (no merging, no reordering);
- quads and polygons are triangulated by trimesh (the vertices stay as they are);
- a glTF/GLB scene is concatenated into one mesh, its geometries in scene order;
- STL has no shared vertices, so its corner copies are merged (first-seen order).

Vertex colours are kept as linear RGB in ``[0, 1]`` (files store sRGB bytes).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from ..io import atomic_output, require_file

#: Suffixes :func:`load_mesh` reads.
MESH_READ_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Suffixes :func:`save_mesh` writes.
MESH_WRITE_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".glb", ".stl")


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3), float64
        Rest positions in the mesh's own units. Convention: +Y up, the face looks
        toward +Z, the subject's left is +X (other orientations are declared in
        the landmark file and handled by the rig).
    faces : ndarray, shape (F, 3), int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    vertex_colors : ndarray, shape (V, 3), float32, optional
        Linear RGB in [0, 1] per vertex (the built-in head paints skin, lips,
        mouth cavity, teeth and eyes this way); None means uniform skin.
    name : str
        Where the mesh came from (file name or "built-in head").
    vertex_gloss : ndarray, shape (V,), float32, optional
        How wet/shiny each vertex is, 0 (matte) to 1 (eyes); None = skin everywhere.
    part_labels : ndarray, shape (V,), int, optional
        Each vertex's part, an index into ``part_names`` (the ICT head's skin,
        teeth, gums, eyes ...); the rig moves named parts by their anatomy
        (see :mod:`lipmotion.face.rig`). None: parts are found as separate surfaces.
    part_names : tuple of str
        Names of the parts ``part_labels`` indexes.
    corneas : tuple of :class:`~lipmotion.face.normals.Cornea`
        Eyes whose iris is shaded as a clear dome (a catchlight); the built-in head has two.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None = None
    name: str = "mesh"
    vertex_gloss: np.ndarray | None = None
    part_labels: np.ndarray | None = None
    part_names: tuple[str, ...] = ()
    corneas: tuple = ()

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        if self.vertex_colors is not None:
            object.__setattr__(
                self, "vertex_colors", np.ascontiguousarray(self.vertex_colors, dtype=np.float32)
            )
        if self.vertex_gloss is not None:
            object.__setattr__(
                self, "vertex_gloss", np.ascontiguousarray(self.vertex_gloss, dtype=np.float32)
            )
        if self.part_labels is not None:
            object.__setattr__(self, "part_labels", np.asarray(self.part_labels, dtype=np.int64))
        object.__setattr__(self, "part_names", tuple(self.part_names))
        object.__setattr__(self, "corneas", tuple(self.corneas))

    def part(self, name: str) -> np.ndarray:
        """Vertex indices of the named part (empty when the mesh has no such part)."""
        if self.part_labels is None or name not in self.part_names:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(self.part_labels == self.part_names.index(name))

    @property
    def n_vertices(self) -> int:
        return self.vertices.shape[0]

    @property
    def n_faces(self) -> int:
        return self.faces.shape[0]


def vertex_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected-component label of every vertex through the triangles ``faces``, shape (V,);
    a vertex of no face is a component of its own."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces)
    rows = np.concatenate([f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 1], f[:, 2]])
    g = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(int(n_vertices),) * 2)
    return connected_components(g, directed=False)[1]


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _merge_corner_copies(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge exactly equal vertices, keeping the order in which they first appear."""
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # unique rows sorted by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return vertices[first[order]], rank[inverse.reshape(-1)][faces]


def _format_name(suffix: str) -> str:
    """The format of ``suffix`` after its article, its name said as letters: an OBJ, a PLY."""
    name = "glTF" if suffix == ".gltf" else suffix[1:].upper()
    return f"{'an' if name[:1] in 'AEFHILMNORSX' else 'a'} {name}"


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Read a triangle mesh (OBJ, PLY, STL, OFF, glTF/GLB) with its vertex order kept.

    Parameters
    ----------
    path : path-like
        The mesh file.

    Returns
    -------
    Mesh
        Vertices in the file's order and units, triangles (quads and polygons
        triangulated), vertex colours when the file has them.

    Raises
    ------
    LipmotionError
        The file is missing or empty, is not a mesh trimesh can read, has no
        faces, has non-finite vertex coordinates or faces that index past the
        vertex list.
    """
    import trimesh


    p = require_file(path, "mesh file")
    suffix = p.suffix.lower()
    if suffix not in MESH_READ_SUFFIXES:
        raise LipmotionError(
            f"{p}: unsupported mesh format {suffix or '(no suffix)'!r}; "
            f"use one of {', '.join(MESH_READ_SUFFIXES)}"
        )
    try:
        loaded = trimesh.load(str(p), process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many kinds of errors for bad files
        raise LipmotionError(
            f"{p}: could not read it as {_format_name(suffix)} mesh ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else 'no details'}); check the file"
        ) from None
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.geometry.values() if isinstance(g, trimesh.Trimesh)]
        if not geoms:
            raise LipmotionError(f"{p}: contains no triangle mesh (no faces); export the mesh with faces")
        # all geometries, transforms applied, concatenated in scene order
        to_geometry = getattr(loaded, "to_geometry", None)
        try:
            loaded = to_geometry() if to_geometry is not None else loaded.dump(concatenate=True)
        except Exception as exc:  # a damaged scene (faces past its vertices, bad transforms)
            raise LipmotionError(
                f"{p}: could not read it as {_format_name(suffix)} mesh ({type(exc).__name__} "
                "while joining its meshes); check the file") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise LipmotionError(
            f"{p}: is a {type(loaded).__name__}, not a triangle mesh (no faces); "
            "export the face as a mesh with faces"
        )
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
    if vertices.shape[0] == 0 or faces.shape[0] == 0:
        raise LipmotionError(f"{p}: the mesh has no faces; export the face as a mesh with faces")
    if not np.all(np.isfinite(vertices)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))[0])
        raise LipmotionError(f"{p}: vertex {bad} has a non-finite coordinate (nan/inf); fix the mesh")
    if faces.min() < 0 or faces.max() >= vertices.shape[0]:
        raise LipmotionError(f"{p}: a face indexes a vertex that does not exist; fix the mesh")
    colors = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        vc = np.asarray(visual.vertex_colors)
        if vc.shape[0] == vertices.shape[0]:
            colors = _srgb_to_linear(vc[:, :3].astype(np.float64) / 255.0).astype(np.float32)
    if suffix == ".stl":
        vertices, faces = _merge_corner_copies(vertices, faces)
        colors = None
    return Mesh(vertices, faces, colors, name=p.name)


def save_mesh(mesh: Mesh, path: str | os.PathLike, vertices: np.ndarray | None = None) -> Path:
    """Write a mesh (or a deformed pose of it) as .obj, .ply, .glb or .stl, atomically.

    Parameters
    ----------
    mesh : Mesh
        Faces, colours and the rest vertices.
    path : path-like
        Output file; the suffix picks the format.
    vertices : ndarray, shape (V, 3), optional
        Vertex positions to write instead of the rest positions (a deformed
        frame); same order as ``mesh.vertices``.

    Returns
    -------
    Path
        The written file. OBJ, PLY and GLB keep the vertex order and count (PLY
        and GLB store float32); STL stores triangles only.
    """
    import trimesh


    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in MESH_WRITE_SUFFIXES:
        raise LipmotionError(
            f"{p}: cannot write mesh format {suffix or '(no suffix)'!r}; "
            f"use one of {', '.join(MESH_WRITE_SUFFIXES)}"
        )
    v = mesh.vertices if vertices is None else np.asarray(vertices, dtype=np.float64)
    if v.shape != mesh.vertices.shape:
        raise LipmotionError(
            f"{p}: got vertices of shape {v.shape} for a mesh of {mesh.n_vertices} vertices"
        )
    if not np.all(np.isfinite(v)):
        raise LipmotionError(f"{p}: the vertices to write contain nan/inf; nothing written")
    kwargs = {}
    if mesh.vertex_colors is not None:
        rgb = np.round(_linear_to_srgb(mesh.vertex_colors.astype(np.float64)) * 255.0)
        kwargs["vertex_colors"] = np.column_stack(
            [rgb.astype(np.uint8), np.full(len(rgb), 255, np.uint8)]
        )
    tm = trimesh.Trimesh(v, mesh.faces, process=False, validate=False, **kwargs)
    with atomic_output(p) as tmp:
        if suffix == ".obj":
            data = trimesh.exchange.obj.export_obj(
                tm, include_normals=False, include_texture=False,
                include_color=mesh.vertex_colors is not None, digits=8,
                header=f"lipmotion: {mesh.name}",
            )
            tmp.write_text(data, encoding="utf-8")
        else:
            tm.export(str(tmp), file_type=suffix[1:])
    return p


def face_grid(n_vertices: int = 5000, mouth_width: float = 5.0, lip_gap: float = 0.3,
              name: str = "face grid") -> Mesh:
    """A smooth synthetic face mask with an open mouth slit, for tests and benchmarks.

    A curved, left/right mirror-symmetric grid (+Y up, facing +Z, the subject's
    left +X, the mouth's centre at the origin) with lip bulges, a nose, a chin
    and a mouth slit: between the corners the row of the lip line exists twice
    (upper and lower lip edge), opened to ``lip_gap`` at the midline. Not a head
    (no back, no eyes); :func:`~lipmotion.face.landmarks.find_landmarks` finds
    its landmarks.

    Parameters
    ----------
    n_vertices : int
        Approximate vertex count (>= 200).
    mouth_width : float
        W, corner to corner (mesh units; about 5 = centimetres). The mask spans
        3.2 W across and 3 W from the chin's underside to above the nose.
    lip_gap : float
        Opening between the lips at the midline, mesh units (>= 0).
    """
    w = float(mouth_width)
    n_low = max(4, int(round(np.sqrt(max(n_vertices, 200) / (3.2 * 3.0)) * 1.4)))
    dv = 1.4 * w / n_low
    v_rows = np.arange(-n_low, int(round(1.6 * w / dv)) + 1) * dv
    half_cols = max(3, int(round(1.6 * w / dv)))
    x_cols = np.arange(-half_cols, half_cols + 1) * dv
    nx, ny = x_cols.size, v_rows.size
    j0 = int(np.flatnonzero(np.isclose(v_rows, 0.0))[0])
    xx, vv = np.meshgrid(x_cols, v_rows)  # [ny, nx]

    def bump(x, v, ax, v0, av, height):
        return height * np.exp(-((x / ax) ** 2) - ((v - v0) / av) ** 2)

    def z_of(x, v):
        z = -(x**2) / (2 * 1.3 * w) - (v - 0.2 * w) ** 2 / (2 * 2.5 * w)
        lips = np.exp(-((x / (0.5 * w)) ** 4))
        z = z + 0.16 * w * lips * (np.exp(-(((v - 0.12 * w) / (0.12 * w)) ** 2))
                                   + np.exp(-(((v + 0.14 * w) / (0.13 * w)) ** 2)))
        z = z + bump(x, v, 0.18 * w, 0.75 * w, 0.22 * w, 0.45 * w)
        z = z + bump(x, v, 0.35 * w, -0.85 * w, 0.2 * w, 0.2 * w)
        t = np.clip((-v - 0.95 * w) / (0.45 * w), 0.0, 1.0)
        return z - 1.0 * w * t * t * (3 - 2 * t)

    half = 0.5 * w
    slit_cols = np.flatnonzero(np.abs(x_cols) < half - 1e-9)
    g = 0.5 * lip_gap * np.clip(1.0 - (2.0 * xx / w) ** 2, 0.0, None)
    fade = np.clip(1.0 - np.abs(vv) / (0.3 * w), 0.0, None)
    sign = np.where(vv > 0, 1.0, np.where(vv < 0, -1.0, 1.0))
    yy = vv + sign * g * fade
    verts = np.stack([xx, yy, z_of(xx, vv)], axis=-1).reshape(-1, 3)
    index = np.arange(ny * nx).reshape(ny, nx)
    # the lower lip edge: copies of the lip-line row between the corners
    dup = verts[index[j0, slit_cols]].copy()
    dup[:, 1] = -g[j0, slit_cols]
    lower_index = index.copy()
    lower_index[j0, slit_cols] = ny * nx + np.arange(slit_cols.size)
    verts = np.concatenate([verts, dup])
    faces = []
    for j in range(ny - 1):
        idx = lower_index if j == j0 - 1 else index  # the row below the lip line uses the copies
        for i in range(nx - 1):
            a, b = idx[j, i], idx[j, i + 1]
            c, d = index[j + 1, i + 1], index[j + 1, i]
            if j == j0 - 1:
                c, d = lower_index[j + 1, i + 1], lower_index[j + 1, i]
            if j == j0:
                a, b = index[j, i], index[j, i + 1]
            if x_cols[i] + 0.5 * dv < 0:  # mirror the diagonal across the midline
                faces += [(a, b, c), (a, c, d)]
            else:
                faces += [(a, b, d), (b, c, d)]
    return Mesh(verts, np.asarray(faces, dtype=np.int64), name=name)
