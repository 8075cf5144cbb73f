/*
 * The dynamics of a moving robot over a dynamics plan, in C99: recursive Newton-Euler
 * (efforts of q, qd, qdd), the composite-rigid-body mass matrix and the dynamics
 * regressor, with twists and wrenches as dual vectors in the joint frames O_i.
 *
 * A twist of body i is the dual vector w + eps v (angular velocity w, velocity v of the
 * origin of O_i), a wrench n + eps f (moment n about that origin, force f), both in O_i
 * axes. The unit dual quaternion B_i = N_i J_i = r_i + eps (1/2) t_i r_i (eq. 35-36),
 * parent_from_joint, moves them between frames: a twist of the parent into O_i as
 * (r_i^* w r_i, r_i^* (v + w x t_i) r_i), a wrench of O_i into the parent as
 * (r_i n r_i^* + t_i x f', f' = r_i f r_i^*), the centroid's move B A B^{-*} (eq. 24)
 * extended to the moment of a force. A body's inertia is its centroid C_i = (m, h = m c)
 * (what gravity reads) and its rotational inertia I_i about the origin of O_i; gravity
 * enters as the base's acceleration -g_0, so that qd = qdd = 0 gives the gravity efforts
 * of the paper (eq. 28-29).
 *
 * A dynamics plan is a C-contiguous array of doubles (n + 1, DQG_DYN_COLUMNS), one row
 * per joint in topological order, made by dqgravity.fast.dynamics.make_dynamics_plan
 * (columns named once there, DYNAMICS_LAYOUT; the offsets below are tested against it);
 * row n holds gravity in the base frame in columns 0:3. Its links, for the regressor, are
 * a second array (L, DQG_LINK_COLUMNS): each link's placement in the frame of the joint
 * that moves it, and that joint.
 *
 * The functions trust their arguments: check a plan once with dqg_dyn_plan_check.
 */
#ifndef DQGRAVITY_DYNAMICS_H
#define DQGRAVITY_DYNAMICS_H

#include <stddef.h>

/* Columns of a dynamics plan row (offset, width). */
#define DQG_DYN_COLUMNS 48
#define DQG_DYN_RN 0        /* r_N (4), rotation of N_i */
#define DQG_DYN_RNU 4       /* r_N u (4) */
#define DQG_DYN_TN 8        /* t_N (3), translation of N_i */
#define DQG_DYN_RU 11       /* R(r_N) u (3), the axis in the parent frame */
#define DQG_DYN_U 14        /* u (3), the axis in O_i */
#define DQG_DYN_TURN 17     /* turn (1) [rad per unit of q] */
#define DQG_DYN_SLIDE 18    /* slide (1) [m per unit of q] */
#define DQG_DYN_PARENT 19   /* parent (1), -1 for the base */
#define DQG_DYN_BODY 20     /* C_i (4): (m, h = m c) of body i in O_i, payload included */
#define DQG_DYN_INERTIA 24  /* I_i (6): (ixx, ixy, ixz, iyy, iyz, izz) about O_i's origin */
#define DQG_DYN_ARMATURE 30 /* armature (1) [kg m^2 or kg] */
#define DQG_DYN_RNM 31      /* R(r_N) (9), row major */
#define DQG_DYN_KIND 40     /* axis kind (1): 0, 1, 2 for u = e_x, e_y, e_z; 3 another u */
#define DQG_DYN_NTURNS 41   /* 0 if R(r_N) is the identity, else 1 */
/* columns 42:48 are padding (rows of 384 bytes) */

/* Columns of a link row: the link's placement joint_from_link as its rotation (4) and
 * translation (3), then the joint that moves it (-1: the base). */
#define DQG_LINK_COLUMNS 8
#define DQG_LINK_R 0
#define DQG_LINK_T 4
#define DQG_LINK_JOINT 7

/* Doubles of scratch a configuration needs: DQG_DYN_WORK_ROW a joint, as many for the
 * base, and cos and sin of up to DYN_SINCOS_BLOCK joints, or (the mass matrix in the base
 * frame) 12 a joint more than the joints' rows. */
#define DQG_DYN_WORK_ROW 30
#define DYN_SINCOS_BLOCK 64
#define DQG_DYN_WORK_SIZE(n) \
    ((size_t)(n) * (DQG_DYN_WORK_ROW + 12) + DQG_DYN_WORK_ROW + 2 * DYN_SINCOS_BLOCK)

/* From this many joints the mass matrix is computed in the base frame (M_ij = S_i . F_j,
 * 6 multiply-adds an entry), below column by column up the tree (fewer set-up steps). */
#ifndef DQG_DYN_CRBA_BASE_JOINTS
#define DQG_DYN_CRBA_BASE_JOINTS 16
#endif

