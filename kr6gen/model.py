"""Robot model files: load, validate, and hand the pipeline a frozen, typed model.

A model file (TOML) says what the robot is: the transform chain written as
eq. (2) of Archila & Dutra (2008) writes it, named lengths, joint limits,
gravity, and the inertial data of every link and the payload.  Every error
names the file, the field and the reason, and raises ModelError; the CLI turns
that into exit status 2 before anything is written.

Three stages, each refusing with file, field and reason:

1. reading (`read_model_file`): a regular file of at most MAX_FILE_BYTES, UTF-8
   (a FIFO, a device such as /dev/zero or a folder is refused without reading);
2. parsing and validation (`parse_model`): TOML syntax, keys, types, physical
   validity, and every string that reaches generated text through
   kr6gen.fields.text_problem;
3. servability (`check_servable`): what the kernels cannot serve even though it
   is a physical arm, decided from the kernels' own limits (the sin and cos
   table's range, the closed-form IK's choice of angles, float32's range).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .fields import LENGTH_WHY, MAX_LENGTH, ModelError, Reader, check_text, shown
from .inertia import LinkInertia, parse_inertia
from .payload import PayloadRange, parse_payload_range


# --------------------------------------------------------------------------
# The typed model


@dataclass(frozen=True)
class Factor:
    """One elementary factor of the chain: Rx/Ry/Rz (angle) or Tx/Ty/Tz (length).

    `joint` is the joint index (0-based) when the factor is a joint's motion,
    Rz(q_j) or Tx(-q_j) ..., with `sign` -1 for -q_j; otherwise `value` holds the
    constant (radians or metres) and `text` the argument as written (for
    comments in generated code).
    """

    kind: str
    joint: int | None
    value: float | None
    text: str
    length_name: str | None = None
    sign: int = 1


@dataclass(frozen=True)
class Drive:
    """A joint's drive train ([joints.drive]): gear_ratio G = d(motor angle)/dq (motor
    turns per joint turn; for a prismatic joint motor turns per metre), the rotor's
    inertia on the motor side, and the friction at the joint: tau_f = viscous qd +
    coulomb sign(qd) + friction_offset (sign(0) = 0).  reflected is the rotor
    inertia seen at the joint: G^2 rotor_inertia (revolute), (2 pi G)^2 rotor_inertia
    (prismatic, kg)."""

    gear_ratio: float = 1.0
    rotor_inertia: float = 0.0  # kg m^2, motor side
    viscous: float = 0.0  # N m s/rad or N s/m
    coulomb: float = 0.0  # N m or N
    friction_offset: float = 0.0  # N m or N
    source: str = ""
    revolute: bool = True

    @property
    def reflected(self) -> float:
        g = self.gear_ratio if self.revolute else 2 * math.pi * self.gear_ratio
        return g * g * self.rotor_inertia

    @property
    def has_friction(self) -> bool:
        return bool(self.viscous or self.coulomb or self.friction_offset)


@dataclass(frozen=True)
class Encoder:
    """A joint's encoder ([joints.encoder]): counts = offset + sign counts_per_rev
    (motor turns), motor turns = G q / (2 pi) for a revolute joint and G q for a
    prismatic one (G the drive's gear_ratio, 1 without a drive)."""

    counts_per_rev: int
    sign: int
    offset: int
    source: str = ""


@dataclass(frozen=True)
class Joint:
    name: str
    lower: float  # rad (revolute) or m (prismatic)
    upper: float
    max_speed: float  # rad/s or m/s
    max_accel: float  # rad/s^2 or m/s^2
    axis_name: str  # the controller's name for the axis (KUKA's A1, a URDF joint name, ...)
    axis_sign: float  # q = axis_sign * A + axis_offset
    axis_offset: float  # rad or m
    source: str
    kind: str = "revolute"  # or "prismatic"
    label: str = ""
    max_effort: float | None = None  # N m or N
    drive: Drive | None = None
    encoder: Encoder | None = None

    @property
    def counts_per_unit(self) -> float:
        """Encoder counts per rad (m) of q, signed; None without an encoder."""
        if self.encoder is None:
            return None
        g = self.drive.gear_ratio if self.drive is not None else 1.0
        turns = g / (2 * math.pi) if self.revolute else g
        return self.encoder.sign * self.encoder.counts_per_rev * turns

    @property
    def revolute(self) -> bool:
        return self.kind == "revolute"

    @property
    def unit(self) -> str:
        return "rad" if self.revolute else "m"


@dataclass(frozen=True)
class Frame:
    """A named frame: `factors` (constant) after joint `joint`'s factor (0-based;
    -1: the base frame)."""

    name: str
    joint: int
    factors: tuple[Factor, ...]
    source: str


@dataclass(frozen=True)
class NewtonSettings:
    tolerance: float  # m
    max_iterations: int
    max_step: float  # rad, per revolute joint per iteration
    sigma_damping: float  # m/rad: below this bound on sigma_min(J), damping starts
    lambda_max: float  # m/rad: damping at sigma_min = 0
    damping_residual: float  # m: below this residual the damping fades (Levenberg-Marquardt)
    max_step_m: float = 0.1  # m, per prismatic joint per iteration


@dataclass(frozen=True)
class Model:
    path: str
    name: str
    prefix: str
    lengths: dict[str, float]
    length_sources: dict[str, str]
    chain: tuple[Factor, ...]
    joints: tuple[Joint, ...]
    gravity: tuple[float, float, float]
    links: tuple[LinkInertia, ...]
    payload: LinkInertia | None
    newton: NewtonSettings
    source_text: str = field(repr=False, default="")
    frames: tuple[Frame, ...] = ()
    warnings: tuple[str, ...] = ()  # data kept with a warning ("field: reason")
    friction: bool = True  # [dynamics] friction: the drives' friction in the dynamics
    regressor: bool = False  # [dynamics] regressor: the base regressor kernel
    # [payload_range]: the range of the runtime payload kernels' payload argument
    payload_range: PayloadRange | None = None

    @property
    def reflected_inertia(self) -> list[float]:
        """Per joint the drive's rotor inertia seen at the joint (0 without a drive)."""
        return [j.drive.reflected if j.drive is not None else 0.0 for j in self.joints]

    @property
    def friction_drives(self) -> list:
        """Per joint the Drive whose friction the dynamics include, else None."""
        if not self.friction:
            return [None] * self.n
        return [j.drive if j.drive is not None and j.drive.has_friction else None
                for j in self.joints]

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def digest(self) -> str:
        """The first 16 hex digits of the model file's sha256, as every generated
        file states it (and `kr6gen check` compares)."""
        return hashlib.sha256(self.source_text.encode()).hexdigest()[:16]

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.upper for j in self.joints])


