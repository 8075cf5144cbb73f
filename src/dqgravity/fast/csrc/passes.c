/*
 * The gravity algorithm's two passes, with every dual-quaternion product written out:
 *
 * 1. root to leaves, B_i = N_i J_i (eq. 35-36), kept as its rotation
 *    r_i = r_N (c + s u) = c r_N + s (r_N u) with c, s = cos, sin(q_i / 2), and its
 *    translation t_i = t_N + d_i R(r_N) u (the translation of N_i plus the joint's slide
 *    d_i); then gravity in the joint frame, g_i = r_i^* g_parent r_i (eq. 34);
 * 2. leaves to root, the effort of joint i from its finished accumulated centroid A_i
 *    (eq. 28-29), then A_parent += B_i A_i B_i^{-*} (eq. 32-33): the mass is unchanged
 *    and the moment M = m c becomes m t_i + r_i M r_i^* (eq. 24).
 *
 * The operations and their order are those of the numba kernels that were the library's
 * first fast path, so that results agree with the NumPy reference to about 1e-12, with
 * those kernels bit for bit, and between the single-configuration and the interleaved
 * versions here bit for bit. Build without -ffast-math and without contraction into fused
 * multiply-adds (-ffp-contract=off): either would change the rounding.
 */
#include "passes.h"

#include <math.h>

/* MSVC's C compiler knows restrict only as __restrict before C11 mode. */
#if defined(_MSC_VER) && !defined(__clang__) && \
    (!defined(__STDC_VERSION__) || __STDC_VERSION__ < 199901L)
#define restrict __restrict
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Several versions of dqg_passes_lanes, chosen when the module loads, where the compiler
 * and the C library support it (an ifunc resolver: GCC or Clang, x86-64, glibc Linux). */
#if defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__) && defined(__GNUC__)
#if defined(__has_attribute)
#if __has_attribute(target_clones)
#define DQG_TARGET_CLONES 1
#endif
#endif
#endif

#if defined(DQG_TARGET_CLONES)
#define DQG_LANES_TARGETS __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define DQG_LANES_TARGETS
#endif

/* The helpers of the lane loops must be inlined into each version of dqg_passes_lanes to
 * be compiled for its instruction set. */
#if defined(__GNUC__)
#define DQG_INLINE static inline __attribute__((always_inline))
#else
#define DQG_INLINE static inline
#endif

/* Plan columns, see passes.h. */
enum {
    P_RN = 0,     /* r_N (4) */
    P_RNU = 4,    /* r_N u (4) */
    P_TN = 8,     /* t_N (3) */
    P_RU = 11,    /* R(r_N) u (3) */
    P_U = 14,     /* u (3) */
    P_PITCH = 17, /* pitch */
    P_BODY = 18,  /* C_i (4) */
    P_PARENT = 22,
    P_TYPE = 23
};

/* Joint type codes, as in the Python model. */
#define TYPE_REVOLUTE 0.0
#define TYPE_PRISMATIC 1.0
#define TYPE_HELICAL 2.0

/* Scratch columns per joint of dqg_passes. */
enum { W_R = 0, W_T = 4, W_G = DQG_WORK_G, W_A = DQG_WORK_A, W_ROW = DQG_WORK_ROW };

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

void dqg_sincos(double x, double *sin_x, double *cos_x)
{
    if (!(fabs(x) < DQG_SINCOS_RANGE)) { /* also NaN and infinity */
        *sin_x = sin(x);
        *cos_x = cos(x);
        return;
    }
    sincos_reduced(x, sin_x, cos_x);
}

ptrdiff_t dqg_plan_check(const double *plan, ptrdiff_t n)
{
    ptrdiff_t i;
    for (i = 0; i < n; ++i) {
        const double parent = plan[i * DQG_PLAN_COLUMNS + P_PARENT];
        const double type = plan[i * DQG_PLAN_COLUMNS + P_TYPE];
        const int root = parent == -1.0;
        const int inner = parent >= 0.0 && parent < (double)i && parent == floor(parent);
        if (!(root || inner))
            return i;
        if (!(type == TYPE_REVOLUTE || type == TYPE_PRISMATIC || type == TYPE_HELICAL))
            return i;
    }
    return -1;
}

