# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
A 2-D finite-element check of the tooth compliances of the potential-energy model.

The body of one gear, a sector of ``n_teeth`` teeth centred on the loaded tooth (or the
whole gear), is meshed with quadratic triangles (scikit-fem's ``ElementTriP2`` on a
constrained Delaunay mesh from ``triangle``) and solved in linear plane strain (or plane
stress).  The outline is the package's tooth profile (:class:`~.geometry.Gear`): involute,
the straight radial flank below the base circle, the root fillet if one is modelled, the
root and tip circles.  The bore r_int is fixed, as Sainsot's fillet-foundation term assumes
(Chen & Shao 2011, Eqs. 11-13).

A unit force per unit width acts at the contact point on the loaded flank, along the line
of action (direction ``(-cos a1, -sin a1)`` in tooth coordinates, a1 = t_c - alpha2).  In
2-D elasticity the displacement under a point force is logarithmically infinite: the local
part is what the Hertzian term of the paper models (Eq. 10).  The tooth compliance is
therefore read as the displacement along the line of action of the point where that line
crosses the tooth centre line (radius rb / cos a1, Sainsot's u_f).  In beam theory every
point of a rigid section on the line of action moves alike along it, so this is the
quantity that the bending, shear, axial and foundation terms (Eqs. 4-6, 11-13) model; by
Maxwell's reciprocity it equals the contact-point displacement under a force at the
centre-line point, and it converges under mesh refinement.

A crack (Chen & Shao, Figs. 3-4) is the straight segment from the mouth that the
analytical model uses (``crack_start_height_m`` above the foot of the flank, depth q,
angle alpha_c to the centre line) opened into a slit by duplicating the mesh nodes on it
(all but the tip), or cut as a notch of finite width.  Along the width the tooth is sliced
as in Eqs. 15-16: the per-width compliance of each slice (its own depth q(x), Eqs. 19-20)
is a separate 2-D solution, and the slices act in parallel.

Pure module: no ROS import.  Needs the ``fem`` extra (scikit-fem, triangle).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from .geometry import Gear, GearPair
from .params import ParameterError
from .stiffness import Crack, hertz_stiffness, MeshStiffness

__all__ = ['FeSettings', 'ToothFe', 'tooth_outline', 'tooth_only_compliance',
           'solve_plane_elasticity', 'tooth_compliance', 'pair_stiffness_fe',
           'contact_positions', 'elastic_constants', 'load_direction', 'analytical_parts',
           'body_mesh']


@dataclass(frozen=True)
class FeSettings:
    """
    Mesh and model settings of the gear-body FE model.

    ``size`` is the element edge length in the loaded tooth and its neighbours as a multiple
    of the module; far teeth get ``far`` times, the body below ``r_split`` ``body`` times it
    (graded by the mesher between).  ``n_teeth``: odd number of teeth of the sector, or the
    gear's tooth count for the whole gear.  ``plane``: 'strain' or 'stress'.
    ``notch_width``: 0 for a slit of duplicated nodes, else the width (m) of a cut notch.
    ``read_at``: where the displacement is read on the load line, as a fraction of the way
    from the contact point (0, singular) to the tooth centre line (1, the default).
    """

    size: float = 0.1
    far: float = 8.0
    body: float = 10.0
    n_teeth: int = 0
    plane: str = 'strain'
    notch_width: float = 0.0
    tip_rings: int = 4
    read_at: float = 1.0


def elastic_constants(youngs_modulus: float, poisson_ratio: float, plane: str):
    """Lame constants (lambda, mu) of the 2-D problem in plane strain or plane stress."""
    e, nu = youngs_modulus, poisson_ratio
    mu = e / (2 * (1 + nu))
    if plane == 'strain':
        return e * nu / ((1 + nu) * (1 - 2 * nu)), mu
    if plane == 'stress':
        return e * nu / (1 - nu ** 2), mu
    raise ParameterError('fem_plane', f"must be 'strain' or 'stress', not {plane!r}")


def solve_plane_elasticity(points, triangles, youngs_modulus, poisson_ratio, plane,
                           fixed, loads, reads, prescribed=None):
    """
    Solve 2-D linear elasticity on a P2 triangle mesh of unit thickness.

    ``points`` (2, n) m, ``triangles`` (3, m) vertex indices; ``fixed(x)``: predicate on
    facet midpoints (2, k) -> bool selecting the Dirichlet boundary (all dofs of those
    facets), held at zero or at ``prescribed(x)`` -> (2, k) displacements at the dof
    locations x.  ``loads``: per load case ``{vertex: (fx, fy)}`` (N per m of thickness)
    or a callable ``basis -> (ndof,)`` load vector; ``reads``: (vertex, (dx, dy)) pairs
    read in every load case.  Returns the (n_loads, n_reads) matrix of displacements
    d . u(vertex) and the scikit-fem basis.
    """
    from scipy.sparse.linalg import splu
    from skfem import asm, Basis, ElementTriP2, ElementVector, MeshTri
    from skfem.models.elasticity import linear_elasticity

    mesh = MeshTri(np.ascontiguousarray(points, dtype=float),
                   np.ascontiguousarray(triangles, dtype=np.int64))
    basis = Basis(mesh, ElementVector(ElementTriP2()), intorder=4)
    lam, mu = elastic_constants(youngs_modulus, poisson_ratio, plane)
    stiff = asm(linear_elasticity(lam, mu), basis)
    facets = mesh.facets_satisfying(fixed, boundaries_only=True)
    if len(facets) == 0:
        raise ValueError('no clamped facet: the body would move as a rigid body')
    clamped = basis.get_dofs(facets=facets).all()
    free = np.setdiff1d(np.arange(basis.N), clamped)
    u0 = np.zeros(basis.N)
    if prescribed is not None:
        comp = np.zeros(basis.N, dtype=int)
        comp[basis.nodal_dofs[1]] = 1
        comp[basis.facet_dofs[1]] = 1
        x = basis.doflocs[:, clamped]
        u0[clamped] = np.asarray(prescribed(x))[comp[clamped], np.arange(len(clamped))]
    rhs = np.zeros((basis.N, len(loads)))
    for j, load in enumerate(loads):
        if callable(load):
            rhs[:, j] = load(basis)
            continue
        for v, f in load.items():
            rhs[basis.nodal_dofs[:, v], j] += f
    u = np.repeat(u0[:, None], len(loads), axis=1)
    lu = splu(stiff[free][:, free].tocsc())
    u[free] = lu.solve(rhs[free] - (stiff[free] @ u0)[:, None])
    out = np.empty((len(loads), len(reads)))
    for i, (v, d) in enumerate(reads):
        out[:, i] = d[0] * u[basis.nodal_dofs[0, v]] + d[1] * u[basis.nodal_dofs[1, v]]
    return out, basis


# -- outline ------------------------------------------------------------------------------
def _arc(r, a0, a1, ds):
    """Points of a circle arc about the origin, polar angle (from +y, towards +x) a0..a1."""
    n = max(1, int(math.ceil(abs(a1 - a0) * r / ds)))
    a = np.linspace(a0, a1, n + 1)
    return np.stack([r * np.sin(a), r * np.cos(a)], axis=1)


def _segment(p0, p1, ds):
    n = max(1, int(math.ceil(np.hypot(*(np.subtract(p1, p0))) / ds)))
    u = np.linspace(0.0, 1.0, n + 1)[:, None]
    return np.asarray(p0) + u * (np.asarray(p1) - np.asarray(p0))


def _right_flank(gear: Gear, ds: float, extra_t=(), extra_y=()) -> np.ndarray:
    """
    (h, y) points of the right flank from the root circle to the tip (tooth coordinates).

    Fillet arc (if any), straight radial flank, involute; ``extra_t`` roll angles and
    ``extra_y`` centre-line heights on the lower flank are inserted as vertices.
    """
    parts = []
    if gear.root_radius < gear.base_radius:
        a2 = gear.alpha2
        y_top = gear.y_fillet_top
        if gear.fillet_radius > 0:
            rho = gear.fillet_radius
            rc = gear.root_radius + rho
            phi = gear.fillet_center_angle
            c = np.array([rc * math.sin(phi), rc * math.cos(phi)])
            d0 = math.atan2(-c[1], -c[0])  # towards the origin: the root tangency
            d1 = math.atan2(math.sin(a2), -math.cos(a2))  # normal to the flank
            d1 = d0 + math.remainder(d1 - d0, 2 * math.pi)
            n = max(2, int(math.ceil(abs(d1 - d0) * rho / ds)))
            ang = np.linspace(d0, d1, n + 1)
            parts.append(c + rho * np.stack([np.cos(ang), np.sin(ang)], axis=1))
        ys = [y_top, *sorted(y for y in extra_y if y_top < y < gear.y_base), gear.y_base]
        for lo, hi in zip(ys[:-1], ys[1:]):
            seg = _segment((lo * math.tan(a2), lo), (hi * math.tan(a2), hi), ds)
            parts.append(seg if not parts else seg[1:])
        t0 = 0.0
    else:
        t0 = gear.roll_start
    rb, t_tip = gear.base_radius, gear.roll_tip
    # roll angles with about equal arc length (s = rb t^2 / 2) and the requested ones
    n = max(4, int(math.ceil(rb * (t_tip ** 2 - t0 ** 2) / 2 / ds)))
    t = np.sqrt(np.linspace(t0 ** 2, t_tip ** 2, n + 1))
    t = np.union1d(t, [x for x in extra_t if t0 < x < t_tip])
    t = t[np.concatenate([[True], np.diff(t) > 1e-9 * t_tip])]
    y, h = gear.involute_point(t)
    inv = np.stack([h, y], axis=1)
    parts.append(inv[1:] if parts else inv)
    return np.concatenate(parts)


def _rotate(p, angle):
    """Rotate (x, y) points by ``angle`` about the origin, towards +x from +y."""
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)


