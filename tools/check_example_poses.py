#!/usr/bin/env python3
"""Checks the geometry of an example assembly, independently of asmc.

For a .asm file (the subset of the language the examples use) this script

1. enumerates the correct states the way docs/language.md#correct-states defines them (sets
   of done steps closed under `after`; a step needs its target parts placed
   and its target and `occupies` mounts free, so alternatives that use the
   same mounts exclude each other), and reports their number and, with
   --codes, each state's presence vector in declaration order;
2. poses every part by the mating formula of §3,
   T_P = T_Q * F_N * Rx(180deg) * Rz(turned) * inverse(F_M);
3. checks that every mount lies on its part's surface and faces outward:
   some flat surface patch whose plane holds the mount origin has `facing`
   as its outward normal (a hole's opening, a pin's shoulder), or, on a
   curved surface, the origin is on the surface with the part behind it;
4. checks that no two parts of any final state overlap by more than
   --tolerance mm (default 1): points sampled on one part's surface that lie
   inside the other part must be within the tolerance of its surface.

It needs numpy. Usage:
  python3 tools/check_example_poses.py examples/drawer/drawer.asm [--codes]
Exit status 0 when every check passes, 1 otherwise.
"""

import argparse
import math
import os
import re
import struct
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import meshgen  # noqa: E402

# ---------------------------------------------------------------- parsing

TOKEN = re.compile(
    r"""(?P<ws>\s+|//[^\n]*|/\*.*?\*/)
      | (?P<str>"(?:[^"\\\n]|\\.)*")
      | (?P<num>-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?(?:mm|cm|m|deg|rad|px|%)?(?![A-Za-z0-9_]))
      | (?P<axis>[+-][xyz](?![A-Za-z0-9_]))
      | (?P<id>[A-Za-z_][A-Za-z0-9_]*)
      | (?P<sym>[{}()\[\],.:=<>!]+?)""",
    re.S | re.X,
)

LENGTH = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def tokenize(text):
    out, pos = [], 0
    while pos < len(text):
        m = TOKEN.match(text, pos)
        if not m:
            raise SystemExit(f"cannot tokenize at {text[pos:pos + 30]!r}")
        pos = m.end()
        if m.lastgroup != "ws":
            out.append((m.lastgroup, m.group()))
    return out


class Parser:
    def __init__(self, tokens):
        self.t, self.i = tokens, 0

    def peek(self, k=0):
        return self.t[self.i + k] if self.i + k < len(self.t) else (None, None)

    def next(self):
        tok = self.t[self.i]
        self.i += 1
        return tok

    def expect(self, value):
        kind, v = self.next()
        if v != value:
            raise SystemExit(f"expected {value!r}, got {v!r}")

    def accept(self, value):
        if self.peek()[1] == value:
            self.i += 1
            return True
        return False

    def number(self, unit_scale):
        kind, v = self.next()
        m = re.match(r"(-?[\d.eE+-]+?)(mm|cm|m|deg|rad|px|%)?$", v)
        x, unit = float(m.group(1)), m.group(2)
        if unit in LENGTH:
            return x * LENGTH[unit]
        if unit == "deg":
            return math.radians(x)
        if unit in ("rad", "px", "%"):
            return x
        return x * unit_scale

    def vec(self, s):
        self.expect("(")
        x = self.number(s)
        self.expect(",")
        y = self.number(s)
        self.expect(",")
        z = self.number(s)
        self.expect(")")
        return np.array([x, y, z])

    def inst(self):
        name = self.next()[1]
        if self.accept("["):
            idx = int(self.next()[1])
            self.expect("]")
            return f"{name}[{idx}]"
        return name

    def mref(self):
        parts = [self.inst()]
        while self.accept("."):
            parts.append(self.next()[1])
        return parts

    def skip_block(self):
        self.expect("{")
        depth = 1
        while depth:
            v = self.next()[1]
            depth += v == "{"
            depth -= v == "}"