/* The parent of a plan row: -1 for the base (the plan is checked, so this is exact). */
DQG_INLINE ptrdiff_t parent_of(const double *row)
{
    return row[P_PARENT] < 0.0 ? -1 : (ptrdiff_t)row[P_PARENT];
}

/* ------------------------------------------------------------------------------------ */
/* One configuration                                                                    */
/* ------------------------------------------------------------------------------------ */

/* q and out are not restrict: out may be q itself (every q_i is read in the first pass,
 * every effort written in the second). The plan and g0 are only read; work is private. */
ptrdiff_t dqg_passes(const double *restrict plan, ptrdiff_t n, const double *restrict g0,
                     const double *q, double *out, double *restrict work)
{
    double *const cv = work + n * W_ROW;
    double *const sv = cv + n;
    ptrdiff_t bad = 0;
    ptrdiff_t i;

    /* cos and sin of q_i / 2 for every joint first: independent of one another, they
     * vectorise; a far angle, NaN or infinity gets the C library's after */
    for (i = 0; i < n; ++i)
        sincos_reduced(0.5 * q[i], &sv[i], &cv[i]);
    for (i = 0; i < n; ++i) {
        const double x = 0.5 * q[i];
        if (!(fabs(x) < DQG_SINCOS_RANGE)) {
            bad += !isfinite(x);
            sv[i] = sin(x);
            cv[i] = cos(x);
        }
    }

    /* Root to leaves: B_i = N_i J_i (eq. 35-36) and g_i = r_i^* g_parent r_i (eq. 34);
     * a parent's gravity is ready before its children need it. */
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_PLAN_COLUMNS;
        double *w = work + i * W_ROW;
        const double qi = q[i];
        const double type = row[P_TYPE];
        const ptrdiff_t p = parent_of(row);
        const double *g = p < 0 ? g0 : work + p * W_ROW + W_G;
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
            /* r_i = c r_N + s r_N u: the direct part of N_i J_i */
            const double rw = c * row[P_RN + 0] + s * row[P_RNU + 0];
            const double rx = c * row[P_RN + 1] + s * row[P_RNU + 1];
            const double ry = c * row[P_RN + 2] + s * row[P_RNU + 2];
            const double rz = c * row[P_RN + 3] + s * row[P_RNU + 3];
            const double gx = g[0];
            const double gy = g[1];
            const double gz = g[2];
            /* g_i = r_i^* g r_i = g - w e + v x e with e = 2 v x g, v the vector part of r_i */
            const double ex = 2.0 * (ry * gz - rz * gy);
            const double ey = 2.0 * (rz * gx - rx * gz);
            const double ez = 2.0 * (rx * gy - ry * gx);
            w[W_R + 0] = rw;
            w[W_R + 1] = rx;
            w[W_R + 2] = ry;
            w[W_R + 3] = rz;
            w[W_T + 0] = row[P_TN + 0] + d * row[P_RU + 0];
            w[W_T + 1] = row[P_TN + 1] + d * row[P_RU + 1];
            w[W_T + 2] = row[P_TN + 2] + d * row[P_RU + 2];
            w[W_G + 0] = gx - rw * ex + (ry * ez - rz * ey);
            w[W_G + 1] = gy - rw * ey + (rz * ex - rx * ez);
            w[W_G + 2] = gz - rw * ez + (rx * ey - ry * ex);
            w[W_A + 0] = row[P_BODY + 0];
            w[W_A + 1] = row[P_BODY + 1];
            w[W_A + 2] = row[P_BODY + 2];
            w[W_A + 3] = row[P_BODY + 3];
        }
    }

    /* Leaves to root: efforts (eq. 28-29) and A_parent += B_i A_i B_i^{-*} (eq. 32-33);
     * A_i is complete once every child (index > i) has been added. */
    for (i = n - 1; i >= 0; --i) {
        const double *row = plan + i * DQG_PLAN_COLUMNS;
        const double *w = work + i * W_ROW;
        const double type = row[P_TYPE];
        const ptrdiff_t p = parent_of(row);
        const double m = w[W_A + 0];
        const double mx = w[W_A + 1];
        const double my = w[W_A + 2];
        const double mz = w[W_A + 3];
        const double gx = w[W_G + 0];
        const double gy = w[W_G + 1];
        const double gz = w[W_G + 2];
        const double ux = row[P_U + 0];
        const double uy = row[P_U + 1];
        const double uz = row[P_U + 2];
        /* eq. 28-29: torque = -(dual(A) x g) . u, force = -direct(A) g . u */
        const double force = -m * (gx * ux + gy * uy + gz * uz);
        if (type == TYPE_PRISMATIC) {
            out[i] = force;
        } else {
            const double torque = -((my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy +
                                    (mx * gy - my * gx) * uz);
            out[i] = type == TYPE_HELICAL ? torque + row[P_PITCH] * force : torque;
        }
        if (p >= 0) {
            double *a = work + p * W_ROW + W_A;
            const double rw = w[W_R + 0];
            const double rx = w[W_R + 1];
            const double ry = w[W_R + 2];
            const double rz = w[W_R + 3];
            /* r M r^* = M + w e + v x e with e = 2 v x M; then add m t (eq. 24) */
            const double ex = 2.0 * (ry * mz - rz * my);
            const double ey = 2.0 * (rz * mx - rx * mz);
            const double ez = 2.0 * (rx * my - ry * mx);
            a[0] += m;
            a[1] += mx + rw * ex + (ry * ez - rz * ey) + m * w[W_T + 0];
            a[2] += my + rw * ey + (rz * ex - rx * ez) + m * w[W_T + 1];
            a[3] += mz + rw * ez + (rx * ey - ry * ex) + m * w[W_T + 2];
        }
    }
    return bad;
}

