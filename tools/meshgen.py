"""Small, dependency-free mesh builders for the example projects.

Everything here produces closed, outward-oriented triangle meshes in
millimetres, written as binary STL. Two builders cover the example parts:

* `holed_box`: a box divided into a grid of cells, where chosen cells carry a
  round hole along one axis (through the box, or blind to a depth). Every face
  cell has the same edge subdivision, so neighbouring cells and faces share
  vertices exactly and the mesh stays watertight without any welding step.
* `lathe`: a solid of revolution from an (r, t) profile, for pins, screws,
  axles and wheels.

Coordinates are rounded to 1e-6 mm so that a vertex computed from two cells
has one identical value, and the output is byte-for-byte deterministic.
"""

import math
import struct

AXES = "xyz"


def _r(v):
    return round(v, 6) + 0.0  # + 0.0 turns -0.0 into 0.0


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class Mesh:
    """A triangle soup; each triangle is oriented against a reference normal
    when it is added, so builders only need to know which way is outside."""

    def __init__(self):
        self.tris = []

    def add(self, a, b, c, outward):
        n = _cross(_sub(b, a), _sub(c, a))
        if _dot(n, n) < 1e-18:
            return  # degenerate: contributes no surface
        if _dot(n, outward) < 0:
            b, c = c, b
        self.tris.append((a, b, c))

    def quad(self, a, b, c, d, outward):
        self.add(a, b, c, outward)
        self.add(a, c, d, outward)

    def extend(self, other):
        self.tris.extend(other.tris)

    def transformed(self, fn):
        """Applies a proper rigid map `fn(point) -> point` (rotation +
        translation keeps orientation, so triangles are copied as they are)."""
        out = Mesh()
        for a, b, c in self.tris:
            out.tris.append(tuple(tuple(_r(x) for x in fn(p)) for p in (a, b, c)))
        return out

    def write_stl(self, path, name):
        header = ("asmc example mesh: " + name).encode("ascii")[:80].ljust(80, b" ")
        with open(path, "wb") as f:
            f.write(header)
            f.write(struct.pack("<I", len(self.tris)))
            for a, b, c in self.tris:
                n = _cross(_sub(b, a), _sub(c, a))
                length = math.sqrt(_dot(n, n)) or 1.0
                f.write(struct.pack("<3f", *(x / length for x in n)))
                for p in (a, b, c):
                    f.write(struct.pack("<3f", *p))
                f.write(b"\0\0")


def _point(axis, w, u_axis, u, v_axis, v):
    p = [0.0, 0.0, 0.0]
    p[axis] = w
    p[u_axis] = u
    p[v_axis] = v
    return tuple(_r(x) for x in p)


def holed_box(size, cells, holes, sub=3):
    """Box centred on the origin.

    size  -- (sx, sy, sz) in mm
    cells -- (nx, ny, nz): the grid along each axis; hole centres are cell
             centres
    holes -- list of dicts: {"axis": "z", "cell": (i, j, k), "r": 3.3,
             "depth": None (through) or mm, "from": +1 or -1 (blind holes:
             the face they open on)}; the cell index along the hole axis is
             ignored
    sub   -- edge subdivisions per cell edge (perimeter has 4*sub points)
    """
    half = [s / 2.0 for s in size]
    n = list(cells)

    def grid(axis, i):
        # the i-th subdivision coordinate along an axis, one formula for all
        # faces so shared vertices are identical
        return -half[axis] + size[axis] * i / (n[axis] * sub)

    hole_at = {}
    for h in holes:
        a = AXES.index(h["axis"])
        cell = list(h["cell"])
        cell[a] = 0
        faces = (1, -1) if h.get("depth") is None else (h.get("from", 1),)
        for side in faces:
            hole_at[(a, side, tuple(cell))] = h

    mesh = Mesh()
    for a in range(3):
        ua, va = [x for x in range(3) if x != a]
        for side in (1, -1):
            w = side * half[a]
            normal = [0.0, 0.0, 0.0]
            normal[a] = float(side)
            normal = tuple(normal)
            gridded = any(k[0] == a and k[1] == side for k in hole_at)
            if not gridded:
                _plain_face(mesh, a, w, ua, va, n, sub, grid, normal)
                continue
            for i in range(n[ua]):
                for j in range(n[va]):
                    cell = [0, 0, 0]
                    cell[ua] = i
                    cell[va] = j
                    h = hole_at.get((a, side, tuple(cell)))
                    _cell(mesh, a, w, ua, i, va, j, sub, grid, normal, h)
    for h in holes:
        _bore(mesh, h, size, n, sub, grid)
    return mesh


