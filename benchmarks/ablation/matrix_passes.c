/*
 * Ablation: the gravity algorithm's two passes written with homogeneous transforms instead
 * of dual quaternions, in C99, next to the library's own passes (passes.c), for timing
 * the two algebras side by side on the same plan.
 *
 * A transform [[R, t], [0, 1]] is kept as its rotation block R (3x3, row-major) and its
 * translation t (3): multiplying by the constant last row would be wasted work in any
 * implementation. Both functions below read the same plan (passes.h), run serially and
 * one configuration at a time (no lanes, no threads), with their scratch allocated once
 * per call, so that the comparison is the algebra only.
 *
 * Per joint and configuration, dq_batch (dqg_passes of passes.c) does, as written:
 *   cos, sin of q_i / 2 (polynomials, a vectorised loop over the joints first);
 *   r_i = c r_N + s (r_N u)                   8 mul  4 add   (r_N u read from the plan)
 *   t_i = t_N + d (R(r_N) u)                  3 mul  3 add
 *   g_i = r_i^* g r_i = g - w e + v x e,
 *         e = 2 v x g                        18 mul 12 add
 *   efforts (eq. 28-29)                      13 mul  7 add
 *   A_p += (m, m t_i + r_i M r_i^*)          21 mul 19 add
 *   in all                                   63 mul 45 add
 * and matrix_batch (below) does:
 *   cos, sin of q_i (the same polynomials, the same vectorised loop);
 *   R_N from the quaternion r_N              18 mul 12 add   (no matrix in the plan)
 *   R_J = c I + s [u]x + (1 - c) u u^T       15 mul 10 add   (Rodrigues)
 *   R_i = R_N R_J                            27 mul 18 add
 *   t_i = t_N + d (R(r_N) u)                  3 mul  3 add   (R(r_N) u from the plan)
 *   g_i = R_i^T g                             9 mul  6 add
 *   efforts (eq. 28-29)                      13 mul  7 add
 *   A_p += (m, R_i M + m t_i)                12 mul 13 add
 *   in all                                   97 mul 69 add
 * (counts for a revolute joint; a prismatic joint has c = 1, s = 0, d = q_i, a helical one
 * d = pitch q_i). The plan's q-independent products are used by both alike: r_N u only
 * by the dual quaternions, R(r_N) u by both; the matrix version derives R_N and R_J
 * inside, as the dual-quaternion version derives r_i inside, since the plan holds no
 * matrix.
 *
 * The functions trust the plan, as dqg_passes does: check it with dqg_plan_check first.
 * Build as passes.c is built (-O3 -std=c99 -ffp-contract=off): no fused multiply-adds, so
 * that both agree with the library to about 1e-12.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "passes.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#if defined(__GNUC__)
#define INLINE static inline __attribute__((always_inline))
#else
#define INLINE static inline
#endif

/* Plan columns, as in passes.c. */
enum {
    P_RN = 0,     /* r_N (4) */
    P_TN = 8,     /* t_N (3) */
    P_RU = 11,    /* R(r_N) u (3) */
    P_U = 14,     /* u (3) */
    P_PITCH = 17, /* pitch */
    P_BODY = 18,  /* C_i (4) */
    P_PARENT = 22,
    P_TYPE = 23
};

#define TYPE_PRISMATIC 1.0
#define TYPE_HELICAL 2.0

/* Scratch per joint of matrix_batch: R_i (0:9), t_i (9:12), g_i (12:15), A_i (15:19); then
 * cos and sin of q_i (n each). */
enum { M_R = 0, M_T = 9, M_G = 12, M_A = 15, M_ROW = 19 };

int64_t dq_batch(const double *plan, long n, const double *g0, const double *q, double *out,
                 long rows);
int64_t matrix_batch(const double *plan, long n, const double *g0, const double *q,
                     double *out, long rows);

/* sin and cos: a copy of passes.c's sincos_reduced (static there), so that both versions
 * pay the same for them: Cody-Waite reduction by pi/2, fdlibm's polynomials. */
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

INLINE double floor_small(double y)
{
    const double t = (y + 6755399441055744.0) - 6755399441055744.0;
    return (t - 0.5) + copysign(0.5, y - t);
}