/* ------------------------------------------------------------------------------------ */
/* DQG_LANES configurations side by side                                                */
/* ------------------------------------------------------------------------------------ */

/*
 * The passes are chains of dependent operations joint after joint; running DQG_LANES
 * independent configurations side by side lets the processor overlap them, and the loops
 * over lanes, innermost, let the compiler use vector instructions across configurations.
 *
 * Scratch layout, every column DQG_LANES wide (one lane per configuration):
 *   joint i:  n blocks of LW_COLUMNS columns, those of dqg_passes (r_i, t_i, g_i, A_i);
 *   then      q transposed (n columns), efforts transposed (n columns),
 *             cos, sin and slide of the current joint (3 columns), g0 broadcast (3).
 */
#define L DQG_LANES
enum { LW_R = 0, LW_T = 4, LW_G = 7, LW_A = 10, LW_COLUMNS = 14 };

size_t dqg_lanes_work_size(ptrdiff_t n)
{
    return ((size_t)n * (LW_COLUMNS + 2) + 6) * L;
}

/* cos and sin of q_i / 2 and the slide d_i of one joint in every lane (for eq. 35-36). */
DQG_INLINE void lanes_motion(double type, double pitch, const double *restrict qv,
                             double *restrict cv, double *restrict sv, double *restrict dv)
{
    int b;
    if (type == TYPE_PRISMATIC) {
        for (b = 0; b < L; ++b) {
            cv[b] = 1.0;
            sv[b] = 0.0;
            dv[b] = qv[b];
        }
        return;
    }
    /* every lane through the polynomials: a far angle or NaN gives a meaningless result
     * there (and no undefined behaviour: nothing is converted to an integer), replaced
     * by the C library's right after */
    for (b = 0; b < L; ++b)
        sincos_reduced(0.5 * qv[b], &sv[b], &cv[b]);
    for (b = 0; b < L; ++b) { /* rare: the far angles */
        const double x = 0.5 * qv[b];
        if (!(fabs(x) < DQG_SINCOS_RANGE)) {
            sv[b] = sin(x);
            cv[b] = cos(x);
        }
    }
    if (type == TYPE_HELICAL) {
        for (b = 0; b < L; ++b)
            dv[b] = pitch * qv[b];
    } else {
        for (b = 0; b < L; ++b)
            dv[b] = 0.0;
    }
}

/* B_i (eq. 35-36) and g_i = r_i^* g_parent r_i (eq. 34) of one joint in every lane; g is
 * the parent's gravity (or g0), w the joint's scratch block. */