AXIS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def parse_asm(path):
    p = Parser(tokenize(open(path, encoding="utf-8").read()))
    model = {"connectors": set(), "parts": {}, "order": [], "partitions": {}, "steps": [], "start": None}
    while p.peek()[1] == "use":
        p.next()
        p.next()
    p.expect("assembly")
    p.next()
    p.expect("{")
    scale = 1.0
    while not p.accept("}"):
        kw = p.next()[1]
        if kw == "title":
            p.next()
        elif kw == "units":
            scale = LENGTH[p.next()[1]]
        elif kw == "connector":
            a = p.next()[1]
            p.expect("fits")
            model["connectors"].add((a, p.next()[1]))
        elif kw == "symmetry":
            p.next()
            p.next()
            p.expect("=")
            p.number(scale)
        elif kw == "part":
            parse_part(p, model, scale, os.path.dirname(path))
        elif kw == "partition":
            name = p.next()[1]
            p.expect("{")
            members = [p.inst()]
            while p.accept(","):
                members.append(p.inst())
            p.expect("}")
            model["partitions"][name] = members
        elif kw == "start":
            model["start"] = p.inst()
            if p.accept("at") or p.accept("rotated"):
                raise SystemExit("start placement is not supported by this checker")
        elif kw == "step":
            parse_step(p, model, scale)
        elif kw in ("errors", "render"):
            p.skip_block()
        else:
            raise SystemExit(f"unexpected {kw!r}")
    return model


def parse_part(p, model, scale, base_dir):
    name = p.next()[1]
    count = None
    if p.accept("["):
        count = int(p.next()[1])
        p.expect("]")
    p.expect("{")
    part = {"geometry": None, "type": name, "mounts": {}}
    while not p.accept("}"):
        kw = p.next()[1]
        if kw == "shape":
            kind = p.next()[1]
            p.expect("(")
            args = []
            while not p.accept(")"):
                if p.peek(1)[1] == ":":
                    p.next()
                    p.next()
                args.append(p.number(scale))
                p.accept(",")
            part["geometry"] = (kind, args)
        elif kw == "mesh":
            part["geometry"] = ("mesh", os.path.join(base_dir, p.next()[1].strip('"')))
        elif kw == "type":
            part["type"] = p.next()[1]
        elif kw == "mount":
            mid = p.next()[1]
            p.expect(":")
            kind = p.next()[1]
            p.expect("at")
            at = p.vec(scale)
            p.expect("facing")
            if p.peek()[0] == "axis":
                facing = np.array(AXIS[p.next()[1]], dtype=float)
            else:
                facing = p.vec(1.0)
            roll = p.number(1.0) if p.accept("roll") else 0.0
            part["mounts"][mid] = {"kind": kind, "at": at, "facing": facing, "roll": roll}
        else:
            raise SystemExit(f"part {name}: unexpected {kw!r}")
    names = [name] if count is None else [f"{name}[{i}]" for i in range(count)]
    for n in names:
        model["parts"][n] = part
        model["order"].append(n)


def parse_step(p, model, scale):
    sid = p.next()[1]
    if p.peek()[0] == "str":
        p.next()
    after = None
    if p.accept("after"):
        after = [p.next()[1]]
        while p.accept(","):
            after.append(p.next()[1])
    if after is None:
        after = [model["steps"][-1]["id"]] if model["steps"] else []
    p.expect("{")
    matings, labels = [], []
    while not p.accept("}"):
        kw = p.next()[1]
        if kw == "label":
            labels.append(p.next()[1])
            continue
        if kw != "mount":
            raise SystemExit(f"step {sid}: unexpected {kw!r}")
        own = p.mref()
        p.expect("on")
        target = p.mref()
        turned, occupies = 0.0, []
        if p.accept("turned"):
            turned = p.number(1.0)
        if p.accept("occupies"):
            occupies.append(p.mref())
            while p.accept(","):
                occupies.append(p.mref())
        matings.append({"own": own, "target": target, "turned": turned, "occupies": occupies})
    model["steps"].append({"id": sid, "after": [a for a in after if a != "start"], "matings": matings, "labels": labels})


# --------------------------------------------------------------- semantics


def resolve_mref(model, ref):
    """`part.mount` or `partition.member.mount` -> (instance, mount)."""
    if len(ref) == 3:
        if ref[0] not in model["partitions"] or ref[1] not in model["partitions"][ref[0]]:
            raise SystemExit(f"{'.'.join(ref)}: not a member of a partition")
        ref = ref[1:]
    inst, mount = ref
    if inst not in model["parts"]:
        raise SystemExit(f"unknown part {inst}")
    if mount not in model["parts"][inst]["mounts"]:
        raise SystemExit(f"unknown mount {inst}.{mount}")
    return inst, mount