def tooth_outline(gear: Gear, ds: float, extra_t=(), extra_y=()) -> np.ndarray:
    """
    Outline of one tooth centred on +y, from the left root point to the right root point.

    Left flank up (mirror of the right one), tip circle, right flank down; (n, 2) in m.
    """
    right = _right_flank(gear, ds, extra_t, extra_y)
    left = right * np.array([-1.0, 1.0])
    psi_tip = math.atan2(right[-1, 0], right[-1, 1])
    tip = _arc(gear.tip_radius, -psi_tip, psi_tip, ds)
    return np.concatenate([left, tip[1:-1], right[::-1]])


# -- mesh ---------------------------------------------------------------------------------
@dataclass
class _Pslg:
    """A planar straight-line graph being assembled for the mesher."""

    vertices: list
    segments: list

    def add_chain(self, pts, closed=False, join_first=None):
        """Append a chain of points; returns the vertex indices of its points."""
        idx = []
        for k, p in enumerate(pts):
            if k == 0 and join_first is not None:
                idx.append(join_first)
                continue
            self.vertices.append(tuple(p))
            idx.append(len(self.vertices) - 1)
        for a, b in zip(idx[:-1], idx[1:]):
            self.segments.append((a, b))
        if closed:
            self.segments.append((idx[-1], idx[0]))
        return idx


