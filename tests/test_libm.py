"""The libm accuracy the error bounds assume (FloatVariant.libm_ulps), checked on
this platform's libm over the joint domain: sin and cos of float32 and double
arguments against a wider type, 2 million fixed-seed points each."""

from __future__ import annotations

import subprocess


from kr6gen.codegen.variants import VARIANTS

from conftest import need_tool

PROGRAM = r"""
#include <math.h>
#include <stdio.h>
#include <stdint.h>
static uint64_t s = 88172645463325252ULL;
static double uniform(void) { s ^= s << 13; s ^= s >> 7; s ^= s << 17; return (double)(s >> 11) * 0x1p-53; }
static double ulps_f(float got, double exact) {
    int e; frexp(exact, &e); return fabs((double)got - exact) / ldexp(1.0, e - 24);
}
static double ulps_d(double got, long double exact) {
    int e; frexpl(exact, &e); return (double)(fabsl((long double)got - exact) / ldexpl(1.0L, e - 53));
}
int main(void) {
    double wf = 0, wd = 0; long i;
    for (i = 0; i < 2000000; ++i) {
        double x = LO + (HI - LO) * uniform();
        float xf = (float)x;
        double a = ulps_f(sinf(xf), sin((double)xf)), b = ulps_f(cosf(xf), cos((double)xf));
        double c = ulps_d(sin(x), sinl((long double)x)), d = ulps_d(cos(x), cosl((long double)x));
        if (a > wf) wf = a; if (b > wf) wf = b; if (c > wd) wd = c; if (d > wd) wd = d;
    }
    printf("%.6f %.6f\n", wf, wd);
    return 0;
}
"""


def test_sin_cos_within_the_assumed_ulps(tmp_path, model):
    need_tool("gcc", "gcc")
    lo = min(j.lower for j in model.joints)
    hi = max(j.upper for j in model.joints)
    src = tmp_path / "ulps.c"
    src.write_text(PROGRAM)
    exe = tmp_path / "ulps"
    subprocess.run(["gcc", "-O2", f"-DLO=({lo!r})", f"-DHI=({hi!r})", str(src), "-o", str(exe),
                    "-lm"], check=True)
    worst_f32, worst_f64 = map(float, subprocess.run([str(exe)], capture_output=True, text=True,
                                                     check=True).stdout.split())
    # the reference itself is rounded (to double / long double): up to 2^-29 / 2^-11 ulp
    assert worst_f32 <= VARIANTS["f32"].libm_ulps + 2.0**-29
    assert worst_f64 <= VARIANTS["f64"].libm_ulps + 2.0**-11
    print(f"max error over the joint domain: sinf/cosf {worst_f32:.3f} ulp, "
          f"sin/cos {worst_f64:.3f} ulp")