/* Configurations that dqg_rnea_lanes runs side by side. */
#ifndef DQG_DYN_LANES
#define DQG_DYN_LANES 8
#endif

/* Up to this many joints, batches of Newton-Euler run DQG_DYN_LANES configurations side by
 * side (dqg_rnea_lanes); above, their scratch outgrows the caches, and rows run one by
 * one. */
#define DQG_DYN_LANES_MAX_JOINTS 128

/* Joints up to which the single-configuration calls keep their scratch on the stack. */
#define DQG_DYN_STACK_JOINTS 64

/* Batches of at least this many joint evaluations are worth several threads. */
#define DQG_DYN_PARALLEL_MIN_WORK 2000

/* -1 if every row has an integer parent in [-1, i), finite weights, an axis kind in
 * {0, 1, 2, 3} whose u is e_k for k < 3, and a neutral rotation r_N of (+-1, 0, 0, 0)
 * where it is marked as not turning; else the first bad row; and for the links (NULL: none), L + 1 + the first link whose joint is not an
 * integer in [-1, n). */
ptrdiff_t dqg_dyn_plan_check(const double *plan, ptrdiff_t n, const double *links,
                             ptrdiff_t n_links);

/* Efforts tau (n,) of q, qd, qdd (n,) each, gravity g0 (3,) in the base frame:
 * tau_i = S_i . F_i + armature_i qdd_i (recursive Newton-Euler). out may be any of the
 * inputs. work holds DQG_DYN_WORK_SIZE(n) doubles. Returns how many inputs are NaN or
 * infinite plus how many efforts are (an overflow, as of qd = 1e200): out is meaningless
 * unless it is 0. */
ptrdiff_t dqg_rnea(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                   const double *qd, const double *qdd, double *out, double *work);

/* Doubles of scratch dqg_rnea_lanes needs for n joints. */
size_t dqg_rnea_lanes_work_size(ptrdiff_t n);

/* dqg_rnea for DQG_DYN_LANES consecutive configurations q, qd, qdd (DQG_DYN_LANES, n) side by side,
 * into out (DQG_DYN_LANES, n), which may be any of the inputs; the same results as dqg_rnea
 * row by row, bit for bit. work holds dqg_rnea_lanes_work_size(n) doubles. Returns the
 * NaN/inf count of the inputs and the efforts. */
ptrdiff_t dqg_rnea_lanes(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                         const double *qd, const double *qdd, double *out, double *work);

/* The joint-space mass matrix (n, n) at q (composite rigid bodies), both triangles,
 * armature on the diagonal. work holds DQG_DYN_WORK_SIZE(n) doubles. Returns the NaN/inf
 * count of q and of the matrix (an overflow). */
ptrdiff_t dqg_crba(const double *plan, ptrdiff_t n, const double *q, double *out,
                   double *work);

/* The dynamics regressor (n, 10 L) at q, qd, qdd: column 10 k + c the efforts of a unit of
 * link k's parameter c, (m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) in the link
 * frame, inertia about its origin (no armature). work holds DQG_DYN_WORK_SIZE(n) doubles.
 * Returns the NaN/inf count of the inputs and of the regressor (an overflow). */
ptrdiff_t dqg_regressor(const double *plan, ptrdiff_t n, const double *links, ptrdiff_t n_links,
                        const double *g0, const double *q, const double *qd,
                        const double *qdd, double *out, double *work);

/* What a batch computes: one of the three, row by row. */
enum dqg_dyn_kind { DQG_DYN_RNEA, DQG_DYN_CRBA, DQG_DYN_REGRESSOR };

/* A batch of rows configurations: q, qd, qdd (rows, n) (qd, qdd unused for the mass
 * matrix), out (rows, per-row size), split over up to threads threads for enough work.
 * Returns the NaN/inf count of the inputs and outputs, or DQG_NO_MEMORY (batch.h). */
ptrdiff_t dqg_dynamics_rows(enum dqg_dyn_kind kind, const double *plan, ptrdiff_t n,
                            const double *links, ptrdiff_t n_links, const double *g0,
                            const double *q, const double *qd, const double *qdd, double *out,
                            ptrdiff_t rows, int threads);

/* dqg_dynamics_rows with q tested against the joint limits lower, upper (n,) each (NULL:
 * none), by each thread for its rows: a position outside adds to the count returned (and
 * out is then not to be used; Newton-Euler's lanes test their positions as they read them,
 * the other kinds a block's before computing it). */
ptrdiff_t dqg_dynamics_rows_within(enum dqg_dyn_kind kind, const double *plan, ptrdiff_t n,
                                   const double *links, ptrdiff_t n_links, const double *g0,
                                   const double *q, const double *qd, const double *qdd,
                                   double *out, ptrdiff_t rows, int threads,
                                   const double *lower, const double *upper);

#endif /* DQGRAVITY_DYNAMICS_H */
