/*
 * dqgravity: one joint's arithmetic in each pass, every dual-quaternion product written
 * out, inlined where it is used: by the single-configuration and the interleaved passes of
 * passes.c alike (and by the benchmarks' 4x4-matrix ablation, which shares the efforts).
 *
 * A joint's scratch is read and written through a pointer w and a stride S between its
 * columns: S = 1 for one configuration (columns side by side), S = DQG_LANES for the lane
 * b of interleaved configurations (w pointing at lane b of the joint's block). Inlined
 * with a constant S, each step compiles to what a hand-written copy for that layout
 * would, and a loop over the lanes calling it vectorises across them.
 *
 * Values travel between the steps as small structs (kept in registers once inlined), so
 * that a caller can hand a joint the value its predecessor left in registers instead of
 * reading it back from memory.
 *
 * The steps' pointers are not restrict (those of dqg_sincos_block, which loops itself,
 * are): the lane loops' own functions, whose pointers are, tell the compiler that the
 * lanes do not alias. restrict here, scoped to one lane's call, hides that from GCC, which
 * then does not vectorise across the lanes (batches ran three times slower).
 */
#ifndef DQGRAVITY_STEPS_H
#define DQGRAVITY_STEPS_H

#include <math.h>
#include <stddef.h>

#include "passes.h"

/* MSVC's C compiler knows restrict only as __restrict before C11 mode. */
#if defined(_MSC_VER) && !defined(__clang__) && \
    (!defined(__STDC_VERSION__) || __STDC_VERSION__ < 199901L)
#define restrict __restrict
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* The helpers of the lane loops must be inlined into each version of dqg_passes_lanes to
 * be compiled for its instruction set. */
#ifndef DQG_INLINE
#if defined(__GNUC__)
#define DQG_INLINE static inline __attribute__((always_inline))
#else
#define DQG_INLINE static inline
#endif
#endif

#if defined(__GNUC__)
#define DQG_NOINLINE __attribute__((noinline))
#else
#define DQG_NOINLINE
#endif

#include "sincos.h"

/* static ptrdiff_t name(plan, g0, q, out, work), as dqg_passes takes them: body (a
 * DQG_INLINE function of those and a flag many) compiled twice, with many = 1 for
 * DQG_SIMD_MIN_JOINTS joints or more and with many = 0 below, so that the copy for a
 * small model calls no function: with Clang, a call anywhere in it, even one not taken,
 * slowed a UR5's passes by a tenth (and the 4x4-matrix ones by half). The copies are kept
 * out of name, which would otherwise take both in again. */
#define DQG_TWO_SIZES(name, body)                                                           \
    DQG_NOINLINE static ptrdiff_t name##_few(const dqg_plan *plan, const double *g0,        \
                                             const double *q, double *out, double *work)    \
    {                                                                                       \
        return body(plan, g0, q, out, work, 0);                                             \
    }                                                                                       \
    DQG_NOINLINE static ptrdiff_t name##_many(const dqg_plan *plan, const double *g0,       \
                                              const double *q, double *out, double *work)   \
    {                                                                                       \
        return body(plan, g0, q, out, work, 1);                                             \
    }                                                                                       \
    static ptrdiff_t name(const dqg_plan *plan, const double *g0, const double *q,          \
                          double *out, double *work)                                        \
    {                                                                                       \
        return plan->n >= DQG_SIMD_MIN_JOINTS ? name##_many(plan, g0, q, out, work)         \
                                              : name##_few(plan, g0, q, out, work);         \
    }

/* Scratch columns of a joint: r_i (4), t_i (3), g_i (3), A_i (4). */
enum { W_R = 0, W_T = 4, W_G = DQG_WORK_G, W_A = DQG_WORK_A, W_ROW = DQG_WORK_ROW };

struct dqg_v3 {
    double x, y, z;
};

/* A quaternion (w, x, y, z), or a centroid (m, m c). */
struct dqg_v4 {
    double w, x, y, z;
};

/* A joint's motion at q_i: c, s = cos, sin(q_i / 2) of its rotation (of q_i for the
 * ablation's matrices), d its slide. */
struct dqg_motion {
    double c, s, d;
};

DQG_INLINE struct dqg_v3 dqg_load3(const double *p, ptrdiff_t S)
{
    struct dqg_v3 v;
    v.x = p[0 * S];
    v.y = p[1 * S];
    v.z = p[2 * S];
    return v;
}

DQG_INLINE struct dqg_v4 dqg_load4(const double *p, ptrdiff_t S)
{
    struct dqg_v4 v;
    v.w = p[0 * S];
    v.x = p[1 * S];
    v.y = p[2 * S];
    v.z = p[3 * S];
    return v;
}

/* The motion of a joint of the given type (eq. 35-36): a prismatic joint slides by q_i and
 * does not turn, a helical one turns and slides by pitch q_i, a revolute one only turns;
 * cq, sq are cos and sin of q_i / 2 (unused for a prismatic joint). */
DQG_INLINE struct dqg_motion dqg_motion_of(int32_t type, double pitch, double qi, double cq,
                                           double sq)
{
    struct dqg_motion mo;
    mo.c = type == DQG_PRISMATIC ? 1.0 : cq;
    mo.s = type == DQG_PRISMATIC ? 0.0 : sq;
    mo.d = type == DQG_PRISMATIC ? qi : type == DQG_HELICAL ? pitch * qi : 0.0;
    return mo;
}

/* Root to leaves, one joint: B_i = N_i J_i (eq. 35-36), kept as its rotation
 * r_i = c r_N + s (r_N u) and its translation t_i = t_N + d R(r_N) u, then gravity in the
 * joint frame g_i = r_i^* g r_i (eq. 34) from the parent's g; r_i, t_i, g_i and A_i = C_i
 * (the body, to which the children add) go to the scratch w. Returns g_i. */