# --------------------------------------------------------------------------
# The chain grammar: Rz(q1), Tz(L1), Rx(pi/2), Rz(-pi/2), Tx(0.25), ...

_FACTOR = re.compile(r"^\s*([RT])([xyz])\(\s*([^()]*?)\s*\)\s*$")
_ANGLE = re.compile(r"^([+-]?)(?:(\d+(?:\.\d*)?)\s*\*\s*)?pi(?:\s*/\s*(\d+(?:\.\d*)?))?$")
_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _parse_angle(text: str) -> float | None:
    t = text.replace(" ", "")
    if _NUMBER.match(t):
        return float(t)
    m = _ANGLE.match(t)
    if not m:
        return None
    sign = -1.0 if m.group(1) == "-" else 1.0
    num = float(m.group(2)) if m.group(2) else 1.0
    den = float(m.group(3)) if m.group(3) else 1.0
    if den == 0.0:
        return None
    return sign * num * math.pi / den


def parse_factors(rd: Reader, factors, lengths: dict[str, float], fld: str,
                  joints: bool = True, max_factors: int = 96) -> tuple[Factor, ...]:
    """The factors of `fld` (a list of strings in the chain grammar); joint
    factors (Rx|Ry|Rz(qN), Tx|Ty|Tz(qN), or -qN) only where `joints`."""
    if not isinstance(factors, list) or (joints and not factors):
        rd.fail(fld, "expected a non-empty list of factors such as \"Rz(q1)\"" if joints else
                "expected a list of constant factors such as \"Tz(0.1)\"")
    if len(factors) > max_factors:
        rd.fail(fld, f"{len(factors)} factors: a chain of 7 joints has a few dozen (at most "
                     f"{max_factors})")
    out = []
    for i, text in enumerate(factors):
        f_fld = f"{fld}[{i}]"
        if not isinstance(text, str):
            rd.fail(f_fld, f"expected a string such as \"Tz(L1)\", got {shown(text)}")
        check_text(rd.path, f_fld, text)  # printed in the headers and the manifest
        m = _FACTOR.match(text)
        if not m:
            rd.fail(f_fld, f"{text!r} is not a factor the chain grammar knows "
                           "(Rx|Ry|Rz(angle or qN) or Tx|Ty|Tz(length or qN))")
        kind, arg = m.group(1) + m.group(2), m.group(3)
        jm = re.fullmatch(r"([+-]?)\s*q(\d+)", arg)
        if jm:
            if not joints:
                rd.fail(f_fld, f"{text!r}: only constant factors here (a joint moves in "
                               f"[chain] or [dh])")
            out.append(Factor(kind, int(jm.group(2)) - 1, None, text,
                              sign=-1 if jm.group(1) == "-" else 1))
            continue
        if kind[0] == "R":
            v = _parse_angle(arg)
            if v is None:
                rd.fail(f_fld, f"{text!r}: angle {arg!r} is not a number, a joint qN, "
                               "or a multiple of pi such as pi/2 or -pi/2")
            if not (math.isfinite(v) and abs(v) <= 4 * math.pi):
                rd.fail(f_fld, f"{text!r}: a fixed angle must be finite and within +-4 pi rad "
                               "(angles are in radians: write pi/2, not 90)")
            out.append(Factor(kind, None, v, text))
        else:
            sign = -1.0 if arg.startswith("-") else 1.0
            name = arg[1:].strip() if arg[:1] in "+-" else arg
            if name in lengths:
                out.append(Factor(kind, None, sign * lengths[name], text, name))
            elif _NUMBER.match(arg.replace(" ", "")):
                v = float(arg)
                if not (math.isfinite(v) and abs(v) <= MAX_LENGTH):
                    rd.fail(f_fld, f"{text!r}: a fixed length must be finite and within "
                                   f"+-{MAX_LENGTH:g} m ({LENGTH_WHY})")
                out.append(Factor(kind, None, v, text))
            else:
                rd.fail(f_fld, f"{text!r}: {name!r} is neither a number nor a length "
                               f"defined in [lengths] ({', '.join(sorted(lengths)) or 'none'})")
    return tuple(out)


def parse_chain(rd: Reader, factors, lengths: dict[str, float], joints: list,
                fld: str = "chain.factors") -> tuple[Factor, ...]:
    """The chain: factors with each joint q1..qn exactly once, in order, each of
    its [[joints]] type (a rotation for a revolute joint, a translation for a
    prismatic one)."""
    out = parse_factors(rd, factors, lengths, fld)
    seen = [f.joint for f in out if f.joint is not None]
    if seen != list(range(len(seen))):
        rd.fail(fld, f"the chain's joints must be q1..qn in order, each once; found "
                     f"{', '.join(f'q{j + 1}' for j in seen) or 'none'}")
    if len(seen) != len(joints):
        rd.fail(fld, f"the chain moves {len(seen)} joints but [[joints]] declares "
                     f"{len(joints)}")
    for i, f in enumerate(out):
        if f.joint is None:
            continue
        j = joints[f.joint]
        if (f.kind[0] == "R") != j.revolute:
            rd.fail(f"{fld}[{i}]", f"{f.text!r}: q{f.joint + 1} is {j.kind} ([[joints]] "
                                   f"type), so its factor is "
                                   f"{'Rx, Ry or Rz' if j.revolute else 'Tx, Ty or Tz'}")
    return out


