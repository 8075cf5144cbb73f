/*
 * dqgravity: sin and cos for the passes, inlined where they are used.
 *
 * Included by passes.c (and by the benchmarks' 4x4-matrix ablation, so that both pay the
 * same for them). DQG_INLINE must be defined before inclusion.
 */
#ifndef DQGRAVITY_SINCOS_H
#define DQGRAVITY_SINCOS_H

#include <math.h>

/*
 * sin and cos: the C library's cost about as much as the rest of a joint's work. Cody-Waite
 * reduction by pi/2 in three parts (as fdlibm's, the first two with 33 bits, so that
 * k * part is exact for |k| < 2**20) and fdlibm's minimax polynomials on [-pi/4, pi/4];
 * within 2 ulp of the C library for |x| < DQG_SINCOS_RANGE, which is where they are used.
 */
#define TWO_OVER_PI 0.63661977236758134308
#define PIO2_1 1.57079632673412561417e+00
#define PIO2_2 6.07710050630396597660e-11
#define PIO2_3 2.02226624871116645580e-21
#define S1 -1.66666666666666324348e-01
#define S2 8.33333333332248946124e-03
#define S3 -1.98412698298579493134e-04
#define S4 2.75573137070700676789e-06
#define S5 -2.50507602534068634195e-08
#define S6 1.58969099521155010221e-10
#define C1 4.16666666666666019037e-02
#define C2 -1.38888888888741095749e-03
#define C3 2.48015872894767294178e-05
#define C4 -2.75573143513906633035e-07
#define C5 2.08757232129817482790e-09
#define C6 -1.13596475577881948265e-11

/* floor(y) for |y| < 2**51, exactly, with neither a call nor a branch (so that a loop of
 * them vectorises on any target): t = y + 1.5 * 2**52 - 1.5 * 2**52 is y rounded to an
 * integer, and floor(y) is t if t <= y, else t - 1, all exact in double precision. */
DQG_INLINE double floor_small(double y)
{
    const double t = (y + 6755399441055744.0) - 6755399441055744.0;
    return (t - 0.5) + copysign(0.5, y - t);
}

/* sin x and cos x for |x| < DQG_SINCOS_RANGE, without branches or calls (so that a loop of
 * them vectorises): the quadrant is selected, not branched on. */
DQG_INLINE void sincos_reduced(double x, double *sin_x, double *cos_x)
{
    const double k = floor_small(x * TWO_OVER_PI + 0.5);
    const double r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    const double z = r * r;
    const double sr = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    const double cr =
        1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    /* k mod 4 in {0, 1, 2, 3}: exact, k being an integer of magnitude below 2**17 */
    const double m = k - 4.0 * floor_small(0.25 * k);
    /* quadrants 0..3: (sr, cr), (cr, -sr), (-sr, -cr), (-cr, sr) */
    const int swap = (m == 1.0) | (m == 3.0);
    const int negate_sin = m >= 2.0;
    const int negate_cos = (m == 1.0) | (m == 2.0);
    const double s = swap ? cr : sr;
    const double c = swap ? sr : cr;
    *sin_x = negate_sin ? -s : s;
    *cos_x = negate_cos ? -c : c;
}

#endif /* DQGRAVITY_SINCOS_H */
