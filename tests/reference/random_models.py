"""Random, physically valid model files with the KR 6 chain shape.

random_model_toml(seed) writes a model file (the schema of kr6gen/robots/kr6.toml)
with random lengths, joint limits, inertias (central form, random frames) and,
for most seeds, a payload; random_model(seed) parses it with kr6gen's own
validator.  Everything is drawn from numpy.random.default_rng(seed), so a seed
always gives the same text.  Even seeds mount the arm on the floor (gravity
(0, 0, -9.81)); odd seeds draw a random gravity direction of the same size.
"""

from __future__ import annotations

import numpy as np

from kr6gen.model import Model, parse_model

KR6_CHAIN = ["Rz(q1)", "Tz(L1)", "Tx(L2)", "Rx(pi/2)", "Rz(pi/2)", "Rz(q2)", "Tx(L3)",
             "Rz(-pi/2)", "Rz(q3)", "Tx(L4)"]


def _num(x: float) -> str:
    return repr(float(x))  # shortest round-trip form; valid TOML (e.g. 0.25, 1e-05)


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _inertia(I: np.ndarray) -> str:
    return ("{ " + ", ".join(f"{k} = {_num(I[i, j])}" for k, (i, j) in
                             (("xx", (0, 0)), ("yy", (1, 1)), ("zz", (2, 2)),
                              ("xy", (0, 1)), ("xz", (0, 2)), ("yz", (1, 2)))) + " }")


def body_toml(table: str, name: str, frame: str, mass: float, com, inertia=None) -> str:
    """One [[links]] or [payload] table in the central form (products = "tensor");
    inertia None makes a point mass (allowed for the payload only)."""
    lines = [f"[{table}]" if table == "payload" else f"[[{table}]]",
             f'name = "{name}"', 'form = "central"', f'frame = "{frame}"',
             f"mass = {_num(mass)}", f"com = {_vec(com)}"]
    if inertia is not None:
        I = 0.5 * (np.asarray(inertia, float) + np.asarray(inertia, float).T)
        lines += [f"inertia = {_inertia(I)}", 'products = "tensor"']
    lines.append('source = "test"')
    return "\n".join(lines) + "\n"


def model_toml(lengths: dict[str, float], chain: list[str], links: list[str],
               payload: str | None = None, gravity=(0.0, 0.0, -9.81),
               limits_deg=((-170.0, 170.0),) * 3, name: str = "test arm") -> str:
    """A complete model file; links / payload are body_toml() tables."""
    out = [f'[robot]\nname = "{name}"\nprefix = "tst"\n', "[lengths]"]
    out += [f'{k} = {{ value = {_num(v)}, source = "test" }}' for k, v in lengths.items()]
    out.append("\n[chain]\nfactors = [" + ", ".join(f'"{f}"' for f in chain) + "]\n")
    for i, (lo, hi) in enumerate(limits_deg):
        out.append(f'[[joints]]\nname = "q{i + 1}"\nlower_deg = {_num(lo)}\n'
                   f"upper_deg = {_num(hi)}\nmax_speed_deg_s = 156.0\n"
                   f'max_accel_deg_s2 = 300.0\nsource = "test"\n')
    out.append(f'[gravity]\nvector = {_vec(gravity)}\nsource = "test"\n')
    out += links
    if payload is not None:
        out.append(payload)
    return "\n".join(out)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def random_central_inertia(rng: np.random.Generator, m: float) -> np.ndarray:
    """R diag(I1, I2, I3) R^T from principal second moments s_k = m sigma_k^2 > 0
    (sigma_k in 0.02..0.3 m): I1 = s2 + s3, I2 = s1 + s3, I3 = s1 + s2, so every
    I_k > 0 and I1 + I2 - I3 = 2 s3 > 0 (triangle inequality, strictly)."""
    s = m * rng.uniform(0.02, 0.3, 3) ** 2
    R = random_rotation(rng)
    return R @ np.diag(s.sum() - s) @ R.T


def random_model_toml(seed: int) -> str:
    rng = np.random.default_rng(seed)
    lengths = {f"L{k + 1}": float(x) for k, x in enumerate(rng.uniform(0.1, 1.0, 4))}
    links = []
    for i in range(3):
        m = rng.uniform(1.0, 50.0)
        links.append(body_toml("links", f"link {i + 1}", str(rng.choice(["joint", "link"])),
                               m, rng.uniform(-0.5, 0.5, 3), random_central_inertia(rng, m)))
    payload = None
    if rng.random() < 0.75:
        m = rng.uniform(1.0, 20.0)
        inertia = random_central_inertia(rng, m) if rng.random() < 0.5 else None
        payload = body_toml("payload", "payload", "end", m, rng.uniform(-0.1, 0.1, 3), inertia)
    if seed % 2 == 0:
        gravity = np.array([0.0, 0.0, -9.81])
    else:
        u = rng.standard_normal(3)
        gravity = 9.81 * u / np.linalg.norm(u)
    limits = [(-rng.uniform(60.0, 185.0), rng.uniform(60.0, 185.0)) for _ in range(3)]
    return model_toml(lengths, KR6_CHAIN, links, payload, gravity, limits,
                      name=f"random KR 6 shape {seed}")


def random_model(seed: int) -> Model:
    return parse_model(random_model_toml(seed), f"<random {seed}>")