# --------------------------------------------------------------------------


# Limits of what kr6gen serves, each with the reason the error states.

MAX_JOINTS = 7
JOINTS_WHY = ("tested up to 7, the Panda's; the derivations grow with n and a 7-joint arm "
              "generates in about two minutes")
MAX_FILE_BYTES = 1 << 20  # a model file is a few kB (the built-in KR 6's: 5 kB)
MAX_GRAVITY = 1e3  # m/s^2
MAX_MASS = 1e6  # kg
TRIG_RANGE = 8.0  # rad: kr6gen.codegen.trig.RANGE, the inline sin and cos table's
MIN_RANGE_DEG = 0.1
MIN_RANGE_M = 1e-4
DYNAMICS_MAX = 1e30  # N m, kg m^2, J: float32 holds 3.4e38; see check_servable

# C89/C99/C11 (and C23) standard headers, and common system, compiler and vendor
# headers a firmware build has on its include path: a prefix naming one would
# write <prefix>.h over it (generated/f64/math.h shadows <math.h>)
STANDARD_HEADERS = frozenset("""
    assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp
    signal stdalign stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio
    stdlib stdnoreturn string tgmath threads time uchar wchar wctype
    """.split())
SYSTEM_HEADERS = frozenset("""
    aio alloca arpa cpio dirent dlfcn endian err fcntl features fmtmsg fnmatch ftw
    getopt glob grp iconv langinfo libgen libintl link malloc memory monetary mqueue
    ndbm netdb nss paths poll pthread pty pwd regex sched search semaphore sgtty
    shadow spawn strings stropts syscall sysexits syslog tar termio termios unistd
    utime utmp utmpx wait wordexp
    conio crtdbg direct dos excpt intrin io process share tchar windows winbase
    windef winsock winsock2 winnt
    altivec arm armintr cmsis cpuid emmintrin immintrin mmintrin nmmintrin omp
    pmmintrin smmintrin tmmintrin x86intrin xmmintrin
    """.split())
# microcontroller vendors' device headers (CMSIS device packs): stm32f4xx.h,
# nrf52840.h, lpc17xx.h, samd21.h, msp430.h, cmsis*.h
VENDOR_HEADERS = re.compile(r"cmsis[a-z0-9]*|stm32[a-z0-9]*xx|nrf\d*|lpc\d+xx|sam[a-z]\d+[a-z]?"
                            r"|msp430[a-z0-9]*|efm32[a-z0-9]*|gd32[a-z0-9]*xx")


def prefix_problem(prefix: str) -> str | None:
    """Why `prefix` may not be the generated files' and symbols' prefix, or None.

    kr6gen writes <prefix>.h (each variant) and <prefix>_golden.h, and declares
    <prefix>_<kernel>, <prefix>x_<kernel>, <PREFIX>_<NAME> and <PREFIX>X_<NAME>,
    with <PREFIX>X_<arg>_MIN/_MAX among them: the prefix may neither name a
    header a firmware build includes nor make these identifiers ones the C
    standard reserves for its library's future (C11 7.31)."""
    if prefix in STANDARD_HEADERS:
        return (f"{prefix}.h would be written into each variant's folder and shadow the "
                f"standard header <{prefix}.h> once that folder is on the include path")
    if prefix in SYSTEM_HEADERS or VENDOR_HEADERS.fullmatch(prefix):
        return (f"{prefix}.h would be written into each variant's folder and shadow the "
                f"system, compiler or vendor header <{prefix}.h> once that folder is on "
                f"the include path")
    # a function and a macro of each variant (every kernel name is lower case, every
    # macro name after the prefix begins with an upper-case letter)
    fns = (prefix + "_fk_pose", prefix + "x_fk_pose")
    macros = (prefix.upper() + "_OK", prefix.upper() + "X_OK")
    for name in fns:
        for start, header in (("is", "ctype.h"), ("to", "ctype.h"), ("str", "stdlib.h"),
                              ("mem", "string.h"), ("wcs", "wchar.h")):
            rest = name[len(start):]
            if name.startswith(start) and rest[:1].islower():
                return (f"the functions {name}... begin with {start!r} and a lower-case "
                        f"letter, names C reserves for <{header}> (C11 7.31)")
        for start in ("cnd_", "mtx_", "thrd_", "tss_", "atomic_"):
            if name.startswith(start) and name[len(start):len(start) + 1].islower():
                return (f"the functions {name}... begin with {start!r} and a lower-case "
                        f"letter, names C reserves for its library (C11 7.31)")
    for m in macros:
        if m[0] == "E" and (m[1].isdigit() or m[1].isupper()):
            return (f"the macros {m}... begin with E and a digit or upper-case letter, "
                    f"names C reserves for <errno.h> (C11 7.31.3)")
        for start, header in (("FE_", "fenv.h"), ("LC_", "locale.h"), ("SIG_", "signal.h"),
                              ("ATOMIC_", "stdatomic.h"), ("TIME_", "time.h")):
            if m.startswith(start) and m[len(start)].isupper():
                return (f"the macros {m}... begin with {start!r} and an upper-case letter, "
                        f"names C reserves for <{header}> (C11 7.31)")
        if m.startswith("SIG") and m[3].isupper():
            return (f"the macros {m}... begin with SIG and an upper-case letter, names C "
                    f"reserves for <signal.h> (C11 7.31.11)")
        if m.startswith(("PRI", "SCN")) and m[3] == "X":
            return (f"the macros {m}... begin with {m[:3]}X, names C reserves for "
                    f"<inttypes.h> (C11 7.31.8)")
        if m.startswith(("INT", "UINT")):
            return (f"the fixed-point header defines {prefix.upper()}X_Q0_MIN, _MAX and the "
                    f"like: names "
                    f"beginning with INT or UINT and ending in _MIN or _MAX are reserved "
                    f"for <stdint.h> (C11 7.31.10)")
    return None