def check_semantics(model):
    errors = []
    kinds = {k for pair in model["connectors"] for k in pair}
    for name, part in model["parts"].items():
        if part["geometry"] is None:
            errors.append(f"{name}: no geometry")
        for mid, m in part["mounts"].items():
            if m["kind"] not in kinds:
                errors.append(f"{name}.{mid}: kind {m['kind']} is in no connector")
    ids = [s["id"] for s in model["steps"]]
    for s in model["steps"]:
        for a in s["after"]:
            if a not in ids:
                errors.append(f"step {s['id']}: unknown step {a} in after")
        for mt in s["matings"]:
            own = resolve_mref(model, mt["own"])
            tgt = resolve_mref(model, mt["target"])
            mt["own_r"], mt["target_r"] = own, tgt
            mt["occ_r"] = [resolve_mref(model, o) for o in mt["occupies"]]
            ka = model["parts"][own[0]]["mounts"][own[1]]["kind"]
            kb = model["parts"][tgt[0]]["mounts"][tgt[1]]["kind"]
            if (ka, kb) not in model["connectors"]:
                errors.append(f"step {s['id']}: {ka} does not fit {kb}")
    # after cycle
    graph = {s["id"]: s["after"] for s in model["steps"]}
    state = {}

    def visit(n, stack):
        if state.get(n) == 1:
            errors.append(f"after cycle through {n}")
            return
        if state.get(n) == 2:
            return
        state[n] = 1
        for a in graph.get(n, []):
            visit(a, stack + [n])
        state[n] = 2

    for n in graph:
        visit(n, [])
    return errors


# ------------------------------------------------------------------ frames


