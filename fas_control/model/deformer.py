"""Deformer: a face + rig -> deformed vertices, combining muscles by sum, sequential or average."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

try:  # y += A @ x in place, without temporaries (scipy's own CSR kernel)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - other scipy layouts
    _csr_matvec = None

from ..errors import FasError
from . import eyelid as lid_math
from . import jaw as jaw_math
from . import muscles as mm

COMBINE_MODES = ("sum", "sequential", "average")
BLEND_P = 3.0  # overlap blend (smooth variant, rig field `blend`): groups combine as the p-norm of their sizes
MUSCLE_RANGE = (0.0, 2.0)
JAW_RANGE = (0.0, 4.0)
_FUNCTIONS = {"linear": mm.linear, "sheet": mm.sheet,
              "sphincter_mouth": mm.sphincter_mouth, "sphincter_eye": mm.sphincter_eye}
_SCALED = {"sheet", "sphincter_mouth", "sphincter_eye"}  # take the rig unit and the smooth margin
_TURNED = {"eyelid"}  # not linear in the activation: a per-frame step like the jaw (eyelid.py)
RIGID_PARTS = ("teeth_upper", "teeth_lower", "tongue")  # muscles never move these
JAW_CARRIED = ("teeth_lower", "tongue")                 # the jaw carries these with weight 1


def part_vertices(face, name: str) -> np.ndarray:
    """Vertex indices of a face part (Face.part_vertices if the face has it), empty if absent."""
    getter = getattr(face, "part_vertices", None)
    if getter is not None:
        try:
            return np.asarray(getter(name), dtype=np.int64)
        except (KeyError, ValueError):
            return np.zeros(0, dtype=np.int64)
    faces = face.parts.get(name) if getattr(face, "parts", None) else None
    if faces is None or len(faces) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(face.faces[np.asarray(faces, dtype=np.int64)])


def skin_face_index(face) -> np.ndarray:
    """Indices of the skin's triangles: all but the mouth cavity, the teeth, the tongue and any
    eyeball part (so the lips' inner edges and the lid margins are boundary edges of the skin)."""
    parts = getattr(face, "parts", {}) or {}
    names = [n for n in parts if n in RIGID_PARTS or n == "mouth_inner" or n.startswith("eyeball")]
    keep = np.ones(len(face.faces), dtype=bool)
    for n in names:
        keep[np.asarray(parts[n], dtype=np.int64)] = False
    return np.flatnonzero(keep)


def skin_faces(face) -> np.ndarray:
    """The skin's triangles (M', 3) (skin_face_index)."""
    return np.asarray(face.faces)[skin_face_index(face)]


def rigid_vertices(face) -> np.ndarray:
    """Vertices that no muscle moves: the teeth, the tongue and any eyeball part."""
    names = list(RIGID_PARTS) + [n for n in getattr(face, "parts", {}) if n.startswith("eyeball")]
    found = [part_vertices(face, n) for n in names]
    return np.unique(np.concatenate(found)) if found else np.zeros(0, dtype=np.int64)


def muscle_displacement(muscle, points, a=1.0, variant="smooth", unit=1.0) -> np.ndarray:
    """Displacement (N, 3) of one aligned rig muscle at `points` for activation `a`."""
    if muscle.type in _TURNED:
        return np.zeros((len(points), 3))
    kwargs = dict(muscle.params)
    if muscle.type in _SCALED:
        kwargs.update(unit=unit, margin=muscle.margin)
    elif muscle.type == "linear" and variant == "smooth":
        kwargs.update(margin=muscle.margin)
    return _FUNCTIONS[muscle.type](points, **kwargs, a=a, variant=variant)


class Deformer:
    """Deforms one face with one rig; `deform` / `deform_vector` return fresh (N, 3) float64 arrays."""

    def __init__(self, face, rig, combine: str = "sum", variant: str = "smooth"):
        if combine not in COMBINE_MODES:
            raise FasError(f"combine must be one of {', '.join(COMBINE_MODES)}, not '{combine}'")
        if variant not in mm.VARIANTS:
            raise FasError(f"variant must be one of {', '.join(mm.VARIANTS)}, not '{variant}'")
        self.face, self.combine, self.variant = face, combine, variant
        self.rig = rig.aligned_to(face)
        self.rest = np.ascontiguousarray(face.vertices, dtype=np.float64)
        self.muscle_names = [m.name for m in self.rig.muscles]
        self.sides = {m.name: m.side for m in self.rig.muscles}
        self._index = {name: i for i, name in enumerate(self.muscle_names)}
        self._rigid = rigid_vertices(face)
        self._linear = np.array([m.type not in _TURNED for m in self.rig.muscles], dtype=bool)
        self._setup_jaw()
        self._setup_eyelids()
        if combine in ("sum", "average"):
            self._setup_basis()

    # ------------------------------------------------------------------ precomputation
    def unit_displacements(self):
        """Per muscle: (touched vertex indices, their displacement (k, 3) at activation 1) from rest."""
        out = []
        for m in self.rig.muscles:
            d = muscle_displacement(m, self.rest, 1.0, self.variant, self.rig.unit)
            d[self._rigid] = 0.0
            idx = np.flatnonzero(np.any(d != 0.0, axis=1))
            out.append((idx, d[idx]))
        return out

    def _setup_basis(self):
        self._fields = self.unit_displacements()
        n, k = len(self.rest), len(self._fields)
        rows, cols, vals = [], [], []
        for j, (idx, d) in enumerate(self._fields):
            r = (3 * idx[:, None] + np.arange(3)).ravel()
            v = d.ravel()
            keep = v != 0.0
            rows.append(r[keep]), cols.append(np.full(keep.sum(), j)), vals.append(v[keep])
        rows = np.concatenate(rows) if rows else np.zeros(0, int)
        cols = np.concatenate(cols) if cols else np.zeros(0, int)
        vals = np.concatenate(vals) if vals else np.zeros(0)
        # Rows of the jaw vertices get their own compact matrix (the frame rotates them there);
        # of the other rows only those some muscle touches go into the main matrix.
        basis = sp.csr_matrix((vals, (rows, cols)), shape=(3 * n, k))
        basis.sum_duplicates()
        basis.eliminate_zeros()
        # jaw rows component-major (all x, then all y, then all z): the frame rotates a (3, k) block
        self._jaw_rows = (3 * self._jaw_index[None, :] + np.arange(3)[:, None]).ravel()
        is_jaw = np.zeros(3 * n, dtype=bool)
        is_jaw[self._jaw_rows] = True
        # The main matrix keeps all 3N rows (empty ones cost nothing but an index) so the
        # product adds straight into the output; the jaw rows are emptied there.
        self.basis = sp.diags((~is_jaw).astype(np.float64)) @ basis
        self.basis.eliminate_zeros()
        self.basis = sp.csr_matrix(self.basis)
        self._jaw_basis = sp.csr_matrix(basis[self._jaw_rows])
        self._rest_flat = self.rest.ravel()
        self._jaw_rest_t = np.ascontiguousarray(self.rest[self._jaw_index].T)
        self._jaw_w = self._jaw_weight[None, :]
        self._setup_blend(basis)
        self._setup_give()

    def _setup_give(self):
        """Smooth variant: the mouth sphincters' fields on the jaw rows times the jaw weight, for
        `jaw.sphincter_give` (the lower lip, carried open by the jaw and stretched over the teeth,
        gives the sphincter's pull less of its way: docs/model.md)."""
        self._give = None
        j = self.rig.jaw
        give = getattr(j, "sphincter_give", 0.0) if j is not None else 0.0
        cols = np.array([i for i, m in enumerate(self.rig.muscles) if m.type == "sphincter_mouth"], dtype=np.int64)
        if self.variant != "smooth" or not give or not len(cols) or not len(self._jaw_index):
            return
        weighted = sp.diags(np.tile(self._jaw_weight, 3)) @ self._jaw_basis[:, cols]
        self._give = (sp.csr_matrix(weighted), cols, give / JAW_RANGE[1])

    def _setup_blend(self, basis):
        """Overlap blend (smooth variant, `sum`): per blend group a compact matrix of its muscles'
        fields on the vertices that two or more groups touch (see overlap_factor)."""
        self._blend = None
        groups = sorted({m.blend for m in self.rig.muscles if m.blend})
        if self.variant != "smooth" or len(groups) < 2:
            return
        touched = np.zeros((len(groups), len(self.rest)), dtype=bool)
        for m, (idx, _) in zip(self.rig.muscles, self._fields):
            if m.blend:
                touched[groups.index(m.blend), idx] = True
        verts = np.flatnonzero(touched.sum(axis=0) >= 2)
        if not len(verts):
            return
        rows = (3 * verts[:, None] + np.arange(3)).ravel()
        full = sp.csr_matrix(basis[rows])
        mats, members = [], []
        for g in groups:
            cols = np.array([m.blend == g for m in self.rig.muscles], dtype=np.float64)
            mats.append(sp.csr_matrix(full @ sp.diags(cols)))
            members.append(np.flatnonzero(cols))
        jaw_pos = np.full(len(self.rest), -1)
        jaw_pos[self._jaw_index] = np.arange(len(self._jaw_index))
        self._blend = (verts, mats, members, jaw_pos[verts])

    @property
    def nnz(self) -> int:
        """Non-zeros of the precomputed linear basis (`sum` mode)."""
        return int(self.basis.nnz + self._jaw_basis.nnz)

    def _setup_jaw(self):
        j = self.rig.jaw
        self._jaw_index = np.zeros(0, dtype=np.int64)
        self._jaw_weight = np.zeros(0)
        self._jaw_levers = None
        if j is None:
            return
        lm = self.rig.landmarks
        corners = np.array([lm[c] for c in j.corners])
        middle = np.mean([lm[c] for c in j.middle], axis=0) if j.middle and all(c in lm for c in j.middle) \
            else corners.mean(axis=0)
        if j.below != "mouth_opening":
            corners = _level(corners, lm[j.below], j.up)
            middle = _level(middle[None], lm[j.below], j.up)[0]
        cavity = np.setdiff1d(part_vertices(self.face, "mouth_inner"), self._rigid)
        idx, w = jaw_math.jaw_weights(self.rest, corners, middle, j.up, j.forward, j.margin_length, j.falloff,
                                      j.roundness, cavity, j.corner_drop)
        soft = self.face.faces[~np.isin(self.face.faces, self._rigid).all(axis=1)]  # skin and mouth cavity
        idx, w = jaw_math.bounded(self.rest, soft, idx, w, j.up, j.forward, j.floor, j.back, j.fade)
        bad = [v for v, _ in j.overrides if v >= len(self.rest)]
        if bad:
            raise FasError(f"{self.rig.path}:{j.line}: jaw: overrides: vertex {bad[0]} out of range "
                           f"0-{len(self.rest) - 1} for face '{self.face.name}'")
        if j.overrides:
            idx, w = jaw_math.apply_overrides(idx, w, j.overrides, len(self.rest))
        carried = [(int(v), 1.0) for name in JAW_CARRIED for v in part_vertices(self.face, name)]
        fixed = np.setdiff1d(self._rigid, [v for v, _ in carried])
        if len(carried) or len(fixed):  # the jaw carries the lower teeth and tongue, never the upper teeth
            idx, w = jaw_math.apply_overrides(idx, w, carried + [(int(v), 0.0) for v in fixed], len(self.rest))
        self._jaw_index, self._jaw_weight = idx, w
        # smooth variant: below the floor the jaw's motion is the least-bend extension of the jaw proper's
        if self.variant == "smooth" and j.floor is not None:
            self._jaw_levers = jaw_math.least_bend_levers(self.rest, soft, idx, w, j.pivot, j.axis, j.up, j.floor)

    def _setup_eyelids(self):
        """Precomputed lid fields of the `eyelid` muscles (rig order), never on rigid or jaw vertices."""
        self._eyelids = []
        faces = skin_faces(self.face)  # the lid margins are openings of the skin
        for i, m in enumerate(self.rig.muscles):
            if m.type in _TURNED:
                params = dict(m.params)
                ball = (getattr(self.face, "eyeballs", None) or {}).get(m.side)
                if ball is not None:  # the face's own eyeball on the muscle's side comes first
                    params["centre"] = np.asarray(ball[0], dtype=np.float64)
                elif "centre" not in params:
                    raise FasError(f"{self.rig.path}:{m.line}: muscle '{m.name}': centre: missing, and "
                                   f"face '{self.face.name}' has no {m.side} eyeball to use instead")
                try:
                    field = lid_math.build_eyelid(m.name, params, self.rest, faces,
                                                  self.face.landmarks, self._rigid, self._jaw_index)
                except FasError as exc:
                    raise FasError(f"{self.rig.path}:{m.line}: {exc} (face '{self.face.name}')") from None
                self._eyelids.append((i, field))

    def _turn_lids(self, out, a):
        for i, field in self._eyelids:
            if a[i] != 0.0:
                lid_math.turn_lid(out, field, float(a[i]))

    @property
    def jaw_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """(vertex indices, weights) of the jaw region."""
        return self._jaw_index, self._jaw_weight

    # ------------------------------------------------------------------ per frame
    def activation_vector(self, activations: dict) -> np.ndarray:
        """Activations dict -> vector in muscle_names order (unknown names and bad values raise FasError)."""
        a = np.zeros(len(self.muscle_names))
        for name, value in activations.items():
            i = self._index.get(name)
            if i is None:
                raise FasError(f"unknown muscle '{name}' for rig '{self.rig.name}' "
                               f"(known: {', '.join(self.muscle_names)})")
            a[i] = _checked(value, MUSCLE_RANGE, f"muscle '{name}'")
        return a

    def deform(self, activations: dict, jaw: float = 0.0) -> np.ndarray:
        """Deformed vertices (N, 3) for muscle activations (0.0-2.0) and a jaw value (0.0-4.0)."""
        return self.deform_vector(self.activation_vector(activations), jaw)

    def deform_vector(self, a, jaw: float = 0.0) -> np.ndarray:
        """Like deform, with activations as a vector in muscle_names order."""
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (len(self.muscle_names),):
            raise FasError(f"activation vector has shape {a.shape}, expected ({len(self.muscle_names)},)")
        bad = ~((a >= MUSCLE_RANGE[0]) & (a <= MUSCLE_RANGE[1]))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            _checked(a[i], MUSCLE_RANGE, f"muscle '{self.muscle_names[i]}'")
        jaw = _checked(jaw, JAW_RANGE, "jaw")
        if self.combine == "sum":
            return self._sum(a, jaw)
        out = self._average(a) if self.combine == "average" else self._sequential(a)
        self._turn_lids(out, a)
        if jaw != 0.0 and self.rig.jaw is not None:
            j = self.rig.jaw
            jaw_math.rotate_jaw(out, self._jaw_index, self._jaw_weight, j.pivot, j.axis, jaw * j.degrees_per_unit,
                                self._jaw_levers)
        return out

    def _sum(self, a, jaw):
        """rest + basis @ a, then the weighted jaw rotation on the jaw rows only: O(non-zeros)."""
        out = self._rest_flat.copy()
        active = bool(a[self._linear].any())  # a blink alone skips the sparse product
        if active:
            _add_product(self.basis, a, out)
        blend = self._blend_step(a) if active and self._blend is not None else None
        if blend is not None:  # the overlap blend's correction on the vertices off the jaw
            verts, step, on_jaw = blend
            off = on_jaw < 0
            out.reshape(-1, 3)[verts[off]] += step[off]
        if self._eyelids and a.any():
            self._turn_lids(out.reshape(-1, 3), a)
        if self.rig.jaw is not None and (active or jaw != 0.0) and len(self._jaw_index):
            p = self._jaw_rest_t.copy()
            if active:
                _add_product(self._jaw_basis, a, p.reshape(-1))
                if self._give is not None and jaw != 0.0 and a[self._give[1]].any():
                    weighted, cols, per_unit = self._give  # d_s (1 - g w jaw / jaw_max) on the jaw rows
                    _add_product(weighted, -(per_unit * jaw) * a[cols], p.reshape(-1))
            if blend is not None and (on_jaw >= 0).any():  # ... and on the jaw (it turns with the muscles')
                p[:, on_jaw[on_jaw >= 0]] += step[on_jaw >= 0].T
            if jaw != 0.0:
                j = self.rig.jaw
                turn = jaw_math.rotation_matrix(j.axis, jaw * j.degrees_per_unit) - np.eye(3)
                step = turn @ p
                step -= (turn @ j.pivot)[:, None]
                step *= self._jaw_w
                jaw_math.add_levers(step, self._jaw_levers, jaw * j.degrees_per_unit)
                p += step
            out[self._jaw_rows] = p.reshape(-1)
        return out.reshape(-1, 3)

    def _blend_step(self, a):
        """(vertices, correction (k, 3), their jaw positions or -1) of the overlap blend, None if under
        two groups are active: d = sum_g d_g * overlap_factor(|d_g|) instead of sum_g d_g."""
        verts, mats, members, on_jaw = self._blend
        live = [i for i, cols in enumerate(members) if a[cols].any()]
        if len(live) < 2:
            return None
        parts = np.stack([(mats[i] @ a).reshape(-1, 3) for i in live])
        factor = overlap_factor(np.linalg.norm(parts, axis=2))
        return verts, parts.sum(axis=0) * (factor - 1.0)[:, None], on_jaw

    def _sequential(self, a):
        out = self.rest.copy()
        for m, value in zip(self.rig.muscles, a):
            if value != 0.0 and m.type not in _TURNED:
                d = muscle_displacement(m, out, value, self.variant, self.rig.unit)
                d[self._rigid] = 0.0
                out += d
        return out

    def _average(self, a):
        """Each muscle's displacement weighted by its share of the total |displacement| at the vertex."""
        num = np.zeros_like(self.rest)
        den = np.zeros(len(self.rest))
        for (idx, d), value in zip(self._fields, a):
            if value != 0.0:
                dv = value * d
                size = np.sqrt(np.einsum("ij,ij->i", dv, dv))
                num[idx] += size[:, None] * dv
                den[idx] += size
        moved = den > 0
        out = self.rest.copy()
        out[moved] += num[moved] / den[moved, None]
        return out


def overlap_factor(sizes, p: float = BLEND_P) -> np.ndarray:
    """||s||_p / ||s||_1 over the groups' displacement sizes s (G, k): 1 where one group moves the
    vertex, 2^(1/p - 1) where two pull it equally (docs/model.md, overlap blend)."""
    total = sizes.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (sizes ** p).sum(axis=0) ** (1.0 / p) / np.where(total > 0, total, 1.0), 1.0)


def _add_product(matrix: sp.csr_matrix, x: np.ndarray, y: np.ndarray) -> None:
    """y += matrix @ x, in place (y is a contiguous float64 vector)."""
    if _csr_matvec is not None:
        _csr_matvec(matrix.shape[0], matrix.shape[1], matrix.indptr, matrix.indices, matrix.data, x, y)
    else:  # pragma: no cover
        y += matrix @ x


def _level(points, reference, up):
    """Move points along `up` to the height of `reference`."""
    up = np.asarray(up) / np.linalg.norm(up)
    return points + ((reference - points) @ up)[:, None] * up


def _checked(value, bounds, what) -> float:
    """A finite float within bounds, else FasError naming `what` and the range (never clamps)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FasError(f"{what}: value {value!r} is not a number (range {bounds[0]:.1f}-{bounds[1]:.1f})") from None
    if not (bounds[0] <= v <= bounds[1]):
        raise FasError(f"{what}: value {v:g} is outside the range {bounds[0]:.1f}-{bounds[1]:.1f}")
    return v