def read_model_file(path: Path) -> str:
    """The text of a model file, or ModelError: only a regular file of at most
    MAX_FILE_BYTES is read (a FIFO would block, /dev/zero never ends), and it
    must be UTF-8."""
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise ModelError(path, "(file)", f"is {_kind(st.st_mode)}, not a regular file: a "
                                             f"model file is a TOML text file")
        # O_NONBLOCK: should the path become a FIFO between stat and open, open returns
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise ModelError(path, "(file)", f"is {_kind(st.st_mode)}, not a regular file")
            data = b""
            while len(data) <= MAX_FILE_BYTES:
                chunk = os.read(fd, MAX_FILE_BYTES + 1 - len(data))
                if not chunk:
                    break
                data += chunk
        finally:
            os.close(fd)
    except OSError as e:
        raise ModelError(path, "(file)", f"cannot read: {e.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ModelError(path, "(file)", f"larger than {MAX_FILE_BYTES} bytes: a model file "
                                         f"is a few kB of TOML (the built-in one 5 kB)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ModelError(path, "(file)", f"not UTF-8 text (byte {e.start}: "
                                         f"{e.object[e.start:e.start + 1]!r}); TOML "
                                         f"files are UTF-8") from None


def _kind(mode: int) -> str:
    for test, what in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


_TOP = {"robot", "lengths", "chain", "dh", "tool", "frames", "joints", "gravity", "links",
        "dynamics",
        "payload", "payload_range", "ik_newton"}


# The built-in models, by the name `--model` takes where no file of that name exists:
# the paper's 3-axis KR 6 (the default) and the KR 6 with its wrist (six axes).
BUILTIN = {"kr6": "kr6.toml", "kr6_6axis": "kr6_6axis.toml"}


def load_model(path: str | Path | None = None) -> Model:
    """Load and validate a model file; None loads the built-in KR 6, and a built-in
    model's name (BUILTIN) that names no file loads that model."""
    if path is None or (isinstance(path, str) and path in BUILTIN and not Path(path).exists()):
        ref = resources.files("kr6gen") / "robots" / BUILTIN[path or "kr6"]
        text = ref.read_text(encoding="utf-8")
        path = Path(str(ref))
    else:
        path = Path(path)
        if path.suffix.lower() == ".urdf":
            return load_urdf(path)
        text = read_model_file(path)
    return parse_model(text, path)


def load_urdf(path: Path, base: str | None = None, tip: str | None = None) -> Model:
    """A URDF as a model: kr6gen.importers.urdf writes the model file `kr6gen import`
    would write, which is then parsed as any model file (its warnings kept)."""
    from .importers.urdf import URDFImportError, import_urdf

    read_model_file(path)  # the same refusals: a regular file, 1 MiB, UTF-8
    try:
        imp = import_urdf(path, base=base, tip=tip)
    except URDFImportError as e:
        raise ModelError(path, e.element, e.reason) from None
    m = parse_model(imp.text, path)
    # the importer's findings are those of the text it wrote: keep them once
    ours = tuple(str(w) for w in imp.warnings)
    return dataclasses.replace(m, warnings=ours + tuple(
        w for w in m.warnings if w.split(": ", 1)[-1] not in {x.split(": ", 1)[-1] for x in ours}))


def builtin_model_path() -> Path:
    return Path(str(resources.files("kr6gen") / "robots" / "kr6.toml"))


def _source(rd: Reader, table: dict, fld: str) -> None:
    """An optional `source` the pipeline does not use still passes the text check."""
    if "source" in table:
        rd.string(table, "source", fld)


def parse_model(text: str, path: str | Path = "<string>") -> Model:
    rd = Reader(path)
    # the file's name is printed in every generated header
    check_text(path, "(file name)", Path(str(path)).name)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelError(path, "(syntax)", f"TOML syntax error: {e}") from None
    except RecursionError:
        raise ModelError(path, "(syntax)", "arrays or tables nested too deeply (a model "
                                           "file nests at most 3 levels)") from None
    except ValueError as e:  # e.g. an integer beyond Python's 4300-digit conversion limit
        raise ModelError(path, "(syntax)", f"TOML value not readable: {e}") from None

    rd.table(data, "", _TOP, {"robot", "joints", "gravity", "links"})

    robot = rd.table(data["robot"], "robot", {"name", "prefix", "source"}, {"name", "prefix"})
    name = rd.string(robot, "name", "robot")
    _source(rd, robot, "robot")
    prefix = rd.string(robot, "prefix", "robot")
    if not re.fullmatch(r"[a-z][a-z0-9]{0,15}", prefix):
        rd.fail("robot.prefix", f"{shown(prefix)} must be a C identifier prefix: a "
                                "lower-case letter then up to 15 lower-case letters or digits")
    why = prefix_problem(prefix)
    if why:
        rd.fail("robot.prefix", f"{prefix!r}: {why}; choose another prefix")

    # lengths: name = { value = ..., source = "..." }
    lens_in = data.get("lengths", {})
    lens_raw = rd.table(lens_in, "lengths", set(lens_in) if isinstance(lens_in, dict) else set(),
                        set())
    lengths, length_sources = {}, {}
    for key in sorted(lens_raw):
        fld = f"lengths.{key}" if re.fullmatch(r"[A-Za-z0-9_-]+", key) else \
            f"lengths.{shown(key, 40)}"
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,31}", key) or \
                re.fullmatch(r"q\d+", key) or key == "pi":
            rd.fail(fld, "a length name must be an identifier of at most 32 characters "
                         "other than pi or qN")
        entry = rd.table(lens_raw[key], fld, {"value", "source"}, {"value", "source"})
        lengths[key] = rd.number(entry, "value", fld)
        if lengths[key] < 0:
            # a length may be 0 (no shoulder offset); a translation the other way is a
            # negative literal or a rotation in the chain, not a negative length
            rd.fail(f"{fld}.value", f"must be >= 0, got {lengths[key]} m")
        if lengths[key] > MAX_LENGTH:
            rd.fail(f"{fld}.value", f"{lengths[key]:g} m is beyond what kr6gen serves, any "
                                    f"robot arm's (at most {MAX_LENGTH:g} m: {LENGTH_WHY})")
        length_sources[key] = rd.string(entry, "source", fld)

    # joints
    jl = data["joints"]
    if not isinstance(jl, list) or not jl:
        rd.fail("joints", "expected an array of tables [[joints]]")
    if len(jl) > MAX_JOINTS:
        rd.fail("joints", f"{len(jl)} joints: kr6gen generates kernels for serial arms of 1 "
                          f"to {MAX_JOINTS} joints ({JOINTS_WHY})")
    joints = [parse_joint(rd, j, i) for i, j in enumerate(jl)]
    names = [j.name for j in joints]
    if names != [f"q{k + 1}" for k in range(len(names))]:
        rd.fail("joints", f"joints must be named q1..qn in order; found {shown(names)}")

    # the chain: [chain] factors or a DH table, then [tool]
    if ("chain" in data) == ("dh" in data):
        rd.fail("chain", "give the chain either as [chain] factors or as a [dh] table "
                         "(exactly one of the two)")
    dh_row_end = None
    if "chain" in data:
        chain_t = rd.table(data["chain"], "chain", {"factors", "source"}, {"factors"})
        _source(rd, chain_t, "chain")
        chain = parse_chain(rd, chain_t["factors"], lengths, joints)
    else:
        from .importers.dh import compile_dh

        dh_t = rd.table(data["dh"], "dh", {"convention", "rows", "source"},
                        {"convention", "rows"})
        _source(rd, dh_t, "dh")
        table = compile_dh(dh_t, [j.kind for j in joints], lengths, rd.path)
        chain = parse_chain(rd, table.strings, lengths, joints, fld="dh.rows")
        dh_row_end = table.row_end
    if "tool" in data:
        tool_t = rd.table(data["tool"], "tool", {"factors", "source"}, {"factors"})
        _source(rd, tool_t, "tool")
        chain = chain + parse_factors(rd, tool_t["factors"], lengths, "tool.factors",
                                      joints=False)
    frames = parse_frames(rd, data.get("frames", []), lengths, len(joints)) \
        if "frames" in data else ()

    grav = rd.table(data["gravity"], "gravity", {"vector", "source"}, {"vector"})
    _source(rd, grav, "gravity")
    gravity = rd.vector(grav, "vector", "gravity", 3)
    if math.hypot(*gravity) > MAX_GRAVITY:
        # the bounds and the float32 variant would overflow long before this matters
        rd.fail("gravity.vector", f"|g| = {math.hypot(*gravity):.3g} m/s^2 is beyond any "
                                  f"robot's surroundings (at most 1e3 m/s^2, 100 g)")

    # links and payload
    ll = data["links"]
    if not isinstance(ll, list) or len(ll) != len(joints):
        rd.fail("links", f"expected {len(joints)} [[links]] tables, one per joint")
    links = []
    for i, link in enumerate(ll):
        li = parse_inertia(rd, link, f"links[{i}]",
                           frames=("joint", "link") + (("dh",) if dh_row_end else ()))
        if li.frame == "dh":  # DH frame i: the factors after joint i's up to the row's end
            li = _dh_to_joint(li, chain, i, dh_row_end[i])
        links.append(li)
    payload = None
    if "payload" in data:
        payload = parse_inertia(rd, data["payload"], "payload", frames=("end",))
    payload_range = parse_payload_range(rd, data["payload_range"]) \
        if "payload_range" in data else None

    nt = data.get("ik_newton", {})
    rd.table(nt, "ik_newton", {"tolerance_m", "max_iterations", "max_step_deg", "max_step_m",
                               "sigma_damping", "lambda_max", "damping_residual_m", "source"},
             set())
    _source(rd, nt, "ik_newton")

    def ranged(key, lo, hi, default):
        v = rd.number(nt, key, "ik_newton", positive=True, default=default)
        if not lo <= v <= hi:
            rd.fail(f"ik_newton.{key}", f"{v} is outside [{lo:g}, {hi:g}]")
        return v

    newton = NewtonSettings(
        tolerance=ranged("tolerance_m", 1e-15, 1e-2, 1e-9),
        max_iterations=rd.integer(nt, "max_iterations", "ik_newton", 1, 30),
        max_step=math.radians(ranged("max_step_deg", 1e-3, 180.0, 20.0)),
        sigma_damping=ranged("sigma_damping", 1e-9, 10.0, 0.02),
        lambda_max=ranged("lambda_max", 1e-9, 10.0, 0.02),
        damping_residual=ranged("damping_residual_m", 1e-12, 1.0, 1e-3),
        max_step_m=ranged("max_step_m", 1e-6, 10.0, 0.1),
    )
    if newton.max_iterations > 10000:
        rd.fail("ik_newton.max_iterations", f"{newton.max_iterations} is above 10000 "
                                            "(it must fit a 16-bit int on old DSPs)")

    dyn_t = rd.table(data.get("dynamics", {}), "dynamics", {"friction", "regressor", "source"},
                     set())
    friction = dyn_t.get("friction", True)
    if not isinstance(friction, bool):
        rd.fail("dynamics.friction", f"expected true or false, got {shown(friction)}")
    with_regressor = dyn_t.get("regressor", False)
    if not isinstance(with_regressor, bool):
        rd.fail("dynamics.regressor", f"expected true or false, got {shown(with_regressor)}")
    _source(rd, dyn_t, "dynamics")

    from .importers.plausibility import model_findings

    # a violated triangle inequality the parser kept (triangle_inequality = "warn")
    # is its own warning already
    warnings = list(rd.warnings) + [str(f) for f in model_findings(data)
                                    if "violate the triangle" not in f.message]
    model = Model(path=str(path), name=name, prefix=prefix, lengths=lengths,
                  length_sources=length_sources, chain=chain, joints=tuple(joints),
                  gravity=gravity, links=tuple(links), payload=payload, newton=newton,
                  source_text=text, frames=frames, warnings=tuple(warnings),
                  friction=friction, regressor=with_regressor, payload_range=payload_range)
    check_servable(rd, model)
    return model