def _perimeter(ua, i, va, j, sub, grid):
    """Counter-clockwise (in u, v) boundary points of one cell."""
    u0, v0 = i * sub, j * sub
    pts = []
    for t in range(sub):
        pts.append((grid(ua, u0 + t), grid(va, v0)))
    for t in range(sub):
        pts.append((grid(ua, u0 + sub), grid(va, v0 + t)))
    for t in range(sub):
        pts.append((grid(ua, u0 + sub - t), grid(va, v0 + sub)))
    for t in range(sub):
        pts.append((grid(ua, u0), grid(va, v0 + sub - t)))
    return pts


def _circle(ua, i, va, j, sub, grid, radius):
    """Points on the hole circle, one per perimeter point, on the ray from
    the cell centre through it, so ring quads never cross. Holed cells must
    be square, or the points bunch up and the polygon cuts into the hole."""
    cu = (grid(ua, i * sub) + grid(ua, (i + 1) * sub)) / 2.0
    cv = (grid(va, j * sub) + grid(va, (j + 1) * sub)) / 2.0
    out = []
    for pu, pv in _perimeter(ua, i, va, j, sub, grid):
        du, dv = pu - cu, pv - cv
        length = math.hypot(du, dv)
        out.append((cu + radius * du / length, cv + radius * dv / length))
    return (cu, cv), out


def _cell(mesh, a, w, ua, i, va, j, sub, grid, normal, hole):
    per = _perimeter(ua, i, va, j, sub, grid)
    pts = [_point(a, w, ua, u, va, v) for u, v in per]
    (cu, cv), circ = _circle(ua, i, va, j, sub, grid, hole["r"] if hole else 0.0)
    m = len(pts)
    if hole is None:
        c = _point(a, w, ua, cu, va, cv)
        for k in range(m):
            mesh.add(c, pts[k], pts[(k + 1) % m], normal)
        return
    ring = [_point(a, w, ua, u, va, v) for u, v in circ]
    for k in range(m):
        k1 = (k + 1) % m
        mesh.quad(ring[k], ring[k1], pts[k1], pts[k], normal)


def _plain_face(mesh, a, w, ua, va, n, sub, grid, normal):
    """A face without holes: one fan over its whole subdivided boundary, so
    its edges still match the gridded faces next to it."""
    nu, nv = n[ua] * sub, n[va] * sub
    per = []
    for t in range(nu):
        per.append((grid(ua, t), grid(va, 0)))
    for t in range(nv):
        per.append((grid(ua, nu), grid(va, t)))
    for t in range(nu):
        per.append((grid(ua, nu - t), grid(va, nv)))
    for t in range(nv):
        per.append((grid(ua, 0), grid(va, nv - t)))
    pts = [_point(a, w, ua, u, va, v) for u, v in per]
    c = _point(a, w, ua, (grid(ua, 0) + grid(ua, nu)) / 2, va, (grid(va, 0) + grid(va, nv)) / 2)
    for k in range(len(pts)):
        mesh.add(c, pts[k], pts[(k + 1) % len(pts)], normal)


