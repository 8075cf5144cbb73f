/*
 * Ablation: the gravity algorithm's two passes written with homogeneous transforms instead
 * of dual quaternions, in C99, next to the library's own passes (passes.c), for timing
 * the two algebras side by side on the same plan.
 *
 * A transform [[R, t], [0, 1]] is kept as its rotation block R (3x3, row-major) and its
 * translation t (3): multiplying by the constant last row would be wasted work in any
 * implementation. Both functions below read the same plan, packed as the library packs it
 * (dqg_pack, passes.h), run serially and one configuration at a time (no lanes, no
 * threads), with their scratch and packed plan allocated once per call, so that the
 * comparison is the algebra only: dq_batch runs the library's own dqg_passes, and
 * matrix_batch shares with it everything but the algebra: the same sin and cos
 * (dqg_sincos_many), and from the library's steps.h the same efforts (eq. 28-29) from A_i
 * and g_i and the same hand-over of g_i and A_i in registers from a joint to the next
 * when it is its child.
 *
 * Per joint and configuration, dq_batch (dqg_passes of passes.c) does, as written:
 *   cos, sin of q_i / 2 (polynomials, a vectorised loop over a block of joints first);
 *   r_i = c r_N + s (r_N u)                   8 mul  4 add   (r_N u read from the plan)
 *   t_i = t_N + d (R(r_N) u)                  3 mul  3 add
 *   g_i = r_i^* g r_i = g - w e + v x e,
 *         e = 2 v x g                        18 mul 12 add
 *   efforts (eq. 28-29)                      13 mul  7 add
 *   A_p += (m, m t_i + r_i M r_i^*)          21 mul 19 add
 *   in all                                   63 mul 45 add
 * and matrix_batch (below) does:
 *   cos, sin of q_i (the same polynomials, the same loop, over all joints first);
 *   R_N from the quaternion r_N              18 mul 12 add   (no matrix in the plan)
 *   R_J = c I + s [u]x + (1 - c) u u^T       15 mul 10 add   (Rodrigues)
 *   R_i = R_N R_J                            27 mul 18 add
 *   t_i = t_N + d (R(r_N) u)                  3 mul  3 add   (R(r_N) u from the plan)
 *   g_i = R_i^T g                             9 mul  6 add
 *   efforts (eq. 28-29)                      13 mul  7 add
 *   A_p += (m, R_i M + m t_i)                12 mul 13 add
 *   in all                                   97 mul 69 add
 * (counts for a revolute joint; c, s are those of turn q_i and d = slide q_i, with the
 * plan's weights: a prismatic joint has c = 1, s = 0, d = q_i, a helical one d = pitch q_i). The plan's q-independent products are used by both alike: r_N u only
 * by the dual quaternions, R(r_N) u by both; the matrix version derives R_N and R_J
 * inside, as the dual-quaternion version derives r_i inside, since the plan holds no
 * matrix. Besides, dqg_passes prefetches the plan and scratch rows ahead of it, for chains
 * that outgrow the caches (the ablation's robots fit in them).
 *
 * The functions trust the plan, as dqg_passes does: check it with dqg_plan_check first.
 * Build as passes.c is built (-O3 -std=c99 -ffp-contract=off): no fused multiply-adds, so
 * that both agree with the library to about 1e-12.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "steps.h"

/* Scratch per joint of matrix_passes: R_i (0:9), t_i (9:12), g_i (12:15), A_i (15:19); then
 * cos and sin of q_i (n each). */
enum { M_R = 0, M_T = 9, M_G = 12, M_A = 15, M_ROW = 19 };

int64_t dq_batch(const double *plan, long n, const double *g0, const double *q, double *out,
                 long rows);
int64_t matrix_batch(const double *plan, long n, const double *g0, const double *q,
                     double *out, long rows);

/* Root to leaves, one joint: T_i = T_N T_J(q_i) and g_i = R_i^T g_parent, to the scratch w
 * with A_i = C_i; u is the joint's axis. Returns g_i. */
DQG_INLINE struct dqg_v3 matrix_down(const struct dqg_down *row, const double *u,
                                     struct dqg_motion mo, struct dqg_v3 g, double *w)
{
    const double c = mo.c, s = mo.s, d = mo.d;
    const double ux = u[0], uy = u[1], uz = u[2];
    /* R_N from the unit quaternion r_N = (qw, qx, qy, qz) */
    const double qw = row->rn[0], qx = row->rn[1], qy = row->rn[2], qz = row->rn[3];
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
    /* g_i = R_i^T g_parent */
    struct dqg_v3 gi;
    gi.x = r00 * g.x + r10 * g.y + r20 * g.z;
    gi.y = r01 * g.x + r11 * g.y + r21 * g.z;
    gi.z = r02 * g.x + r12 * g.y + r22 * g.z;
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
    w[M_T + 0] = row->tn[0] + d * row->ru[0];
    w[M_T + 1] = row->tn[1] + d * row->ru[1];
    w[M_T + 2] = row->tn[2] + d * row->ru[2];
    w[M_G + 0] = gi.x;
    w[M_G + 1] = gi.y;
    w[M_G + 2] = gi.z;
    w[M_A + 0] = row->body[0];
    w[M_A + 1] = row->body[1];
    w[M_A + 2] = row->body[2];
    w[M_A + 3] = row->body[3];
    return gi;
}

