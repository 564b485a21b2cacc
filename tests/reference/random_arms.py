"""Random, physically valid serial arms of 1 to 7 joints as model files.

random_arm_toml(n, seed): joints about or along random frame axes (Rx, Ry,
Rz, Tx, Ty, Tz, with -qN now and then), constant factors between them
(rotations by quarter turns and by arbitrary angles, translations along the
three axes), revolute ranges within +-170 deg, prismatic ones within 0..0.5 m,
and bodies that are boxes of random size, mass and orientation (so the
inertia about the centre of mass is positive definite and meets the triangle
inequality by construction).  Everything is drawn from
numpy.random.default_rng(seed): a seed always gives the same text.
"""

from __future__ import annotations

import numpy as np

from kr6gen.model import Model, parse_model


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def box_inertia(rng, m: float) -> np.ndarray:
    a, b, c = rng.uniform(0.05, 0.5, size=3)
    Ic = m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    R = _rotation(rng)
    return R @ Ic @ R.T


def random_arm_toml(n: int, seed: int, name: str | None = None) -> str:
    rng = np.random.default_rng(seed)
    factors, joints, links = [], [], []
    for j in range(n):
        for _ in range(int(rng.integers(0, 3))):
            kind = rng.choice(["Rx", "Ry", "Rz", "Tx", "Ty", "Tz"])
            if kind[0] == "R":
                arg = rng.choice(["pi/2", "-pi/2", "pi", _num(round(float(rng.uniform(-3, 3)), 6))])
            else:
                arg = _num(round(float(rng.uniform(-0.4, 0.4)), 4))
            factors.append(f"{kind}({arg})")
        prismatic = rng.random() < 0.25
        axis = rng.choice(["x", "y", "z"])
        sign = "-" if rng.random() < 0.2 else ""
        factors.append(f"{'T' if prismatic else 'R'}{axis}({sign}q{j + 1})")
        if prismatic:
            lo, hi = 0.0, round(float(rng.uniform(0.1, 0.5)), 3)
            joints.append(f'[[joints]]\nname = "q{j + 1}"\ntype = "prismatic"\nlower_m = {_num(lo)}\n'
                          f'upper_m = {_num(hi)}\nmax_speed_m_s = 0.5\nmax_accel_m_s2 = 2.0\n'
                          f'source = "random arm"\n')
        else:
            w = round(float(rng.uniform(60, 170)), 1)
            joints.append(f'[[joints]]\nname = "q{j + 1}"\nlower_deg = {_num(-w)}\n'
                          f'upper_deg = {_num(w)}\nmax_speed_deg_s = 120.0\n'
                          f'max_accel_deg_s2 = 300.0\nsource = "random arm"\n')
        m = round(float(rng.uniform(0.5, 10.0)), 3)
        com = [round(float(x), 4) for x in rng.uniform(-0.2, 0.2, 3)]
        I = box_inertia(rng, m)
        comps = ", ".join(f"{k} = {_num(I[a, b])}" for k, (a, b) in
                          (("xx", (0, 0)), ("yy", (1, 1)), ("zz", (2, 2)),
                           ("xy", (0, 1)), ("xz", (0, 2)), ("yz", (1, 2))))
        links.append(f'[[links]]\nname = "link {j + 1}"\nform = "central"\nframe = "joint"\n'
                     f'mass = {_num(m)}\ncom = {_vec(com)}\ninertia = {{ {comps} }}\n'
                     f'products = "tensor"\nsource = "random box"\n')
    factors.append(f"Tx({_num(round(float(rng.uniform(0.05, 0.3)), 4))})")
    out = [f'[robot]\nname = "{name or f"random arm n{n} s{seed}"}"\nprefix = "rnd{n}"\n'
           f'source = "tests/reference/random_arms.py, n = {n}, seed = {seed}"\n',
           "[chain]\nfactors = [" + ", ".join(f'"{f}"' for f in factors) + "]\n"
           'source = "random arm"\n', *joints,
           '[gravity]\nvector = [0.0, 0.0, -9.81]\nsource = "floor mounting"\n', *links]
    return "\n".join(out)


def random_arm(n: int, seed: int) -> Model:
    return parse_model(random_arm_toml(n, seed), f"random_arm_n{n}_s{seed}.toml")
