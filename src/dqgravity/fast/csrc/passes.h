/*
 * The two passes of the gravity algorithm over a plan, in C99.
 *
 * A plan is a C-contiguous array of doubles of shape (n + 1, DQG_PLAN_COLUMNS), one row
 * per joint (joints numbered so that a parent comes before its children), built by
 * dqgravity.fast.plan.make_plan:
 *
 *   0:4   r_N       rotation of N_i, the joint's placement in its parent at q = 0
 *   4:8   r_N u     the same times the axis u as a pure quaternion
 *   8:11  t_N       translation of N_i
 *   11:14 R(r_N) u  the axis in the parent frame
 *   14:17 u         the axis in the joint frame (unit)
 *   17    pitch     [m/rad], helical joints
 *   18:22 C_i       body centroid (m, m c), payload included
 *   22    parent    index of the parent joint, -1 for the base (an exact integer)
 *   23    type      0 revolute, 1 prismatic, 2 helical
 *
 * Row n holds gravity in the base frame in columns 0:3; the functions here take g0
 * separately and never read row n.
 *
 * The functions trust their arguments: check a plan once with dqg_plan_check before
 * handing it to them.
 */
#ifndef DQGRAVITY_PASSES_H
#define DQGRAVITY_PASSES_H

#include <stddef.h>

/* Columns of a plan row. */
#define DQG_PLAN_COLUMNS 24

/* Scratch of dqg_passes: n rows of DQG_WORK_ROW doubles, r_i (0:4), t_i (4:7), g_i (7:10)
 * and A_i (10:14), then cos and sin of q_i / 2 (n each): DQG_WORK doubles per joint. */
#define DQG_WORK_ROW 14
#define DQG_WORK_G 7
#define DQG_WORK_A 10
#define DQG_WORK 16

/* Configurations that dqg_passes_lanes runs side by side. */
#define DQG_LANES 8

/* Above this many joints the scratch of interleaved configurations outgrows the cache and
 * gains little: bigger models run one configuration at a time. */
#define DQG_LANES_MAX_JOINTS 1024

/* Batches with at least this many joint evaluations (configurations x joints) are worth
 * running on several threads. */
#define DQG_PARALLEL_MIN_WORK 6000

/* dqg_sincos uses its own reduction and polynomials for |x| below this, libm elsewhere. */
#define DQG_SINCOS_RANGE 1e5

/* sin x and cos x; within 2 ulp of libm for |x| < DQG_SINCOS_RANGE, libm's outside. */
void dqg_sincos(double x, double *sin_x, double *cos_x);

/* -1 if every row of the plan has an integer parent in [-1, i) and a known type code,
 * else the index of the first row that has not. Any plan that passes is safe to run. */
ptrdiff_t dqg_plan_check(const double *plan, ptrdiff_t n);

/* Both passes for one configuration: q (n,) in, efforts out (n,); out may be q itself.
 * work holds n * DQG_WORK doubles; on return row i (at i * DQG_WORK_ROW) holds g_i at
 * DQG_WORK_G and A_i at DQG_WORK_A. Returns how many entries of q are NaN or infinite. */
ptrdiff_t dqg_passes(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                     double *out, double *work);

/* Doubles of scratch that dqg_passes_lanes needs for n joints. */
size_t dqg_lanes_work_size(ptrdiff_t n);

/* dqg_passes for DQG_LANES consecutive configurations q (DQG_LANES, n) side by side, to
 * out (DQG_LANES, n), which may be q itself; work holds dqg_lanes_work_size(n) doubles.
 * Results are identical to dqg_passes row by row. Returns the NaN/inf count of q. */
ptrdiff_t dqg_passes_lanes(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                           double *out, double *work);

/* The version of dqg_passes_lanes that this processor runs: "avx512f", "avx2" or
 * "default" where several were compiled, "none" where only one was. */
const char *dqg_simd_target(void);

#endif /* DQGRAVITY_PASSES_H */