def _outer_boundary(gear: Gear, st: FeSettings, extra_t, extra_y):
    """
    Outline of the sector's teeth (k = -n..n, tooth 0 the loaded one) as one polyline.

    Returns (points, index range of tooth 0's right flank, polar half angle of the sector,
    whole gear or not).
    """
    z = gear.teeth
    pitch = 2 * math.pi / z
    full = st.n_teeth >= z or st.n_teeth == 0
    n = (z - 1) // 2 if full else (st.n_teeth - 1) // 2
    ks = list(range(-n, z - n)) if full else list(range(-n, n + 1))
    ds_fine = st.size * gear.module
    theta_r = gear.root_half_angle
    pts, flank0 = [], None
    half = (n + 0.5) * pitch
    start = -half
    for k in ks:
        near = abs(k) <= 1
        ds = ds_fine if near else ds_fine * st.far
        outline = _rotate(tooth_outline(gear, ds, extra_t if k == 0 else (),
                                        extra_y if k == 0 else ()), k * pitch)
        root_l = k * pitch - theta_r
        gap_ds = ds_fine if (near or abs(k + 0.5) <= 1.5) else ds_fine * st.far
        # root arc from the gap centre before this tooth to its left root point
        mid = k * pitch - pitch / 2
        arc = _arc(gear.root_radius, mid, root_l, gap_ds)
        if k == ks[0] and not full:
            arc = _arc(gear.root_radius, start, root_l, gap_ds)
        pts.append(arc if not pts else arc)
        pts.append(outline[1:])
        if k == 0:
            m = len(_right_flank(gear, ds, extra_t, extra_y))
            end = sum(len(p) for p in pts)
            flank0 = (end - m, end)
        arc = _arc(gear.root_radius, k * pitch + theta_r, k * pitch + pitch / 2, gap_ds)
        pts.append(arc[1:])
    poly = np.concatenate(pts)
    # drop the duplicate points where the chains meet
    keep = np.concatenate([[True], np.hypot(*np.diff(poly, axis=0).T) > 1e-12])
    shift = np.cumsum(~keep)
    flank0 = (flank0[0] - shift[flank0[0]], flank0[1] - shift[flank0[1] - 1])
    poly = poly[keep]
    if full and np.hypot(*(poly[0] - poly[-1])) < 1e-12:
        poly = poly[:-1]
    return poly, flank0, half, full