def parse_joint(rd: Reader, j, i: int) -> Joint:
    """One [[joints]] table: revolute (limits in deg) or prismatic (in m)."""
    fld = f"joints[{i}]"
    if isinstance(j, dict):
        for old, new in (("kuka_axis", "axis_name"), ("kuka_sign", "axis_sign"),
                         ("kuka_offset_deg", "axis_offset_deg")):
            if old in j:
                rd.fail(f"{fld}.{old}", f"renamed to {new} (the controller's axis mapping "
                                        f"q = axis_sign * A + axis_offset)")
    kind = rd.string(j if isinstance(j, dict) else {}, "type", fld, default="revolute",
                     choices=("revolute", "prismatic")) if isinstance(j, dict) else "revolute"
    rev = kind == "revolute"
    u = "deg" if rev else "m"
    keys = {"lower": f"lower_{u}", "upper": f"upper_{u}", "speed": "max_speed_deg_s" if rev
            else "max_speed_m_s", "accel": "max_accel_deg_s2" if rev else "max_accel_m_s2",
            "offset": f"axis_offset_{u}"}
    rd.table(j, fld, {"name", "label", "type", "max_effort", "axis_name", "axis_sign",
                      "source", "drive", "encoder", *keys.values()},
             {"name", keys["lower"], keys["upper"], keys["speed"], keys["accel"], "source"})
    jname = rd.string(j, "name", fld)
    lo = rd.number(j, keys["lower"], fld)
    hi = rd.number(j, keys["upper"], fld)
    if rev:
        for key, v in ((keys["lower"], lo), (keys["upper"], hi)):
            if not abs(math.radians(v)) < TRIG_RANGE:  # servability, checked per field
                rd.fail(f"{fld}.{key}", f"{v:.6g} deg is beyond +-{math.degrees(TRIG_RANGE):.6g} "
                                        f"deg ({TRIG_RANGE:g} rad): the kernels' sin and cos "
                                        f"table, and its proof, cover |angle| < "
                                        f"{TRIG_RANGE:g} rad; write the chain so that the "
                                        f"joint's range lies around its zero")
    else:
        for key, v in ((keys["lower"], lo), (keys["upper"], hi)):
            if not abs(v) <= MAX_LENGTH:
                rd.fail(f"{fld}.{key}", f"{v:.6g} m is beyond what kr6gen serves (at most "
                                        f"{MAX_LENGTH:g} m: {LENGTH_WHY})")
    if lo >= hi:
        rd.fail(f"{fld}.{keys['lower']}", f"lower limit {lo} {u} must be below upper limit "
                                          f"{hi} {u}")
    if rev and hi - lo > 720:
        rd.fail(f"{fld}.{keys['upper']}", f"the range {hi - lo:.6g} deg is wider than 720 deg, "
                                          f"two turns: the IK keeps an angle within a turn "
                                          f"of q_prev, and no joint needs more")
    sign = rd.number(j, "axis_sign", fld, default=1.0)
    if sign not in (1.0, -1.0):
        rd.fail(f"{fld}.axis_sign", f"must be +1 or -1, got {sign}")
    offset = rd.number(j, keys["offset"], fld, default=0.0) or 0.0
    if rev and abs(offset) > 360.0:
        rd.fail(f"{fld}.{keys['offset']}", f"{offset:g} deg: an axis offset is within "
                                           f"+-360 deg")
    if not rev and abs(offset) > MAX_LENGTH:
        rd.fail(f"{fld}.{keys['offset']}", f"{offset:g} m: beyond {MAX_LENGTH:g} m")
    conv = math.radians if rev else float
    effort = None
    if "max_effort" in j:
        effort = rd.number(j, "max_effort", fld, positive=True)
    drive = parse_drive(rd, j["drive"], f"{fld}.drive", rev) if "drive" in j else None
    encoder = parse_encoder(rd, j["encoder"], f"{fld}.encoder") if "encoder" in j else None
    return Joint(
        drive=drive, encoder=encoder,
        name=jname, lower=conv(lo), upper=conv(hi),
        max_speed=conv(rd.number(j, keys["speed"], fld, positive=True)),
        max_accel=conv(rd.number(j, keys["accel"], fld, positive=True)),
        axis_name=rd.string(j, "axis_name", fld, default=f"A{i + 1}"),
        axis_sign=sign, axis_offset=conv(offset), source=rd.string(j, "source", fld),
        kind=kind, label=rd.string(j, "label", fld, default=""), max_effort=effort)


