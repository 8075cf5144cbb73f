/*
 * The two passes of the gravity algorithm over a plan, in C99.
 *
 * A plan is a C-contiguous array of doubles of shape (n + 1, DQG_PLAN_COLUMNS), one row
 * per joint (joints numbered so that a parent comes before its children), built by
 * dqgravity.fast.plan.make_plan. Its columns are defined once, by PLAN_LAYOUT in
 * dqgravity/fast/plan.py; the DQG_COL_* offsets below follow it, and the module's
 * PLAN_LAYOUT (made from them) is compared with it column by column by the tests. A row
 * carries the joint rule as data: the weights turn and slide of
 * dqgravity.model.joint_types.joint_rates (a joint turns by turn q_i and slides by
 * slide q_i; its effort is turn torque + slide force), and no type code.
 *
 * Row n holds gravity in the base frame in columns 0:3; the functions here take g0
 * separately and never read row n.
 *
 * The passes read the plan repacked (dqg_pack) into blocks, each holding only what one
 * pass reads, so that a pass over a long chain streams 160 + 48 + 8 bytes of plan a joint
 * instead of twice 192: the root-to-leaf pass reads struct dqg_down rows and the turn
 * weights (contiguous, for the cos and sin of a block of joints), the leaf-to-root pass
 * struct dqg_up rows, with 32-bit parent indices.
 *
 * The functions trust their arguments: check a plan once with dqg_plan_check before
 * packing it.
 */
#ifndef DQGRAVITY_PASSES_H
#define DQGRAVITY_PASSES_H

#include <stddef.h>
#include <stdint.h>

/* Columns of a plan row (offset, width): as PLAN_LAYOUT of dqgravity/fast/plan.py. */
#define DQG_PLAN_COLUMNS 24
#define DQG_COL_RN 0     /* r_N (4), rotation of N_i, the joint's placement at q = 0 */
#define DQG_COL_RNU 4    /* r_N u (4), the same times the axis as a pure quaternion */
#define DQG_COL_TN 8     /* t_N (3), translation of N_i */
#define DQG_COL_RU 11    /* R(r_N) u (3), the axis in the parent frame */
#define DQG_COL_U 14     /* u (3), the axis in the joint frame (unit) */
#define DQG_COL_SLIDE 17 /* slide (1) [m per unit of q] */
#define DQG_COL_BODY 18  /* C_i (4), body centroid (m, m c), payload included */
#define DQG_COL_PARENT 22 /* parent (1), -1 for the base (an exact integer) */
#define DQG_COL_TURN 23  /* turn (1) [rad per unit of q] */

/* What the root-to-leaf pass reads of joint i (160 bytes), besides its turn. */
struct dqg_down {
    double rn[4];   /* r_N */
    double rnu[4];  /* r_N u */
    double tn[3];   /* t_N */
    double ru[3];   /* R(r_N) u */
    double body[4]; /* C_i */
    double slide;
    int32_t parent; /* -1 for the base */
    int32_t moves;  /* DQG_TURNS if turn != 0, | DQG_SLIDES if slide != 0 */
};

/* What the leaf-to-root pass reads of joint i (48 bytes). */
struct dqg_up {
    double u[3];
    double turn;
    double slide;
    int32_t parent;
    int32_t moves; /* as in dqg_down */
};

/* Bits of the field moves: which of a joint's weights are not 0 (made from them by
 * dqg_pack), so that a pass can leave out the terms of a zero weight. */
#define DQG_TURNS 1
#define DQG_SLIDES 2

/* A packed plan: n rows of each block, and the joint limits that dqg_passes and
 * dqg_passes_lanes test q against, or NULL (dqg_pack's: no test). */
typedef struct {
    ptrdiff_t n;
    const struct dqg_down *down;
    const struct dqg_up *up;
    const double *turn;  /* n turn weights */
    const double *lower; /* NULL, or n lowest positions */
    const double *upper; /* NULL, or n highest positions */
} dqg_plan;

/* Joints a plan may have (parents are 32-bit). */
#define DQG_MAX_JOINTS INT32_MAX