def _seg_intersection(p, r, q, s):
    """Parameters (t, u) of the crossing p + t r = q + u s, or None if parallel."""
    cross = r[0] * s[1] - r[1] * s[0]
    if abs(cross) < 1e-30:
        return None
    qp = q - p
    return (qp[0] * s[1] - qp[1] * s[0]) / cross, (qp[0] * r[1] - qp[1] * r[0]) / cross


def _cut_notch(poly, mouth_index, direction, depth, width):
    """
    Cut a notch of ``width`` and ``depth`` into a closed polyline at vertex ``mouth_index``.

    The notch faces are the crack line offset by +-width/2, closed by a flat end at the
    crack tip; the outline between the two faces' crossings with the polyline is replaced.
    """
    m = poly[mouth_index]
    nrm = np.array([-direction[1], direction[0]])
    cuts = []
    for sign in (1.0, -1.0):
        p = m + sign * width / 2 * nrm - 4 * width * direction
        best = None
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            hit = _seg_intersection(p, direction, a, b - a)
            if hit is None or not (0.0 <= hit[1] <= 1.0) or hit[0] < 0:
                continue
            if abs(i - mouth_index) > 50 and abs(i - mouth_index) < len(poly) - 50:
                continue
            if best is None or hit[0] < best[0]:
                best = (hit[0], i, p + hit[0] * direction)
        if best is None:
            raise ParameterError('fem_notch_width_m', 'the notch does not cross the flank')
        cuts.append(best)
    (_, i1, x1), (_, i2, x2) = sorted(cuts, key=lambda c: c[1])
    tip = m + depth * direction
    side = np.sign(np.dot(x1 - m, nrm))
    t1, t2 = tip + side * width / 2 * nrm, tip - side * width / 2 * nrm
    new = np.concatenate([poly[:i1 + 1], [x1, t1, t2, x2], poly[i2 + 1:]])
    return new, i1 + 1


def _crack_geometry(gear: Gear, crack: Crack, depth: float):
    """Mouth (x, y), unit direction and tip of the straight crack of ``depth`` (Figs. 3-4)."""
    y_s = gear.y_flank_foot + crack.start_height
    h_c = gear.root_half_thickness(crack.start_height)
    d = np.array([-math.sin(crack.angle), -math.cos(crack.angle)])
    mouth = np.array([h_c, y_s])
    return mouth, d, mouth + depth * d