MAX_DRIVE = 1e6  # kg m^2 (reflected), N m, N m s/rad: far above any drive train


def parse_drive(rd: Reader, d, fld: str, rev: bool) -> Drive:
    """[joints.drive]: gear ratio, rotor inertia, friction (docs/MODEL_FILE.md)."""
    rd.table(d, fld, {"gear_ratio", "rotor_inertia", "viscous", "coulomb", "friction_offset",
                      "source"}, {"source"})
    gear = rd.number(d, "gear_ratio", fld, positive=True, default=1.0)
    vals = {}
    for key in ("rotor_inertia", "viscous", "coulomb"):
        v = rd.number(d, key, fld, default=0.0)
        if v < 0:
            rd.fail(f"{fld}.{key}", f"must be >= 0, got {v}")
        vals[key] = v
    off = rd.number(d, "friction_offset", fld, default=0.0)
    dr = Drive(gear, vals["rotor_inertia"], vals["viscous"], vals["coulomb"], off,
               rd.string(d, "source", fld), rev)
    unit = "kg m^2" if rev else "kg"
    if not dr.reflected <= MAX_DRIVE:
        rd.fail(f"{fld}.rotor_inertia", f"the rotor inertia seen at the joint, "
                                        f"{dr.reflected:.3g} {unit}, is beyond {MAX_DRIVE:g} "
                                        f"{unit}: no drive train is that large")
    for key in ("viscous", "coulomb", "friction_offset"):
        if not abs(getattr(dr, key)) <= MAX_DRIVE:
            rd.fail(f"{fld}.{key}", f"{getattr(dr, key):.3g} is beyond {MAX_DRIVE:g}: no "
                                    f"drive train's friction is that large")
    return dr