def mount_frame(m):
    """4x4 frame of a mount: origin at the point, +z along facing, +x the
    part's +z projected on the plane normal to facing (+x near +-z), turned
    by roll."""
    z = m["facing"] / np.linalg.norm(m["facing"])
    if abs(z[2]) >= math.cos(math.radians(25)):
        x = np.array([1.0, 0.0, 0.0])
    else:
        x = np.array([0.0, 0.0, 1.0])
    x = x - z * np.dot(x, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(m["roll"]), math.sin(m["roll"])
    x, y = c * x + s * y, -s * x + c * y
    f = np.eye(4)
    f[:3, 0], f[:3, 1], f[:3, 2], f[:3, 3] = x, y, z, m["at"]
    return f


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def mate(t_q, f_n, f_m, turned):
    return t_q @ f_n @ rot_x(math.pi) @ rot_z(turned) @ np.linalg.inv(f_m)


# ------------------------------------------------------------------ states


def enumerate_states(model, limit=20000):
    """Breadth-first over sets of done steps. Returns {frozenset(steps):
    {instance: pose}}."""
    start = model["start"]
    steps = {s["id"]: s for s in model["steps"]}
    init = (frozenset(), {start: np.eye(4)}, frozenset())
    seen = {frozenset(): init}
    frontier = [init]
    while frontier:
        nxt = []
        for done, poses, occupied in frontier:
            for sid, s in steps.items():
                if sid in done or any(a not in done for a in s["after"]):
                    continue
                res = apply_step(model, s, poses, occupied)
                if res is None:
                    continue
                key = done | {sid}
                if key not in seen:
                    seen[key] = (key, res[0], res[1])
                    nxt.append(seen[key])
                    if len(seen) > limit:
                        raise SystemExit("too many states")
        frontier = nxt
    return {k: v[1] for k, v in seen.items()}, {k: v[2] for k, v in seen.items()}


def apply_step(model, s, poses, occupied):
    poses, occupied = dict(poses), set(occupied)
    for mt in s["matings"]:
        own, tgt = mt["own_r"], mt["target_r"]
        if own[0] in poses or tgt[0] not in poses:
            return None
        for m in [tgt, own] + mt["occ_r"]:
            if m in occupied:
                return None
            occupied.add(m)
        f_n = mount_frame(model["parts"][tgt[0]]["mounts"][tgt[1]])
        f_m = mount_frame(model["parts"][own[0]]["mounts"][own[1]])
        poses[own[0]] = mate(poses[tgt[0]], f_n, f_m, mt["turned"])
    return poses, frozenset(occupied)


# ---------------------------------------------------------------- geometry


def read_stl(path):
    data = open(path, "rb").read()
    if data[:5] == b"solid" and b"facet" in data[:300]:
        nums = re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", data)
        return np.array(nums, dtype=float).reshape(-1, 3, 3)
    (n,) = struct.unpack_from("<I", data, 80)
    tri = np.frombuffer(data, dtype=np.dtype([("n", "<3f4"), ("v", "<9f4"), ("a", "<u2")]), count=n, offset=84)
    return tri["v"].astype(float).reshape(-1, 3, 3)


def primitive(kind, args):
    if kind == "box":
        return np.array(meshgen.box(tuple(args)).tris, dtype=float)
    if kind == "cylinder":
        r, h = args
        return np.array(meshgen.lathe([(-h / 2, 0), (-h / 2, r), (h / 2, r), (h / 2, 0)], segments=48).tris)
    if kind == "sphere":
        (r,) = args
        prof = [(r * math.cos(math.pi - math.pi * k / 24) * 1.0, r * math.sin(math.pi * k / 24)) for k in range(25)]
        prof[0], prof[-1] = (-r, 0.0), (r, 0.0)
        return np.array(meshgen.lathe(prof, segments=48).tris)
    raise SystemExit(f"unknown shape {kind}")


def part_mesh(part, cache):
    key = repr(part["geometry"])
    if key not in cache:
        kind, arg = part["geometry"]
        cache[key] = read_stl(arg) if kind == "mesh" else primitive(kind, arg)
    return cache[key]


def transform(tris, pose):
    return tris @ pose[:3, :3].T + pose[:3, 3]


def inside(points, tris):
    """Ray parity along a fixed skew direction (Moller-Trumbore)."""
    d = np.array([0.5773, 0.5774, 0.5775])
    d /= np.linalg.norm(d)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    h = np.cross(d, e2)
    a = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(a) > 1e-12
    v0, e1, e2, h, a = v0[ok], e1[ok], e2[ok], h[ok], a[ok]
    res = np.zeros(len(points), dtype=bool)
    for i in range(0, len(points), 512):
        p = points[i:i + 512]
        s = p[:, None, :] - v0[None]
        u = np.einsum("pij,ij->pi", s, h) / a
        q = np.cross(s, e1[None])
        v = np.einsum("j,pij->pi", d, q) / a
        t = np.einsum("pij,ij->pi", q, e2) / a
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        res[i:i + 512] = hit.sum(axis=1) % 2 == 1
    return res


def dist_to_mesh(points, tris):
    """Exact point-triangle distance (closest point by region tests)."""
    best = np.full(len(points), np.inf)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    for i in range(0, len(points), 256):
        p = points[i:i + 256][:, None, :]
        ab, ac, ap = b - a, c - a, p - a
        d1, d2 = np.einsum("ij,pij->pi", ab, ap), np.einsum("ij,pij->pi", ac, ap)
        bp = p - b
        d3, d4 = np.einsum("ij,pij->pi", ab, bp), np.einsum("ij,pij->pi", ac, bp)
        cp = p - c
        d5, d6 = np.einsum("ij,pij->pi", ab, cp), np.einsum("ij,pij->pi", ac, cp)
        va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
        denom = va + vb + vc
        denom = np.where(np.abs(denom) < 1e-18, 1e-18, denom)
        v, w = vb / denom, vc / denom
        q = a + v[..., None] * ab + w[..., None] * ac  # interior projection

        def seg(x, y, px):
            xy = y - x
            t = np.clip(np.einsum("pij,ij->pi", px - x, xy) / np.maximum(np.einsum("ij,ij->i", xy, xy), 1e-18), 0, 1)
            return x + t[..., None] * xy

        cands = [q, seg(a, b, p), seg(b, c, p), seg(a, c, p)]
        interior = (va >= 0) & (vb >= 0) & (vc >= 0)
        dq = np.linalg.norm(p - q, axis=-1)
        de = np.min([np.linalg.norm(p - x, axis=-1) for x in cands[1:]], axis=0)
        dist = np.where(interior, np.minimum(dq, de), de)
        best[i:i + 256] = dist.min(axis=1)
    return best


def surface_samples(tris, spacing, lo, hi):
    """Deterministic samples on every triangle that touches the box lo..hi."""
    tmin, tmax = tris.min(axis=1), tris.max(axis=1)
    keep = np.all(tmax >= lo, axis=1) & np.all(tmin <= hi, axis=1)
    pts = []
    for t in tris[keep]:
        longest = max(np.linalg.norm(t[1] - t[0]), np.linalg.norm(t[2] - t[1]), np.linalg.norm(t[0] - t[2]))
        k = max(1, int(math.ceil(longest / spacing)))
        for i in range(k + 1):
            for j in range(k + 1 - i):
                u, v = (i + 1 / 3) / (k + 1), (j + 1 / 3) / (k + 1)
                pts.append(t[0] + u * (t[1] - t[0]) + v * (t[2] - t[0]))
    pts = np.array(pts).reshape(-1, 3)
    if len(pts):
        pts = pts[np.all(pts >= lo, axis=1) & np.all(pts <= hi, axis=1)]
    return pts


def overlap_depth(ta, tb, spacing=1.5):
    lo = np.maximum(ta.reshape(-1, 3).min(0), tb.reshape(-1, 3).min(0))
    hi = np.minimum(ta.reshape(-1, 3).max(0), tb.reshape(-1, 3).max(0))
    if np.any(hi - lo < -1e-9):
        return 0.0
    worst = 0.0
    for x, y in ((ta, tb), (tb, ta)):
        pts = surface_samples(x, spacing, lo - 1e-6, hi + 1e-6)
        if not len(pts):
            continue
        ins = inside(pts, y)
        if ins.any():
            worst = max(worst, float(dist_to_mesh(pts[ins], y).max()))
    return worst


def check_mount_surfaces(model, cache):
    problems = []
    done = set()
    for name, part in model["parts"].items():
        key = id(part)
        if key in done:
            continue
        done.add(key)
        tris = part_mesh(part, cache)
        n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        n /= np.linalg.norm(n, axis=1)[:, None]
        for mid, m in part["mounts"].items():
            f = m["facing"] / np.linalg.norm(m["facing"])
            coplanar = (n @ f > 0.999) & (np.abs(np.einsum("ij,ij->i", tris[:, 0] - m["at"], n)) < 0.01)
            if not coplanar.any():
                # a curved surface (a sphere's pole): the point is on the
                # surface, outside along `facing` and inside against it
                on = dist_to_mesh(m["at"][None], tris)[0] < 0.01
                probe = inside(np.array([m["at"] + 0.5 * f, m["at"] - 0.5 * f]), tris)
                if not (on and not probe[0] and probe[1]):
                    problems.append(f"{name}.{mid}: no outward surface facing {f} through {m['at']}")
                continue
            d = dist_to_mesh(m["at"][None], tris[coplanar])[0]
            if d > 6.0:
                problems.append(f"{name}.{mid}: nearest matching surface is {d:.1f} mm away")
    return problems


# -------------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--codes", action="store_true", help="print each state's presence vector")
    ap.add_argument("--tolerance", type=float, default=1.0, help="allowed overlap in mm")
    args = ap.parse_args()

    model = parse_asm(args.file)
    failures = check_semantics(model)
    for e in failures:
        print("error:", e)
    if failures:
        return 1
    poses, occupied = enumerate_states(model)
    order = model["order"]
    print(f"{len(poses)} correct states, {len(model['steps'])} steps, {len(order)} parts")
    used = set().union(*poses.keys())
    for s in model["steps"]:
        if s["id"] not in used:
            failures.append(f"step {s['id']} is never possible")
    placed = set().union(*(p.keys() for p in poses.values()))
    for n in order:
        if n not in placed:
            failures.append(f"part {n} is never placed")
    if args.codes:
        codes = sorted({"".join("1" if n in p else "0" for n in order) for p in poses.values()})
        for c in codes:
            print("state", c)
    for s in model["steps"]:
        if s["labels"]:
            closure, todo = set(), [s["id"]]
            steps = {x["id"]: x for x in model["steps"]}
            while todo:
                x = todo.pop()
                if x not in closure:
                    closure.add(x)
                    todo.extend(steps[x]["after"])
            p = poses.get(frozenset(closure))
            if p is None:
                failures.append(f"step {s['id']}: its label names no state")
            else:
                code = "".join("1" if n in p else "0" for n in order)
                print(f"label {' '.join(s['labels'])} (step {s['id']}): state {code}")

    cache = {}
    failures += check_mount_surfaces(model, cache)

    steps = {s["id"]: s for s in model["steps"]}
    finals = []
    for done, p in poses.items():
        grow = any(
            sid not in done and all(a in done for a in s["after"]) and apply_step(model, s, p, occupied[done])
            for sid, s in steps.items()
        )
        if not grow:
            finals.append((done, p))
    print(f"{len(finals)} final state(s)")
    checked = {}
    for done, p in sorted(finals, key=lambda x: sorted(x[0])):
        names = sorted(p)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                key = (a, b, tuple(np.round(p[a], 6).ravel()), tuple(np.round(p[b], 6).ravel()))
                if key in checked:
                    continue
                ta = transform(part_mesh(model["parts"][a], cache), p[a])
                tb = transform(part_mesh(model["parts"][b], cache), p[b])
                depth = overlap_depth(ta, tb)
                checked[key] = depth
                if depth > args.tolerance:
                    failures.append(f"{a} and {b} overlap by {depth:.2f} mm")
    print(f"{len(checked)} part pairs checked, deepest overlap {max(checked.values(), default=0):.3f} mm")
    for n in order:
        pose_set = {tuple(np.round(p[n][:3, 3], 4)) for p in poses.values() if n in p}
        print(f"  {n}: centre at {', '.join(str(tuple(float(x) for x in c)) for c in sorted(pose_set))}")
    for f in failures:
        print("FAIL:", f)
    print("ok" if not failures else f"{len(failures)} problem(s)")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