DQG_INLINE struct dqg_v3 dqg_step_down(const struct dqg_down *row, struct dqg_motion mo,
                                       struct dqg_v3 g, double *w, ptrdiff_t S)
{
    const double c = mo.c, s = mo.s, d = mo.d;
    /* r_i = c r_N + s r_N u: the direct part of N_i J_i */
    const double rw = c * row->rn[0] + s * row->rnu[0];
    const double rx = c * row->rn[1] + s * row->rnu[1];
    const double ry = c * row->rn[2] + s * row->rnu[2];
    const double rz = c * row->rn[3] + s * row->rnu[3];
    /* g_i = r_i^* g r_i = g - w e + v x e with e = 2 v x g, v the vector part of r_i */
    const double ex = 2.0 * (ry * g.z - rz * g.y);
    const double ey = 2.0 * (rz * g.x - rx * g.z);
    const double ez = 2.0 * (rx * g.y - ry * g.x);
    struct dqg_v3 gi;
    gi.x = g.x - rw * ex + (ry * ez - rz * ey);
    gi.y = g.y - rw * ey + (rz * ex - rx * ez);
    gi.z = g.z - rw * ez + (rx * ey - ry * ex);
    w[(W_R + 0) * S] = rw;
    w[(W_R + 1) * S] = rx;
    w[(W_R + 2) * S] = ry;
    w[(W_R + 3) * S] = rz;
    w[(W_T + 0) * S] = row->tn[0] + d * row->ru[0];
    w[(W_T + 1) * S] = row->tn[1] + d * row->ru[1];
    w[(W_T + 2) * S] = row->tn[2] + d * row->ru[2];
    w[(W_G + 0) * S] = gi.x;
    w[(W_G + 1) * S] = gi.y;
    w[(W_G + 2) * S] = gi.z;
    w[(W_A + 0) * S] = row->body[0];
    w[(W_A + 1) * S] = row->body[1];
    w[(W_A + 2) * S] = row->body[2];
    w[(W_A + 3) * S] = row->body[3];
    return gi;
}

/* Leaves to root, one joint of the given type, axis u and pitch: its effort from its
 * finished accumulated centroid a = A_i = (m, M) and its gravity g = g_i (eq. 28-29):
 * torque = -(dual(A) x g) . u, force = -direct(A) g . u; a helical joint's effort is
 * torque + pitch force. */
DQG_INLINE double dqg_step_effort(int32_t type, double pitch, const double *u, struct dqg_v4 a,
                                  struct dqg_v3 g)
{
    const double ux = u[0], uy = u[1], uz = u[2];
    const double force = -a.w * (g.x * ux + g.y * uy + g.z * uz);
    const double torque = -((a.y * g.z - a.z * g.y) * ux + (a.z * g.x - a.x * g.z) * uy +
                            (a.x * g.y - a.y * g.x) * uz);
    return type == DQG_PRISMATIC ? force : type == DQG_HELICAL ? torque + pitch * force : torque;
}

/* Leaves to root, one joint: A_parent += B_i A_i B_i^{-*} (eq. 32-33) with a = A_i and
 * B_i's r_i, t_i read from the joint's scratch w: the mass is unchanged and the moment
 * M = m c becomes m t_i + r_i M r_i^* (eq. 24). parent points at the parent's A (stride
 * S), updated in place; returns its new value. */
DQG_INLINE struct dqg_v4 dqg_step_accumulate(const double *w, struct dqg_v4 a,
                                             double *parent, ptrdiff_t S)
{
    const double rw = w[(W_R + 0) * S];
    const double rx = w[(W_R + 1) * S];
    const double ry = w[(W_R + 2) * S];
    const double rz = w[(W_R + 3) * S];
    /* r M r^* = M + w e + v x e with e = 2 v x M; then add m t (eq. 24) */
    const double ex = 2.0 * (ry * a.z - rz * a.y);
    const double ey = 2.0 * (rz * a.x - rx * a.z);
    const double ez = 2.0 * (rx * a.y - ry * a.x);
    struct dqg_v4 p = dqg_load4(parent, S);
    p.w += a.w;
    p.x += a.x + rw * ex + (ry * ez - rz * ey) + a.w * w[(W_T + 0) * S];
    p.y += a.y + rw * ey + (rz * ex - rx * ez) + a.w * w[(W_T + 1) * S];
    p.z += a.z + rw * ez + (rx * ey - ry * ex) + a.w * w[(W_T + 2) * S];
    parent[0 * S] = p.w;
    parent[1 * S] = p.x;
    parent[2 * S] = p.y;
    parent[3 * S] = p.z;
    return p;
}

/* cos and sin of scale q_i for count joints into cv, sv: the polynomials for every one
 * (independent of one another, they vectorise), then the C library's for a far angle,
 * NaN or infinity. Returns how many q_i are NaN or infinite. */
DQG_INLINE ptrdiff_t dqg_sincos_block(const double *restrict q, ptrdiff_t count, double scale,
                                      double *restrict cv, double *restrict sv)
{
    ptrdiff_t bad = 0;
    ptrdiff_t i;
    for (i = 0; i < count; ++i)
        sincos_reduced(scale * q[i], &sv[i], &cv[i]);
    for (i = 0; i < count; ++i) {
        const double x = scale * q[i];
        if (!(fabs(x) < DQG_SINCOS_RANGE)) {
            bad += !isfinite(x);
            sv[i] = sin(x);
            cv[i] = cos(x);
        }
    }
    return bad;
}

#endif /* DQGRAVITY_STEPS_H */