def parse_encoder(rd: Reader, e, fld: str) -> Encoder:
    """[joints.encoder]: counts per motor turn, sign, offset (docs/MODEL_FILE.md)."""
    rd.table(e, fld, {"counts_per_rev", "sign", "offset", "source"},
             {"counts_per_rev", "source"})
    cpr = rd.integer(e, "counts_per_rev", fld, 1, 0)
    if cpr > 2 ** 31 - 1:
        rd.fail(f"{fld}.counts_per_rev", f"{cpr} is above 2^31 - 1")
    sign = rd.integer(e, "sign", fld, -1, 1)
    if sign not in (1, -1):
        rd.fail(f"{fld}.sign", f"must be +1 or -1, got {sign}")
    off = rd.integer(e, "offset", fld, -(2 ** 31), 0)
    if off > 2 ** 31 - 1:
        rd.fail(f"{fld}.offset", f"{off} is beyond a 32-bit count")
    return Encoder(cpr, sign, off, rd.string(e, "source", fld))


def parse_frames(rd: Reader, fl, lengths: dict[str, float], n: int) -> tuple[Frame, ...]:
    """[[frames]]: named frames, each constant factors after a joint's factor."""
    if not isinstance(fl, list):
        rd.fail("frames", "expected an array of tables [[frames]]")
    out, seen = [], set()
    for i, f in enumerate(fl):
        fld = f"frames[{i}]"
        rd.table(f, fld, {"name", "joint", "factors", "source"}, {"name", "joint", "factors"})
        name = rd.string(f, "name", fld)
        if not re.fullmatch(r"[a-z][a-z0-9_]{0,23}", name) or name in seen:
            rd.fail(f"{fld}.name", f"{shown(name)}: a frame's name is part of its kernel's C "
                                   f"name (fk_<name>): a lower-case identifier of at most 24 "
                                   f"characters, each name once")
        if name in ("pose", "position"):  # fk_pose and fk_position are the end frame's
            rd.fail(f"{fld}.name", f"{shown(name)}: fk_{name} is the end frame's kernel: "
                                   f"name the frame otherwise")
        seen.add(name)
        jn = rd.string(f, "joint", fld)
        m = re.fullmatch(r"q(\d+)", jn)
        if jn != "base" and not (m and 1 <= int(m.group(1)) <= n):
            rd.fail(f"{fld}.joint", f"{shown(jn)}: a joint q1..q{n}, or \"base\"")
        _source(rd, f, fld)
        out.append(Frame(name, -1 if jn == "base" else int(m.group(1)) - 1,
                         parse_factors(rd, f["factors"], lengths, f"{fld}.factors",
                                       joints=False), f.get("source", "")))
    return tuple(out)


def _dh_to_joint(li: LinkInertia, chain, i: int, row_end: int) -> LinkInertia:
    """A link's pseudo-inertia given in DH frame i, moved into joint i's frame
    (the frame right after its factor): J_joint = T J_dh T^T with T the
    constant factors from the joint's factor to the end of row i, exactly."""
    from fractions import Fraction

    jf = next(k for k, f in enumerate(chain) if f.joint == i)
    T = [[Fraction(int(a == b)) for b in range(4)] for a in range(4)]
    for f in chain[jf + 1: row_end + 1]:
        T = _fmm(T, _factor_fraction(f))
    J = [[Fraction(float(x)) for x in row] for row in li.pseudo]
    J = _fmm(_fmm(T, J), [list(r) for r in zip(*T)])
    return LinkInertia(name=li.name, frame="joint",
                       pseudo=tuple(tuple(float(x) for x in row) for row in J),
                       source=li.source)


def _fmm(A, B):
    return [[sum((A[i][k] * B[k][j] for k in range(4)), 0) for j in range(4)]
            for i in range(4)]


def _factor_fraction(f: Factor):
    """A constant factor as an exact 4x4 matrix of Fractions, the derivation's own
    (kr6gen.derive.serial.constant_factor: quarter turns exact, other angles the
    doubles' cos and sin)."""
    from fractions import Fraction

    from .derive.serial import constant_factor

    return [[Fraction(x) for x in row] for row in constant_factor(f).tolist()]


# --------------------------------------------------------------------------
# Servability: a valid arm the kernels could not serve is refused here, before
# any derivation, with the limit and the reason.