/* Joints whose cos and sin of q_i / 2 dqg_passes computes together, ahead of their part
 * of the root-to-leaf pass. */
#define DQG_SINCOS_BLOCK 256

/* Scratch of dqg_passes: n rows of DQG_WORK_ROW doubles, r_i (0:4), t_i (4:7), g_i (7:10)
 * and A_i (10:14), then cos and sin of q_i / 2 for a block of joints:
 * DQG_WORK_SIZE(n) doubles in all. */
#define DQG_WORK_ROW 14
#define DQG_WORK_G 7
#define DQG_WORK_A 10
#define DQG_WORK_SIZE(n) \
    ((size_t)(n) * DQG_WORK_ROW + 2 * (size_t)((n) < DQG_SINCOS_BLOCK ? (n) : DQG_SINCOS_BLOCK))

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

/* From this many joints on, dqg_sincos_many runs the version for the processor's vectors:
 * below, the wider vectors' loop set-up costs more than it saves. */
#define DQG_SIMD_MIN_JOINTS 16

/* cos and sin of scale turn[i] q[i] for count joints into cv and sv, as the passes compute
 * them (dqg_sincos); returns how many of those angles are NaN or infinite. */
ptrdiff_t dqg_sincos_many(const double *q, const double *turn, ptrdiff_t count, double scale,
                          double *cv, double *sv);

/* -1 if every row of the plan has an integer parent in [-1, i) and finite turn and slide
 * weights, and n <= DQG_MAX_JOINTS, else the index of the first row that has not (n for too many
 * joints). Any plan that passes is safe to pack and run. */
ptrdiff_t dqg_plan_check(const double *plan, ptrdiff_t n);

/* Bytes of memory that dqg_pack needs for n joints, alignment included. */
size_t dqg_pack_size(ptrdiff_t n);

/* The checked plan (n + 1, DQG_PLAN_COLUMNS) packed into memory (dqg_pack_size(n) bytes,
 * any alignment), which *packed then refers to. */
void dqg_pack(const double *plan, ptrdiff_t n, void *memory, dqg_plan *packed);

/* How many of q (rows, n) lie outside their joint's limits: q[j, i] < lower[i] or
 * q[j, i] > upper[i] (NaN is neither). Counts row by row and stops after the first row
 * with any: 0 means every position is within its limits (or NaN). */
ptrdiff_t dqg_count_outside(const double *q, ptrdiff_t rows, ptrdiff_t n, const double *lower,
                            const double *upper);

/* Both passes for one configuration: q (n,) in, efforts out (n,); out may be q itself.
 * work holds DQG_WORK_SIZE(n) doubles; on return row i (at i * DQG_WORK_ROW) holds g_i at
 * DQG_WORK_G and A_i at DQG_WORK_A. Returns how many entries of q are NaN or infinite,
 * plus, for a plan with limits, how many are outside them (out then holds efforts all the
 * same, to be discarded). */
ptrdiff_t dqg_passes(const dqg_plan *plan, const double *g0, const double *q, double *out,
                     double *work);

/* Doubles of scratch that dqg_passes_lanes needs for n joints. */
size_t dqg_lanes_work_size(ptrdiff_t n);

/* dqg_passes for DQG_LANES consecutive configurations q (DQG_LANES, n) side by side, to
 * out (DQG_LANES, n), which may be q itself; work holds dqg_lanes_work_size(n) doubles.
 * Results are identical to dqg_passes row by row. Returns the NaN/inf count of q; for a
 * plan with limits, a positive count if any position is outside, and then nothing is
 * computed (out is not written). */
ptrdiff_t dqg_passes_lanes(const dqg_plan *plan, const double *g0, const double *q,
                           double *out, double *work);

/* The version of dqg_passes_lanes (and of dqg_sincos_many from DQG_SIMD_MIN_JOINTS on)
 * that this processor runs: "avx512f", "avx2" or "default" where several were compiled,
 * "none" where only one was. */
const char *dqg_simd_target(void);

#endif /* DQGRAVITY_PASSES_H */