def _bore(mesh, h, size, n, sub, grid):
    a = AXES.index(h["axis"])
    ua, va = [x for x in range(3) if x != a]
    cell = h["cell"]
    i, j = cell[ua], cell[va]
    (cu, cv), circ = _circle(ua, i, va, j, sub, grid, h["r"])
    half = size[a] / 2.0
    depth = h.get("depth")
    if depth is None:
        w_open, w_end = half, -half
    else:
        side = h.get("from", 1)
        w_open, w_end = side * half, side * (half - depth)
    top = [_point(a, w_open, ua, u, va, v) for u, v in circ]
    bot = [_point(a, w_end, ua, u, va, v) for u, v in circ]
    m = len(top)
    for k in range(m):
        k1 = (k + 1) % m
        mid_u = (circ[k][0] + circ[k1][0]) / 2.0
        mid_v = (circ[k][1] + circ[k1][1]) / 2.0
        inward = [0.0, 0.0, 0.0]  # from the wall towards the axis: outside of the material
        inward[ua] = cu - mid_u
        inward[va] = cv - mid_v
        mesh.quad(top[k], top[k1], bot[k1], bot[k], tuple(inward))
    if depth is not None:
        floor = [0.0, 0.0, 0.0]
        floor[a] = 1.0 if w_open > w_end else -1.0  # the floor faces the opening
        c = _point(a, w_end, ua, cu, va, cv)
        for k in range(m):
            mesh.add(c, bot[k], bot[(k + 1) % m], tuple(floor))


def lathe(profile, axis="z", segments=24):
    """Solid of revolution about `axis` through the origin.

    profile -- [(t, r), ...] along the axis, starting and ending with r == 0,
               t increasing; consecutive points with equal t make flat
               shoulders, equal r make cylinders.
    """
    a = AXES.index(axis)
    ua, va = [x for x in range(3) if x != a]
    angles = [2 * math.pi * k / segments for k in range(segments)]

    def ring(t, r):
        return [_point(a, t, ua, r * math.cos(q), va, r * math.sin(q)) for q in angles]

    mesh = Mesh()
    for (t0, r0), (t1, r1) in zip(profile, profile[1:]):
        if r0 == 0 and r1 == 0:
            continue
        ring0, ring1 = ring(t0, r0), ring(t1, r1)
        # outward normal of the profile segment (t1 - t0, r1 - r0) rotated
        dt, dr = t1 - t0, r1 - r0
        for k in range(segments):
            k1 = (k + 1) % segments
            q = angles[k] + math.pi / segments
            out = [0.0, 0.0, 0.0]
            out[a] = -dr
            out[ua] = dt * math.cos(q)
            out[va] = dt * math.sin(q)
            out = tuple(out)
            if r0 == 0:
                mesh.add(ring0[0], ring1[k], ring1[k1], out)
            elif r1 == 0:
                mesh.add(ring0[k], ring0[k1], ring1[0], out)
            else:
                mesh.quad(ring0[k], ring0[k1], ring1[k1], ring1[k], out)
    return mesh


def box(size, center=(0.0, 0.0, 0.0)):
    """Plain box, a holed box without holes."""
    m = holed_box(size, (1, 1, 1), [], sub=1)
    return m.transformed(lambda p: (p[0] + center[0], p[1] + center[1], p[2] + center[2]))


def translated(mesh, d):
    return mesh.transformed(lambda p: (p[0] + d[0], p[1] + d[1], p[2] + d[2]))


def check_closed(mesh):
    """Every directed edge must meet its reverse exactly once: the mesh is
    closed and consistently oriented. Returns the number of bad edges."""
    count = {}
    for a, b, c in mesh.tris:
        for e in ((a, b), (b, c), (c, a)):
            count[e] = count.get(e, 0) + 1
    bad = 0
    for (p, q), k in count.items():
        if k != 1 or count.get((q, p), 0) != 1:
            bad += 1
    return bad


def signed_volume(mesh):
    v = 0.0
    for a, b, c in mesh.tris:
        v += _dot(a, _cross(b, c)) / 6.0
    return v