def check_servable(rd: Reader, m: Model) -> None:
    """Refuse (ModelError) a model whose declared domain the kernels cannot serve:

    * joint limits within +-TRIG_RANGE rad (exclusive, revolute joints; checked
      as each limit is read): every joint angle takes the inline sin and cos
      table, whose error is proven for |angle| < 8 rad;
    * a range of at least MIN_RANGE_DEG (revolute) or MIN_RANGE_M (prismatic):
      narrower, the joint is locked (a fixed factor in [chain]), and the
      float32 kernels resolve angles to about 1e-6 rad and positions to about
      1e-7 of the arm's size, which the IK's limit tests need to be far below
      the range;
    * the dynamics over the domain below DYNAMICS_MAX (module function
      dynamics_magnitude): float32 holds 3.4e38, and the interval error
      analysis of the sums and products behind each output needs the headroom.

    What a particular kernel needs of the chain (the closed-form IK's shape)
    is that kernel's to decide: a chain it does not fit still gets every
    other kernel, and the generation says which one it left out and why.
    """
    for i, j in enumerate(m.joints):
        fld = f"joints[{i}]"
        if j.revolute:
            width = math.degrees(j.upper - j.lower)
            if not width >= MIN_RANGE_DEG:
                rd.fail(f"{fld}.upper_deg", f"the range {width:.3g} deg is below "
                                            f"{MIN_RANGE_DEG:g} deg: the joint is locked (write "
                                            f"its angle as a fixed rotation in [chain]); float32 "
                                            f"resolves angles to about 1e-6 rad and the IK's "
                                            f"limit tests need a range far above that")
        elif not j.upper - j.lower >= MIN_RANGE_M:
            rd.fail(f"{fld}.upper_m", f"the range {j.upper - j.lower:.3g} m is below "
                                      f"{MIN_RANGE_M:g} m: the joint is locked (write its "
                                      f"offset as a fixed translation in [chain])")
    mag = dynamics_magnitude(m)
    if not mag["tau"] <= DYNAMICS_MAX:
        speed = mag["speed"] >= mag["accel"]
        key = "max_speed_deg_s" if speed else "max_accel_deg_s2"
        k = max(range(m.n), key=lambda i: m.joints[i].max_speed if speed
                else m.joints[i].max_accel)
        room = max(DYNAMICS_MAX - mag["gravity"], 0.0)
        if speed:
            cap = math.sqrt(max(room - mag["accel"], 0.0) / (9 * mag["K"]))
            hint = f"the speed limits may add up to at most {math.degrees(cap):.3g} deg/s"
        else:
            cap = max(room - mag["speed"], 0.0) / (3 * mag["K"])
            hint = f"the acceleration limits may add up to at most {math.degrees(cap):.3g} deg/s^2"
        reach = f"{mag['tau']:.3g}" if math.isfinite(mag["tau"]) else "beyond 1e308"
        rd.fail(f"joints[{k}].{key}", (
            f"with this arm's masses and lengths the torques over the declared domain may "
            f"reach {reach} N m (the a priori bound 3K|qdd|_1 + 9K|qd|_1^2 + G from the "
            f"kinetic and potential energy, K = {mag['K']:.3g} kg m^2, "
            f"kr6gen.model.dynamics_magnitude): kr6gen serves dynamics up to "
            f"{DYNAMICS_MAX:.0e} (float32 holds 3.4e38, and the error analysis of its sums "
            f"and products needs the headroom); {hint}"))


def dynamics_magnitude(m: Model) -> dict[str, float]:
    """A priori bounds of the dynamics over the declared domain, from the model's
    numbers alone (no derivation):

    P = sum of |every translation of the chain| (a prismatic joint's at its
    limits) bounds the distance of every joint and frame origin from the base, so a point r (body coordinates) of a
    body moves at |v| <= |qd|_1 (2P + |r|), and the kinetic energy
    1/2 qd^T D qd <= 1/2 |qd|_1^2 K with K = sum_b (8 P^2 m_b + 2 tr Sigma_b)
    (Sigma_b = integral r r^T dm, the pseudo-inertia's block): |D_ij| <= 3K.
    D's entries are trigonometric polynomials of degree <= 2 in each angle, so
    (Bernstein) |dD_ij/dq_m| <= 6K, the Christoffel symbols |G_ikm| <= 9K and
    |h_i| <= 9K |qd|_1^2; the potential energy is of degree 1, |c_i| <= G =
    |g| sum_b m_b (P + |c_b|).  Hence |tau_i| <= 3K|qdd|_1 + 9K|qd|_1^2 + G."""
    P = sum(abs(f.value) for f in m.chain if f.kind[0] == "T" and f.joint is None)
    P += sum(max(abs(j.lower), abs(j.upper)) for j in m.joints if not j.revolute)
    K = G = 0.0
    g = math.hypot(*m.gravity)
    for b in list(m.links) + ([m.payload] if m.payload else []):
        J = b.pseudo
        mass = J[3][3]
        K += 8.0 * P * P * mass + 2.0 * (J[0][0] + J[1][1] + J[2][2])
        G += g * (P * mass + math.sqrt(J[0][3] ** 2 + J[1][3] ** 2 + J[2][3] ** 2))
    qd1 = sum(j.max_speed for j in m.joints)
    qdd1 = sum(j.max_accel for j in m.joints)
    accel, speed = 3.0 * K * qdd1, 9.0 * K * qd1 * qd1
    return {"K": K, "accel": accel, "speed": speed, "gravity": G, "tau": accel + speed + G}


def domain_box(model) -> dict[str, tuple[float, float]]:
    """The declared domain: joint limits, speed and acceleration limits, and with a
    [payload_range] the box of the runtime payload's ten parameters
    (kr6gen.payload.PayloadRange.parameter_box)."""
    box = {}
    for i, j in enumerate(model.joints):
        box[f"q[{i}]"] = (j.lower, j.upper)
        box[f"qd[{i}]"] = (-j.max_speed, j.max_speed)
        box[f"qdd[{i}]"] = (-j.max_accel, j.max_accel)
    if getattr(model, "payload_range", None) is not None:
        for i, iv in enumerate(model.payload_range.parameter_box()):
            box[f"payload[{i}]"] = iv
    return box