DQG_INLINE void lanes_down(const double *restrict row, const double *restrict cv,
                           const double *restrict sv, const double *restrict dv,
                           const double *restrict g, double *restrict w)
{
    const double rn0 = row[P_RN + 0], rn1 = row[P_RN + 1];
    const double rn2 = row[P_RN + 2], rn3 = row[P_RN + 3];
    const double ru0 = row[P_RNU + 0], ru1 = row[P_RNU + 1];
    const double ru2 = row[P_RNU + 2], ru3 = row[P_RNU + 3];
    const double tn0 = row[P_TN + 0], tn1 = row[P_TN + 1], tn2 = row[P_TN + 2];
    const double au0 = row[P_RU + 0], au1 = row[P_RU + 1], au2 = row[P_RU + 2];
    const double c0 = row[P_BODY + 0], c1 = row[P_BODY + 1];
    const double c2 = row[P_BODY + 2], c3 = row[P_BODY + 3];
    int b;
    for (b = 0; b < L; ++b) {
        const double c = cv[b];
        const double s = sv[b];
        const double d = dv[b];
        const double rw = c * rn0 + s * ru0;
        const double rx = c * rn1 + s * ru1;
        const double ry = c * rn2 + s * ru2;
        const double rz = c * rn3 + s * ru3;
        const double gx = g[0 * L + b];
        const double gy = g[1 * L + b];
        const double gz = g[2 * L + b];
        const double ex = 2.0 * (ry * gz - rz * gy);
        const double ey = 2.0 * (rz * gx - rx * gz);
        const double ez = 2.0 * (rx * gy - ry * gx);
        w[(LW_R + 0) * L + b] = rw;
        w[(LW_R + 1) * L + b] = rx;
        w[(LW_R + 2) * L + b] = ry;
        w[(LW_R + 3) * L + b] = rz;
        w[(LW_T + 0) * L + b] = tn0 + d * au0;
        w[(LW_T + 1) * L + b] = tn1 + d * au1;
        w[(LW_T + 2) * L + b] = tn2 + d * au2;
        w[(LW_G + 0) * L + b] = gx - rw * ex + (ry * ez - rz * ey);
        w[(LW_G + 1) * L + b] = gy - rw * ey + (rz * ex - rx * ez);
        w[(LW_G + 2) * L + b] = gz - rw * ez + (rx * ey - ry * ex);
        w[(LW_A + 0) * L + b] = c0;
        w[(LW_A + 1) * L + b] = c1;
        w[(LW_A + 2) * L + b] = c2;
        w[(LW_A + 3) * L + b] = c3;
    }
}

