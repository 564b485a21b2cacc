/* kr6gen benchmark: a reference for what a kernel-local sine and cosine cost.
 *
 * NOT part of the generated code and not the floor the targets use (that is
 * libm's sin and cos). This is the classic fdlibm construction: round
 * x * 2/pi to the nearest integer k (add-and-subtract 1.5 * 2^52: ties
 * rounding, no libm call, no SSE4.1), Cody-Waite reduction r = x - k pi/2 with
 * a 33 + 53 bit split of pi/2 (exact for |k| < 2^20, far beyond any joint
 * range), fdlibm's minimax polynomials __kernel_sin / __kernel_cos on
 * |r| <= pi/4, and the quadrant picked with table lookups instead of branches
 * (random angles would mispredict them). About 1 ulp; the benchmark checks it
 * against libm on every input.
 */
#ifndef KR6GEN_POLY_SINCOS_H
#define KR6GEN_POLY_SINCOS_H

static void bench_poly_sincos(double x, double *s, double *c)
{
    static const double sign[4] = {1.0, 1.0, -1.0, -1.0};
    const double shift = 6755399441055744.0; /* 1.5 * 2^52 */
    const double kd = (x * 6.36619772367581382433e-01 + shift) - shift;
    const int k = (int)kd;
    const double r = (x - kd * 1.57079632673412561417e+00) - kd * 6.07710050650619224932e-11;
    const double z = r * r;
    const double sr = r + r * z * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03
        + z * (-1.98412698298579493134e-04 + z * (2.75573137070700676789e-06
        + z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))));
    const double cr = 1.0 - 0.5 * z + z * z * (4.16666666666666019037e-02
        + z * (-1.38888888888741095749e-03 + z * (2.48015872894767294178e-05
        + z * (-2.75573143513906633035e-07 + z * (2.08757232129817482790e-09
        + z * -1.13596475577881948265e-11)))));
    double v[2];
    v[0] = sr;
    v[1] = cr;
    *s = sign[k & 3] * v[k & 1];
    *c = sign[(k + 1) & 3] * v[(k & 1) ^ 1];
}

#endif