/* Leaves to root, one joint: the centroid a = A_i = (m, M), M = m c the first moment,
 * moved into the parent: (m, R_i M + m t_i) added to the parent's A at parent, whose new
 * value is returned. */
DQG_INLINE struct dqg_v4 matrix_accumulate(const double *w, struct dqg_v4 a, double *parent)
{
    struct dqg_v4 p = dqg_load4(parent, 1);
    p.w += a.w;
    p.x += w[M_R + 0] * a.x + w[M_R + 1] * a.y + w[M_R + 2] * a.z + a.w * w[M_T + 0];
    p.y += w[M_R + 3] * a.x + w[M_R + 4] * a.y + w[M_R + 5] * a.z + a.w * w[M_T + 1];
    p.z += w[M_R + 6] * a.x + w[M_R + 7] * a.y + w[M_R + 8] * a.z + a.w * w[M_T + 2];
    parent[0] = p.w;
    parent[1] = p.x;
    parent[2] = p.y;
    parent[3] = p.z;
    return p;
}

/* Both passes with matrices for one configuration q (n,) into out (n,), which may be q;
 * work holds n * (M_ROW + 2) doubles; many as for DQG_TWO_SIZES. */
DQG_INLINE ptrdiff_t matrix_passes(const dqg_plan *plan, const double *g0, const double *q,
                                   double *out, double *work, int many)
{
    const ptrdiff_t n = plan->n;
    double *const cv = work + n * M_ROW;
    double *const sv = cv + n;
    /* cos and sin of q_i for every joint first, as dqg_passes does for q_i / 2 */
    const ptrdiff_t bad = many ? dqg_sincos_many(q, plan->turn, n, 1.0, cv, sv)
                               : dqg_sincos_block(q, plan->turn, 1, n, 1.0, cv, sv);
    struct dqg_v3 g = dqg_load3(g0, 1);
    struct dqg_v4 a = {0.0, 0.0, 0.0, 0.0};
    int carried = 0;
    ptrdiff_t i;

    /* Root to leaves: T_i = T_N T_J(q_i) and g_i = R_i^T g_parent. */
    for (i = 0; i < n; ++i) {
        const struct dqg_down *row = plan->down + i;
        const ptrdiff_t p = row->parent;
        const struct dqg_motion mo = dqg_motion_at(1, cv[i], sv[i], row->slide, q[i]);
        if (p != i - 1) /* else g holds the parent's, as in dqg_passes */
            g = dqg_load3(p < 0 ? g0 : work + p * M_ROW + M_G, 1);
        g = matrix_down(row, plan->up[i].u, mo, g, work + i * M_ROW);
    }

    /* Leaves to root: efforts (eq. 28-29), then the centroid moved into the parent. */
    for (i = n - 1; i >= 0; --i) {
        const double *w = work + i * M_ROW;
        const ptrdiff_t p = plan->up[i].parent;
        if (!carried) /* else a holds A_i, finished by its last child, as in dqg_passes */
            a = dqg_load4(w + M_A, 1);
        out[i] = dqg_step_effort(1, 1, plan->up[i].turn, plan->up[i].slide, plan->up[i].u, a,
                                 dqg_load3(w + M_G, 1));
        carried = p >= 0 && p == i - 1;
        if (p >= 0)
            a = matrix_accumulate(w, a, work + p * M_ROW + M_A);
    }
    return bad;
}

DQG_TWO_SIZES(matrix_sized, matrix_passes)

/* fn's passes over rows configurations, one after the other, with the plan (n + 1, 24)
 * packed once and work_doubles of scratch; -1 if memory could not be allocated. */
static int64_t run_batch(ptrdiff_t (*fn)(const dqg_plan *, const double *, const double *,
                                         double *, double *),
                         size_t work_doubles, const double *plan, long n, const double *g0,
                         const double *q, double *out, long rows)
{
    void *packed_memory = malloc(dqg_pack_size(n));
    double *work = malloc((work_doubles + 1) * sizeof(double));
    dqg_plan packed;
    int64_t bad = 0;
    long j;
    if (packed_memory == NULL || work == NULL) {
        bad = -1;
    } else {
        dqg_pack(plan, n, packed_memory, &packed);
        for (j = 0; j < rows; ++j)
            bad += fn(&packed, g0, q + (ptrdiff_t)j * n, out + (ptrdiff_t)j * n, work);
    }
    free(work);
    free(packed_memory);
    return bad;
}

/* The library's passes, one configuration after the other. */
int64_t dq_batch(const double *plan, long n, const double *g0, const double *q, double *out,
                 long rows)
{
    return run_batch(dqg_passes, DQG_WORK_SIZE(n), plan, n, g0, q, out, rows);
}

/* The matrix passes, one configuration after the other. */
int64_t matrix_batch(const double *plan, long n, const double *g0, const double *q,
                     double *out, long rows)
{
    return run_batch(matrix_sized, (size_t)n * (M_ROW + 2), plan, n, g0, q, out, rows);
}