/* Force and torque of joint i in lane b (eq. 28-29), w its scratch block. */
DQG_INLINE void lane_force_torque(const double *restrict w, int b, double ux, double uy,
                                  double uz, double *force, double *torque)
{
    const double m = w[(LW_A + 0) * L + b];
    const double mx = w[(LW_A + 1) * L + b];
    const double my = w[(LW_A + 2) * L + b];
    const double mz = w[(LW_A + 3) * L + b];
    const double gx = w[(LW_G + 0) * L + b];
    const double gy = w[(LW_G + 1) * L + b];
    const double gz = w[(LW_G + 2) * L + b];
    *force = -m * (gx * ux + gy * uy + gz * uz);
    *torque = -((my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy + (mx * gy - my * gx) * uz);
}

/* The effort of one joint in every lane (eq. 28-29), to ev: one loop per joint type. */
DQG_INLINE void lanes_effort(const double *restrict row, const double *restrict w,
                             double *restrict ev)
{
    const double ux = row[P_U + 0], uy = row[P_U + 1], uz = row[P_U + 2];
    const double pitch = row[P_PITCH];
    const double type = row[P_TYPE];
    double force, torque;
    int b;
    if (type == TYPE_PRISMATIC) {
        for (b = 0; b < L; ++b) {
            lane_force_torque(w, b, ux, uy, uz, &force, &torque);
            ev[b] = force;
        }
    } else if (type == TYPE_HELICAL) {
        for (b = 0; b < L; ++b) {
            lane_force_torque(w, b, ux, uy, uz, &force, &torque);
            ev[b] = torque + pitch * force;
        }
    } else {
        for (b = 0; b < L; ++b) {
            lane_force_torque(w, b, ux, uy, uz, &force, &torque);
            ev[b] = torque;
        }
    }
}

/* A_parent += B_i A_i B_i^{-*} (eq. 32-33, eq. 24) in every lane; a is the parent's A. */
DQG_INLINE void lanes_accumulate(const double *restrict w, double *restrict a)
{
    int b;
    for (b = 0; b < L; ++b) {
        const double m = w[(LW_A + 0) * L + b];
        const double mx = w[(LW_A + 1) * L + b];
        const double my = w[(LW_A + 2) * L + b];
        const double mz = w[(LW_A + 3) * L + b];
        const double rw = w[(LW_R + 0) * L + b];
        const double rx = w[(LW_R + 1) * L + b];
        const double ry = w[(LW_R + 2) * L + b];
        const double rz = w[(LW_R + 3) * L + b];
        const double ex = 2.0 * (ry * mz - rz * my);
        const double ey = 2.0 * (rz * mx - rx * mz);
        const double ez = 2.0 * (rx * my - ry * mx);
        a[0 * L + b] += m;
        a[1 * L + b] += mx + rw * ex + (ry * ez - rz * ey) + m * w[(LW_T + 0) * L + b];
        a[2 * L + b] += my + rw * ey + (rz * ex - rx * ez) + m * w[(LW_T + 1) * L + b];
        a[3 * L + b] += mz + rw * ez + (rx * ey - ry * ex) + m * w[(LW_T + 2) * L + b];
    }
}

/* q and out may be the same rows: q is copied into the scratch before any effort is
 * written, and the efforts are copied out at the end. Static, behind dqg_passes_lanes:
 * some compilers resolve the versions of a function only for calls from its own file. */
DQG_LANES_TARGETS
static ptrdiff_t passes_lanes(const double *restrict plan, ptrdiff_t n,
                              const double *restrict g0, const double *q, double *out,
                              double *restrict work)
{
    double *const qt = work + (size_t)n * LW_COLUMNS * L;
    double *const et = qt + (size_t)n * L;
    double *const cv = et + (size_t)n * L;
    double *const sv = cv + L;
    double *const dv = sv + L;
    double *const gb = dv + L;
    ptrdiff_t bad = 0;
    ptrdiff_t i;
    int b;

    /* q of every lane, transposed (joint by joint, DQG_LANES wide), and its NaN/inf count */
    for (b = 0; b < L; ++b) {
        for (i = 0; i < n; ++i) {
            const double qi = q[b * n + i];
            bad += !isfinite(qi);
            qt[i * L + b] = qi;
        }
    }
    for (b = 0; b < L; ++b) {
        gb[0 * L + b] = g0[0];
        gb[1 * L + b] = g0[1];
        gb[2 * L + b] = g0[2];
    }

    /* Root to leaves: B_i = N_i J_i (eq. 35-36) and g_i = r_i^* g_parent r_i (eq. 34). */
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_PLAN_COLUMNS;
        const ptrdiff_t p = parent_of(row);
        const double *g = p < 0 ? gb : work + (p * LW_COLUMNS + LW_G) * L;
        lanes_motion(row[P_TYPE], row[P_PITCH], qt + i * L, cv, sv, dv);
        lanes_down(row, cv, sv, dv, g, work + i * LW_COLUMNS * L);
    }

    /* Leaves to root: efforts (eq. 28-29) and A_parent += B_i A_i B_i^{-*} (eq. 32-33). */
    for (i = n - 1; i >= 0; --i) {
        const double *row = plan + i * DQG_PLAN_COLUMNS;
        const ptrdiff_t p = parent_of(row);
        const double *w = work + i * LW_COLUMNS * L;
        lanes_effort(row, w, et + i * L);
        if (p >= 0)
            lanes_accumulate(w, work + (p * LW_COLUMNS + LW_A) * L);
    }

    /* efforts of every lane, back to rows */
    for (b = 0; b < L; ++b)
        for (i = 0; i < n; ++i)
            out[b * n + i] = et[i * L + b];
    return bad;
}

ptrdiff_t dqg_passes_lanes(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                           double *out, double *work)
{
    return passes_lanes(plan, n, g0, q, out, work);
}

#if defined(DQG_TARGET_CLONES)
const char *dqg_simd_target(void)
{
    /* the order of preference of the target_clones resolver */
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f"))
        return "avx512f";
    if (__builtin_cpu_supports("avx2"))
        return "avx2";
    return "default";
}
#else
const char *dqg_simd_target(void)
{
    return "none";
}
#endif
