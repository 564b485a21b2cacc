/* Every kernel called once, nothing else: the Cortex-M4F image of the kernels
 * alone, whose symbols show which run-time helpers the kernels pull in (the
 * f32 image must hold no __aeabi_d* soft-double helper, no double libm). */
#ifndef KR6G_KERNELS_INCLUDE
#define KR6G_KERNELS_INCLUDE "kr6.h"
#endif
#ifndef KR6G_FN_PREFIX
#define KR6G_FN_PREFIX kr6
#endif
#include KR6G_KERNELS_INCLUDE

#define CAT2(a, b) a##_##b
#define CAT(a, b) CAT2(a, b)
#define FN(name) CAT(KR6G_FN_PREFIX, name)

#ifdef KR6G_F32
typedef float real;
#else
typedef double real;
#endif

static volatile real sink;
static volatile int isink;

static void use(const real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        sink = x[i];
    }
}

int main(void)
{
    real q[3], qd[3], qdd[3], p[3], o[27];
    int i, it = 0;
    for (i = 0; i < 3; ++i) {
        q[i] = sink;
        qd[i] = sink;
        qdd[i] = sink;
        p[i] = sink;
    }
    FN(fk_pose)(q, o);
    use(o, 12);
    FN(fk_position)(q, o);
    use(o, 3);
    FN(jacobian)(q, o);
    use(o, 9);
    isink = FN(ik)(p, q, isink, o);
    use(o, 3);
    isink = FN(ik_newton)(p, q, sink, isink, o, &it);
    use(o, 3);
    isink = it;
    FN(mass_matrix)(q, o);
    use(o, 9);
    FN(coriolis_matrices)(q, o);
    use(o, 27);
    FN(coriolis)(q, qd, o);
    use(o, 3);
    FN(gravity)(q, o);
    use(o, 3);
    FN(inverse_dynamics)(q, qd, qdd, o);
    use(o, 3);
    isink = FN(forward_dynamics)(q, qd, qdd, o);
    use(o, 3);
    isink = FN(joint_velocity)(q, p, o);
    use(o, 3);
    FN(energy)(q, qd, o);
    use(o, 2);
    return isink;
}