INLINE void sincos_reduced(double x, double *sin_x, double *cos_x)
{
    const double k = floor_small(x * TWO_OVER_PI + 0.5);
    const double r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    const double z = r * r;
    const double sr = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    const double cr =
        1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    const double m = k - 4.0 * floor_small(0.25 * k);
    const int swap = (m == 1.0) | (m == 3.0);
    const int negate_sin = m >= 2.0;
    const int negate_cos = (m == 1.0) | (m == 2.0);
    const double s = swap ? cr : sr;
    const double c = swap ? sr : cr;
    *sin_x = negate_sin ? -s : s;
    *cos_x = negate_cos ? -c : c;
}

/* The library's passes, one configuration after the other. */
int64_t dq_batch(const double *plan, long n, const double *g0, const double *q, double *out,
                 long rows)
{
    double *work = malloc(((size_t)n * DQG_WORK + 1) * sizeof(double));
    int64_t bad = 0;
    long j;
    if (work == NULL)
        return -1;
    for (j = 0; j < rows; ++j)
        bad += dqg_passes(plan, n, g0, q + (ptrdiff_t)j * n, out + (ptrdiff_t)j * n, work);
    free(work);
    return bad;
}

/* Both passes with matrices for one configuration q (n,) into out (n,), which may be q. */
static int64_t matrix_passes(const double *restrict plan, long n, const double *restrict g0,
                             const double *q, double *out, double *restrict work)
{
    double *const cv = work + (size_t)n * M_ROW;
    double *const sv = cv + n;
    int64_t bad = 0;
    long i;

    /* cos and sin of q_i for every joint first, as dqg_passes does for q_i / 2 */
    for (i = 0; i < n; ++i)
        sincos_reduced(q[i], &sv[i], &cv[i]);
    for (i = 0; i < n; ++i) {
        const double x = q[i];
        if (!(fabs(x) < DQG_SINCOS_RANGE)) {
            bad += !isfinite(x);
            sv[i] = sin(x);
            cv[i] = cos(x);
        }
    }

    /* Root to leaves: T_i = T_N T_J(q_i) and g_i = R_i^T g_parent. */
    for (i = 0; i < n; ++i) {
        const double *row = plan + (size_t)i * DQG_PLAN_COLUMNS;
        double *w = work + (size_t)i * M_ROW;
        const double qi = q[i];
        const double type = row[P_TYPE];
        const double parent = row[P_PARENT];
        const double *g = parent < 0.0 ? g0 : work + (size_t)parent * M_ROW + M_G;
        const double ux = row[P_U + 0], uy = row[P_U + 1], uz = row[P_U + 2];
        double c, s, d;
        if (type == TYPE_PRISMATIC) {
            c = 1.0;
            s = 0.0;
            d = qi;
        } else {
            c = cv[i];
            s = sv[i];
            d = type == TYPE_HELICAL ? row[P_PITCH] * qi : 0.0;
        }
        {
            /* R_N from the unit quaternion r_N = (qw, qx, qy, qz) */
            const double qw = row[P_RN + 0], qx = row[P_RN + 1];
            const double qy = row[P_RN + 2], qz = row[P_RN + 3];
            const double xx = qx * qx, yy = qy * qy, zz = qz * qz;
            const double xy = qx * qy, xz = qx * qz, yz = qy * qz;
            const double wx = qw * qx, wy = qw * qy, wz = qw * qz;
            const double n00 = 1.0 - 2.0 * (yy + zz);
            const double n01 = 2.0 * (xy - wz);
            const double n02 = 2.0 * (xz + wy);
            const double n10 = 2.0 * (xy + wz);
            const double n11 = 1.0 - 2.0 * (xx + zz);
            const double n12 = 2.0 * (yz - wx);
            const double n20 = 2.0 * (xz - wy);
            const double n21 = 2.0 * (yz + wx);
            const double n22 = 1.0 - 2.0 * (xx + yy);
            /* Rodrigues: R_J = c I + s [u]x + (1 - c) u u^T */
            const double v = 1.0 - c;
            const double vx = v * ux, vy = v * uy, vz = v * uz;
            const double sx = s * ux, sy = s * uy, sz = s * uz;
            const double j00 = c + vx * ux;
            const double j01 = vx * uy - sz;
            const double j02 = vx * uz + sy;
            const double j10 = vy * ux + sz;
            const double j11 = c + vy * uy;
            const double j12 = vy * uz - sx;
            const double j20 = vz * ux - sy;
            const double j21 = vz * uy + sx;
            const double j22 = c + vz * uz;
            /* R_i = R_N R_J */
            const double r00 = n00 * j00 + n01 * j10 + n02 * j20;
            const double r01 = n00 * j01 + n01 * j11 + n02 * j21;
            const double r02 = n00 * j02 + n01 * j12 + n02 * j22;
            const double r10 = n10 * j00 + n11 * j10 + n12 * j20;
            const double r11 = n10 * j01 + n11 * j11 + n12 * j21;
            const double r12 = n10 * j02 + n11 * j12 + n12 * j22;
            const double r20 = n20 * j00 + n21 * j10 + n22 * j20;
            const double r21 = n20 * j01 + n21 * j11 + n22 * j21;
            const double r22 = n20 * j02 + n21 * j12 + n22 * j22;
            const double gx = g[0], gy = g[1], gz = g[2];
            w[M_R + 0] = r00;
            w[M_R + 1] = r01;
            w[M_R + 2] = r02;
            w[M_R + 3] = r10;
            w[M_R + 4] = r11;
            w[M_R + 5] = r12;
            w[M_R + 6] = r20;
            w[M_R + 7] = r21;
            w[M_R + 8] = r22;
            /* t_i = t_N + R_N (d u) */
            w[M_T + 0] = row[P_TN + 0] + d * row[P_RU + 0];
            w[M_T + 1] = row[P_TN + 1] + d * row[P_RU + 1];
            w[M_T + 2] = row[P_TN + 2] + d * row[P_RU + 2];
            /* g_i = R_i^T g_parent */
            w[M_G + 0] = r00 * gx + r10 * gy + r20 * gz;
            w[M_G + 1] = r01 * gx + r11 * gy + r21 * gz;
            w[M_G + 2] = r02 * gx + r12 * gy + r22 * gz;
            w[M_A + 0] = row[P_BODY + 0];
            w[M_A + 1] = row[P_BODY + 1];
            w[M_A + 2] = row[P_BODY + 2];
            w[M_A + 3] = row[P_BODY + 3];
        }
    }

    /* Leaves to root: efforts (eq. 28-29), then the centroid moved into the parent:
     * (m, M) becomes (m, R_i M + m t_i), M = m c the first moment. */
    for (i = n - 1; i >= 0; --i) {
        const double *row = plan + (size_t)i * DQG_PLAN_COLUMNS;
        const double *w = work + (size_t)i * M_ROW;
        const double type = row[P_TYPE];
        const double parent = row[P_PARENT];
        const double m = w[M_A + 0];
        const double mx = w[M_A + 1];
        const double my = w[M_A + 2];
        const double mz = w[M_A + 3];
        const double gx = w[M_G + 0];
        const double gy = w[M_G + 1];
        const double gz = w[M_G + 2];
        const double ux = row[P_U + 0];
        const double uy = row[P_U + 1];
        const double uz = row[P_U + 2];
        const double force = -m * (gx * ux + gy * uy + gz * uz);
        if (type == TYPE_PRISMATIC) {
            out[i] = force;
        } else {
            const double torque = -((my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy +
                                    (mx * gy - my * gx) * uz);
            out[i] = type == TYPE_HELICAL ? torque + row[P_PITCH] * force : torque;
        }
        if (parent >= 0.0) {
            double *a = work + (size_t)parent * M_ROW + M_A;
            a[0] += m;
            a[1] += w[M_R + 0] * mx + w[M_R + 1] * my + w[M_R + 2] * mz + m * w[M_T + 0];
            a[2] += w[M_R + 3] * mx + w[M_R + 4] * my + w[M_R + 5] * mz + m * w[M_T + 1];
            a[3] += w[M_R + 6] * mx + w[M_R + 7] * my + w[M_R + 8] * mz + m * w[M_T + 2];
        }
    }
    return bad;
}

/* The matrix passes, one configuration after the other. */
int64_t matrix_batch(const double *plan, long n, const double *g0, const double *q,
                     double *out, long rows)
{
    double *work = malloc(((size_t)n * (M_ROW + 2) + 1) * sizeof(double));
    int64_t bad = 0;
    long j;
    if (work == NULL)
        return -1;
    for (j = 0; j < rows; ++j)
        bad += matrix_passes(plan, n, g0, q + (ptrdiff_t)j * n, out + (ptrdiff_t)j * n, work);
    free(work);
    return bad;
}