def _mesh(gear: Gear, st: FeSettings, t_contact, crack: Crack | None, depth: float):
    """
    Mesh the sector; returns points, triangles, contact vertices, centre-line vertices.

    The crack (depth > 0) is a segment of the PSLG whose nodes (but the tip) are then
    duplicated, or a notch cut in the outline (``st.notch_width`` > 0).
    """
    import triangle

    y_c, h_c = gear.involute_point(np.asarray(t_contact))
    cracked = crack is not None and depth > 0
    extra_y = []
    if cracked:
        mouth, direction, tip = _crack_geometry(gear, crack, depth)
        extra_y = [mouth[1]]
    poly, _, half, full = _outer_boundary(gear, st, t_contact, extra_y)
    mouth_i = None
    if cracked:
        mouth_i = _vertex_at(poly, mouth, gear.module)
        if st.notch_width > 0:
            poly, _ = _cut_notch(poly, mouth_i, direction, depth, st.notch_width)
    r_int, r_root = gear.bore_radius, gear.root_radius
    r_split = max(r_int + 0.4 * (r_root - r_int), r_root - 2.5 * gear.module)
    ds = st.size * gear.module
    ds_body, ds_far = ds * st.body, ds * st.far
    pitch = 2 * math.pi / gear.teeth
    zoned = (gear.teeth if full else (st.n_teeth - 1) // 2) >= 2
    g = _Pslg([], [])
    holes, regions = [], []
    if full:
        outer = g.add_chain(poly, closed=True)
        g.add_chain(_arc(r_int, 0, 2 * math.pi, ds_body)[:-1], closed=True)
        breaks = [-1.5 * pitch, 1.5 * pitch]
        split = _split_arc(g, r_split, breaks, ds_far, closed=True)
        holes.append((0.0, 0.0))
    else:
        def polar(r, a):
            return (r * math.sin(a), r * math.cos(a))
        chain = [*poly, *_segment(poly[-1], polar(r_split, half), ds_far)[1:],
                 *_segment(polar(r_split, half), polar(r_int, half), ds_body)[1:],
                 *_arc(r_int, half, -half, ds_body)[1:],
                 *_segment(polar(r_int, -half), polar(r_split, -half), ds_body)[1:],
                 *_segment(polar(r_split, -half), poly[0], ds_far)[1:-1]]
        outer = g.add_chain(chain, closed=True)
        ends = [outer[int(np.argmin(np.hypot(*(np.array(chain) - polar(r_split, a)).T)))]
                for a in (-half, half)]
        breaks = [-half, *([-1.5 * pitch, 1.5 * pitch] if zoned else []), half]
        split = _split_arc(g, r_split, breaks, ds_far, ends=ends)
    if zoned:
        for a in (-1.5 * pitch, 1.5 * pitch):
            top = np.array([r_root * math.sin(a), r_root * math.cos(a)])
            j = int(np.argmin(np.hypot(*(poly - top).T)))
            seg = _segment(poly[j], (r_split * math.sin(a), r_split * math.cos(a)), ds_far)
            idx = g.add_chain(seg, join_first=outer[j])
            g.vertices.pop()
            g.segments[-1] = (idx[-2], split[a])
        rf = 0.5 * (r_split + r_root)
        for a in (-2.0 * pitch, 2.0 * pitch):
            regions.append([rf * math.sin(a), rf * math.cos(a), 2, ds_far ** 2 * 0.5])
    regions.append([0.0, 0.5 * (r_int + r_split), 1, ds_body ** 2 * 0.5])
    regions.append([0.0, 0.5 * (r_split + r_root), 3, ds ** 2 * 0.5])
    b_idx = _add_read_points(g, gear, t_contact, st.read_at)
    if cracked and st.notch_width == 0:
        g.vertices.append(tuple(tip))
        tip_i = len(g.vertices) - 1
        g.segments.append((outer[mouth_i], tip_i))
        _tip_rings(g, tip, direction, depth, poly, st.tip_rings)
    elif cracked:
        _tip_rings(g, tip, direction, depth, poly, st.tip_rings, skip_width=st.notch_width)
    a_idx = [outer[_vertex_at(poly, (h, y), gear.module)]
             for h, y in zip(np.atleast_1d(h_c), np.atleast_1d(y_c))]
    tri = triangle.triangulate(
        {'vertices': np.array(g.vertices), 'segments': np.array(g.segments),
         'regions': np.array(regions), **({'holes': np.array(holes)} if holes else {})},
        'pq30aA')
    p, t = tri['vertices'], tri['triangles']
    if cracked and st.notch_width == 0:
        p, t = _open_slit(p, t, np.array(g.vertices[outer[mouth_i]]), tip)
    return p.T, t.T, a_idx, b_idx


def _add_read_points(g: _Pslg, gear: Gear, roll, read_at: float):
    """
    Add the read points on the load lines as vertices; returns their indices.

    The point ``read_at`` of the way from the contact point to where the load line crosses
    the centre line (radius rb / cos a1).
    """
    roll = np.atleast_1d(roll)
    a1 = roll - gear.alpha2
    y_c, h_c = gear.involute_point(roll)
    lam = read_at * h_c / np.cos(a1)
    idx, seen = [], {}
    for x, y in zip(h_c - lam * np.cos(a1), y_c - lam * np.sin(a1)):
        key = (round(x / gear.module, 9), round(y / gear.module, 9))
        if key not in seen:  # one vertex per point: the mesher drops duplicates
            g.vertices.append((float(x), float(y)))
            seen[key] = len(g.vertices) - 1
        idx.append(seen[key])
    return idx


def _split_arc(g: _Pslg, r, breaks, ds, closed=False, ends=None):
    """
    Add the circle r_split as chains between polar angles ``breaks``.

    Returns {angle: vertex} of the breaks; ``ends`` are existing vertices for the first and
    last break (sector), ``closed`` joins the last break to the first (whole gear).
    """
    marks = {}
    angles = list(breaks) + ([breaks[0] + 2 * math.pi] if closed else [])
    for k, (a0, a1) in enumerate(zip(angles[:-1], angles[1:])):
        pts = _arc(r, a0, a1, ds)
        first = marks.get(a0, ends[0] if ends is not None and k == 0 else None)
        idx = g.add_chain(pts, join_first=first)
        marks[a0] = idx[0]
        last_end = ends[1] if ends is not None and k == len(angles) - 2 else None
        if closed and k == len(angles) - 2:
            last_end = marks[breaks[0]]
        if last_end is not None:
            g.vertices.pop()
            g.segments[-1] = (idx[-2], last_end)
            idx[-1] = last_end
        marks[a1] = idx[-1]
    return marks


def _vertex_at(poly, point, scale):
    """Index of the outline vertex at ``point`` (it must be one)."""
    i = int(np.argmin(np.hypot(*(poly - np.asarray(point)).T)))
    if np.hypot(*(poly[i] - point)) > 1e-9 * scale:
        raise RuntimeError(f'point {point} is not a vertex of the outline')
    return i


def _distance_to_outline(poly, x):
    """Shortest distance from point ``x`` to the closed polyline ``poly``."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    u = np.clip(((x - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + u[:, None] * ab - x).T)))


def _tip_rings(g: _Pslg, tip, direction, depth, poly, n_rings, skip_width=0.0):
    """Add rings of vertices about the crack tip (graded refinement; no segments)."""
    dist = _distance_to_outline(poly, tip)
    r0 = 0.5 * min(depth, dist)
    if skip_width:
        r0 = max(r0, 2 * skip_width)
    back = math.atan2(-direction[1], -direction[0])
    for k in range(n_rings):
        r = r0 * 0.5 ** k
        if r <= skip_width:
            break
        for j in range(8):
            a = back + (j + 0.5) * 2 * math.pi / 8
            g.vertices.append((tip[0] + r * math.cos(a), tip[1] + r * math.sin(a)))


def _open_slit(p, t, mouth, tip):
    """Duplicate the nodes on the segment mouth-tip (not the tip) for the elements on one side."""
    d = tip - mouth
    length = np.hypot(*d)
    rel = p - mouth
    along = rel @ d / length ** 2
    off = (rel[:, 0] * d[1] - rel[:, 1] * d[0]) / length
    on = np.flatnonzero((np.abs(off) < 1e-9 * length) & (along > -1e-9) & (along < 1 - 1e-9))
    new = {int(v): len(p) + k for k, v in enumerate(on)}
    c = p[t].mean(axis=1) - mouth
    side = (c[:, 0] * d[1] - c[:, 1] * d[0]) > 0
    t = t.copy()
    for e in np.flatnonzero(side):
        for j in range(3):
            v = int(t[e, j])
            if v in new:
                t[e, j] = new[v]
    return np.concatenate([p, p[on]]), t


# -- compliances --------------------------------------------------------------------------
@dataclass(frozen=True)
class ToothFe:
    """
    FE tooth compliances (m/N times m of width) at the requested roll angles.

    ``compliance``: bending + shear + axial + foundation per unit width, the centre-line
    point's displacement along the line of action under a unit force per width;
    ``n_nodes``, ``n_elements`` of the mesh.
    """

    roll: np.ndarray
    compliance: np.ndarray
    n_nodes: int
    n_elements: int


def tooth_compliance(gear: Gear, youngs_modulus: float, poisson_ratio: float, roll,
                     crack: Crack | None = None, depth: float = 0.0,
                     settings: FeSettings = FeSettings()) -> ToothFe:
    """
    FE compliance per unit width of ``gear``'s tooth at contact roll angles ``roll``.

    ``crack``, ``depth``: a straight crack of that depth through the (2-D) width, with the
    crack's angle and mouth (:class:`~.stiffness.Crack`).  One mesh and one factorisation
    serve all roll angles.
    """
    roll = np.atleast_1d(np.asarray(roll, dtype=float))
    p, t, a_idx, b_idx = _mesh(gear, settings, roll, crack, depth)
    dirs = load_direction(gear, roll)
    r_int = gear.bore_radius
    loads = [{a: d} for a, d in zip(a_idx, dirs)]
    reads = list(zip(b_idx, dirs))
    out, _ = solve_plane_elasticity(
        p, t, youngs_modulus, poisson_ratio, settings.plane,
        lambda x: np.hypot(x[0], x[1]) < r_int * (1 + 1e-6), loads, reads)
    return ToothFe(roll, np.diag(out).copy(), p.shape[1], t.shape[1])


def tooth_only_compliance(gear: Gear, youngs_modulus: float, poisson_ratio: float, roll,
                          settings: FeSettings = FeSettings()) -> ToothFe:
    """
    FE compliance per unit width of the healthy tooth alone, clamped on its root chord.

    The domain is the tooth above the chord y = y_root between the two root points (where
    the cantilever of Eqs. 4-6 starts), the chord fixed: what the bending, shear and axial
    terms model, without the body.  The body's share (what Eqs. 11-13 model) is the
    difference to :func:`tooth_compliance`.
    """
    import triangle

    roll = np.atleast_1d(np.asarray(roll, dtype=float))
    ds = settings.size * gear.module
    outline = tooth_outline(gear, ds, roll)
    y_c, h_c = gear.involute_point(roll)
    g = _Pslg([], [])
    chord = _segment(outline[-1], outline[0], ds)
    g.add_chain([*outline, *chord[1:-1]], closed=True)
    a_idx = [_vertex_at(outline, (h, y), gear.module) for h, y in zip(h_c, y_c)]
    b_idx = _add_read_points(g, gear, roll, settings.read_at)
    tri = triangle.triangulate({'vertices': np.array(g.vertices),
                                'segments': np.array(g.segments)}, f'pq30a{ds ** 2 / 8:.6e}')
    p, t = tri['vertices'].T, tri['triangles'].T
    dirs = load_direction(gear, roll)
    y_root = outline[0, 1]
    out, _ = solve_plane_elasticity(
        p, t, youngs_modulus, poisson_ratio, settings.plane,
        lambda x: x[1] < y_root + 1e-9 * gear.module, [{a: d} for a, d in zip(a_idx, dirs)],
        list(zip(b_idx, dirs)))
    return ToothFe(roll, np.diag(out).copy(), p.shape[1], t.shape[1])


def body_mesh(gear: Gear, roll, crack: Crack | None = None, depth: float = 0.0,
              settings: FeSettings = FeSettings()):
    """Return the mesh :func:`tooth_compliance` solves on: points (2, n) m, triangles (3, m)."""
    p, t, _, _ = _mesh(gear, settings, np.atleast_1d(np.asarray(roll, dtype=float)), crack,
                       depth)
    return p, t


def load_direction(gear: Gear, roll) -> np.ndarray:
    """
    Return the unit force direction on the tooth at contact roll angles ``roll`` (n, 2).

    Along the line of action into the flank, (-cos a1, -sin a1) with the load angle
    a1 = t_c - alpha2 (Eq. 3): the bending component F cos a1, the axial F sin a1.
    """
    a1 = np.atleast_1d(np.asarray(roll, dtype=float)) - gear.alpha2
    return np.stack([-np.cos(a1), -np.sin(a1)], axis=1)


def contact_positions(pair: GearPair) -> dict[str, float]:
    """
    Return the five positions s (m) on the line of action where Table 3 is compared.

    Start of contact, lowest and highest point of single contact, pitch point, end.
    """
    return {'start': pair.s_start, 'lowest single': pair.s_end - pair.base_pitch,
            'pitch': pair.s_pitch, 'highest single': pair.s_start + pair.base_pitch,
            'end': pair.s_end}


def pair_stiffness_fe(pair: GearPair, s: Sequence[float], crack: Crack | None = None,
                      settings: FeSettings = FeSettings(), n_width: int = 6):
    """
    Pair stiffness (N/m) at positions ``s``: FE teeth and bodies plus Hertz (Eq. 10).

    Returns (k_pair, c_pinion, c_gear) with the compliances (m/N) of the whole face width.
    A crack through the width with q0 = q2 is one 2-D solution; otherwise the pinion tooth
    is sliced as in Eqs. 15-16 (``n_width`` Gauss slices of depth q(x), Eqs. 19-20).
    """
    s = np.asarray(s, dtype=float)
    t1, t2 = pair.roll_angles(s)
    e, nu, w = pair.youngs_modulus, pair.poisson_ratio, pair.face_width
    c_gear = tooth_compliance(pair.gear, e, nu, t2, settings=settings).compliance / w
    c_pin = _cracked_pinion(pair, t1, crack, settings, n_width)
    k = 1.0 / (c_pin + c_gear + 1.0 / hertz_stiffness(pair))
    return k, c_pin, c_gear


def _cracked_pinion(pair, t1, crack, settings, n_width):
    """Compliance (m/N) of the pinion tooth and body over the face width (Eq. 16 slices)."""
    e, nu, w = pair.youngs_modulus, pair.poisson_ratio, pair.face_width
    if crack is None or crack.is_healthy:
        return tooth_compliance(pair.pinion, e, nu, t1, settings=settings).compliance / w
    if crack.through_width(w) and crack.depth_end == crack.depth:
        return tooth_compliance(pair.pinion, e, nu, t1, crack, crack.depth,
                                settings).compliance / w
    x, wx = np.polynomial.legendre.leggauss(n_width)
    lo = 0.0 if crack.through_width(w) else w - crack.length
    xs, dx = lo + (w - lo) * (x + 1) / 2, (w - lo) * wx / 2
    k = 0.0
    for xi, dxi in zip(xs, dx):
        q = float(crack.depth_profile(xi, w))
        k = k + dxi / tooth_compliance(pair.pinion, e, nu, t1, crack, q, settings).compliance
    if lo > 0:
        k = k + lo / tooth_compliance(pair.pinion, e, nu, t1, settings=settings).compliance
    return 1.0 / k


def analytical_parts(model: MeshStiffness, s):
    """Analytical compliances (m/N) of the pinion and gear tooth (Eqs. 4-8, 11-13, 16)."""
    from .stiffness import fillet_compliance
    pr = model.pair
    p, g = pr.pinion, pr.gear
    t1, t2 = pr.roll_angles(np.asarray(s, dtype=float))
    e, w = pr.youngs_modulus, pr.face_width
    cracked = not model.crack.is_healthy
    tp = 1.0 / model._tooth_stiffness(p, t1, cracked)
    tg = 1.0 / model._tooth_stiffness(g, t2, False)
    fp = fillet_compliance(p, w, e, t1 - p.alpha2)
    fg = fillet_compliance(g, w, e, t2 - g.alpha2)
    return {'pinion_tooth': tp, 'pinion_foundation': fp, 'gear_tooth': tg,
            'gear_foundation': fg, 'pinion': tp + fp, 'gear': tg + fg}
