"""Minimal URDF parser and forward kinematics (numpy), used by the asset generators/checks.

Convention (URDF): T_child = T_parent * Trans(xyz) * Rz(yaw) Ry(pitch) Rx(roll) * Rot(axis, q);
prismatic joints translate along the axis; mimic: q = multiplier * q_master + offset.
"""
import xml.etree.ElementTree as ET
import numpy as np


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def axis_angle(axis, q):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * (k @ k)


def hom(R=None, t=None):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def _vec(s, default="0 0 0"):
    return np.array([float(v) for v in (s if s is not None else default).split()])


def origin_of(el):
    o = el.find("origin") if el is not None else None
    if o is None:
        return np.eye(4)
    return hom(rpy_matrix(*_vec(o.get("rpy"))), _vec(o.get("xyz")))


class Joint:
    def __init__(self, el):
        self.name = el.get("name")
        self.type = el.get("type")
        self.parent = el.find("parent").get("link")
        self.child = el.find("child").get("link")
        self.origin = origin_of(el)
        o = el.find("origin")
        self.xyz = _vec(o.get("xyz")) if o is not None else np.zeros(3)
        self.rpy = _vec(o.get("rpy")) if o is not None else np.zeros(3)
        a = el.find("axis")
        self.axis = _vec(a.get("xyz")) if a is not None else np.array([1.0, 0, 0])
        lim = el.find("limit")
        self.lower = float(lim.get("lower", 0)) if lim is not None else 0.0
        self.upper = float(lim.get("upper", 0)) if lim is not None else 0.0
        m = el.find("mimic")
        self.mimic = None
        if m is not None:
            self.mimic = (m.get("joint"), float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0)))
        self.el = el

    def local(self, q):
        if self.type in ("revolute", "continuous"):
            return self.origin @ hom(axis_angle(self.axis, q))
        if self.type == "prismatic":
            return self.origin @ hom(t=self.axis / np.linalg.norm(self.axis) * q)
        return self.origin


class Shape:
    """A collision primitive in its link frame."""

    def __init__(self, kind, T, **p):
        self.kind, self.T, self.p = kind, T, p


class Urdf:
    def __init__(self, path):
        self.root = ET.parse(path).getroot()
        self.joints = [Joint(j) for j in self.root.findall("joint")]
        self.jmap = {j.name: j for j in self.joints}
        self.links = [l.get("name") for l in self.root.findall("link")]
        children = {j.child for j in self.joints}
        roots = [l for l in self.links if l not in children]
        assert len(roots) == 1, roots
        self.base = roots[0]
        self.shapes = {}
        for l in self.root.findall("link"):
            out = []
            for c in l.findall("collision"):
                g = c.find("geometry")[0]
                T = origin_of(c)
                if g.tag == "box":
                    out.append(Shape("box", T, size=_vec(g.get("size"))))
                elif g.tag == "sphere":
                    out.append(Shape("sphere", T, radius=float(g.get("radius"))))
                elif g.tag in ("cylinder", "capsule"):
                    out.append(Shape(g.tag, T, radius=float(g.get("radius")), length=float(g.get("length"))))
                else:
                    out.append(Shape(g.tag, T))
            self.shapes[l.get("name")] = out

    def actuated(self):
        return [j.name for j in self.joints if j.type != "fixed" and j.mimic is None]

    def joint_values(self, q):
        vals = {}
        for j in self.joints:
            if j.type == "fixed":
                continue
            if j.mimic is None:
                vals[j.name] = q.get(j.name, 0.0)
        for j in self.joints:
            if j.mimic is not None:
                m, mul, off = j.mimic
                vals[j.name] = mul * vals[m] + off
        return vals

    def fk(self, q=None, root=None):
        """Link poses (4x4) relative to `root` (default: the URDF base)."""
        vals = self.joint_values(q or {})
        T = {self.base: np.eye(4)}
        pending = list(self.joints)
        while pending:
            rest = []
            for j in pending:
                if j.parent in T:
                    T[j.child] = T[j.parent] @ j.local(vals.get(j.name, 0.0))
                else:
                    rest.append(j)
            assert len(rest) < len(pending)
            pending = rest
        if root is not None:
            inv = np.linalg.inv(T[root])
            T = {k: inv @ v for k, v in T.items()}
        return T

    def subtree(self, link):
        out, stack = [], [link]
        while stack:
            l = stack.pop()
            out.append(l)
            stack += [j.child for j in self.joints if j.parent == l]
        return out


def sample_shape(shape, n=400, rng=None):
    """Points on the surface of a primitive, in its link frame."""
    rng = rng or np.random.default_rng(0)
    k, p = shape.kind, shape.p
    if k == "sphere":
        v = rng.normal(size=(n, 3))
        pts = v / np.linalg.norm(v, axis=1, keepdims=True) * p["radius"]
    elif k == "box":
        u = rng.uniform(-0.5, 0.5, size=(n, 3)) * p["size"]
        ax = rng.integers(0, 3, n)
        sgn = rng.choice([-0.5, 0.5], n)
        u[np.arange(n), ax] = sgn * p["size"][ax]
        pts = u
    elif k in ("cylinder", "capsule"):
        r, L = p["radius"], p["length"]
        t = rng.uniform(0, 2 * np.pi, n)
        z = rng.uniform(-L / 2, L / 2, n)
        pts = np.stack([r * np.cos(t), r * np.sin(t), z], 1)
        if k == "capsule":
            v = rng.normal(size=(n // 2, 3))
            v = v / np.linalg.norm(v, axis=1, keepdims=True) * r
            v[:, 2] += np.where(v[:, 2] > 0, L / 2, -L / 2)
            pts = np.vstack([pts, v])
    else:
        return np.zeros((0, 3))
    return pts @ shape.T[:3, :3].T + shape.T[:3, 3]


def inside_depth(shape, pts):
    """Penetration depth (>0 inside) of points (link frame of shape) into the primitive."""
    Ti = np.linalg.inv(shape.T)
    x = pts @ Ti[:3, :3].T + Ti[:3, 3]
    k, p = shape.kind, shape.p
    if k == "sphere":
        return p["radius"] - np.linalg.norm(x, axis=1)
    if k == "box":
        h = p["size"] / 2
        return np.min(h - np.abs(x), axis=1)
    if k == "cylinder":
        return np.minimum(p["radius"] - np.linalg.norm(x[:, :2], axis=1), p["length"] / 2 - np.abs(x[:, 2]))
    if k == "capsule":
        z = np.clip(x[:, 2], -p["length"] / 2, p["length"] / 2)
        d = x.copy()
        d[:, 2] -= z
        return p["radius"] - np.linalg.norm(d, axis=1)
    return np.full(len(pts), -np.inf)
