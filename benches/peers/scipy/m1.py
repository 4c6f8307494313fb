"""M-I calibration of a Gough-Stewart platform with scipy.optimize.least_squares,
written as a careful user would: it reads hexcal's robot file (TOML) and
measurement file (CSV), fixes the frame convention as hexcal does (A1 fixed,
A2 on the line A1 A2, A3 in the plane A1 A2 A3; the same for B1, B2, B3),
evaluates all residuals at once with numpy, and lets least_squares take finite
differences. Prints the identified parameters as `name,value` (mm, deg) and
the solve time on stderr.

Usage: python3 m1.py ROBOT.toml DATA.csv
"""

import sys
import time
import tomllib

import numpy as np
from scipy.optimize import least_squares

DEG = np.pi / 180.0


def euler(a):
    """Rz(a0) Ry(a1) Rx(a2) for angles of shape (..., 3), radians."""
    cz, sz = np.cos(a[..., 0]), np.sin(a[..., 0])
    cy, sy = np.cos(a[..., 1]), np.sin(a[..., 1])
    cx, sx = np.cos(a[..., 2]), np.sin(a[..., 2])
    r = np.empty(a.shape[:-1] + (3, 3))
    r[..., 0, 0] = cz * cy
    r[..., 0, 1] = cz * sy * sx - sz * cx
    r[..., 0, 2] = cz * sy * cx + sz * sx
    r[..., 1, 0] = sz * cy
    r[..., 1, 1] = sz * sy * sx + cz * cx
    r[..., 1, 2] = sz * sy * cx - cz * sx
    r[..., 2, 0] = -sy
    r[..., 2, 1] = cy * sx
    r[..., 2, 2] = cy * cx
    return r


def read_robot(path):
    with open(path, "rb") as f:
        t = tomllib.load(f)
    legs = t["leg"]
    a = np.array([leg["a"] for leg in legs], float)
    b = np.array([leg["b"] for leg in legs], float)
    l = np.array([leg["l"] for leg in legs], float)
    gain = np.array([leg.get("gain", 1.0) for leg in legs], float)
    tg = t["target"]
    target = np.concatenate(
        [tg["a0"], np.radians(tg["ra0"]), tg["b0"], np.radians(tg["rb0"])]
    )
    return a, b, l, gain, target


def read_data(path):
    with open(path) as f:
        lines = [ln for ln in f if ln.strip() and not ln.startswith("#")]
    header = lines[0].strip().split(",")
    values = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    col = {name: k for k, name in enumerate(header)}
    legs = values[:, [col[f"L{i}"] for i in range(1, 7)]]
    t0 = values[:, [col["x"], col["y"], col["z"]]]
    r0 = euler(np.radians(values[:, [col["rz"], col["ry"], col["rx"]]]))
    return legs, t0, r0


def gauge(p):
    """Bases of the frame convention: A2 on the line, A3 in the plane."""
    u = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    n = np.cross(u, p[2] - p[0])
    n /= np.linalg.norm(n)
    return u, np.stack([u, np.cross(n, u)])


class Model:
    def __init__(self, robot_path, data_path):
        self.a0, self.b0, self.l0, self.gain, self.t0 = read_robot(robot_path)
        self.legs, self.T0, self.R0 = read_data(data_path)
        self.ua, self.pa = gauge(self.a0)
        self.ub, self.pb = gauge(self.b0)

    # Unknowns: a2 (1), a3 (2), a4..a6 (9), the same for b (12), l (6),
    # target frames (12): 42.
    def unpack(self, x):
        a = self.a0.copy()
        b = self.b0.copy()
        a[1] += x[0] * self.ua
        a[2] += x[1:3] @ self.pa
        a[3:] += x[3:12].reshape(3, 3)
        b[1] += x[12] * self.ub
        b[2] += x[13:15] @ self.pb
        b[3:] += x[15:24].reshape(3, 3)
        l = self.l0 + x[24:30]
        tg = self.t0 + x[30:42]
        return a, b, l, tg

    def residuals(self, x):
        a, b, l, tg = self.unpack(x)
        ra0, rb0 = euler(tg[3:6]), euler(tg[9:12])
        r = ra0 @ self.R0 @ rb0.T  # (N, 3, 3): platform orientation
        p = tg[0:3] + self.T0 @ ra0.T - r @ tg[6:9]  # (N, 3)
        bi = p[:, None, :] + np.einsum("nij,kj->nki", r, b)  # (N, 6, 3)
        length = np.linalg.norm(bi - a[None], axis=2)
        return (length - (self.gain * self.legs + l)).ravel()


def main():
    m = Model(sys.argv[1], sys.argv[2])
    t = time.perf_counter()
    # Tight enough that the parameters agree with hexcal's within 1e-6 mm
    # on noise-free data.
    sol = least_squares(m.residuals, np.zeros(42), method="lm", x_scale="jac",
                        ftol=1e-12, xtol=1e-10, gtol=1e-12)
    secs = time.perf_counter() - t
    print(f"scipy: {len(m.legs)} poses, {sol.nfev} evaluations, cost {sol.cost:.3e}, "
          f"solve {secs:.3f} s, {sol.message}", file=sys.stderr)
    a, b, l, tg = m.unpack(sol.x)
    for i in range(6):
        for k, c in enumerate("xyz"):
            print(f"a{i + 1}.{c},{float(a[i, k])!r}")
        for k, c in enumerate("xyz"):
            print(f"b{i + 1}.{c},{float(b[i, k])!r}")
        print(f"l{i + 1},{float(l[i])!r}")
    names = [("a0", 1.0, "xyz"), ("ra0", 1 / DEG, ["az", "ay", "ax"]),
             ("b0", 1.0, "xyz"), ("rb0", 1 / DEG, ["az", "ay", "ax"])]
    for j, (name, f, comps) in enumerate(names):
        for k, c in enumerate(comps):
            print(f"{name}.{c},{float(tg[3 * j + k] * f)!r}")
    return 0 if sol.success else 1


if __name__ == "__main__":
    sys.exit(main())
