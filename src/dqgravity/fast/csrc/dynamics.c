/*
 * The dynamics of dynamics.h with every dual-quaternion product written out:
 *
 * 1. root to leaves, per joint: B_i = N_i J_i (eq. 35-36), as the gravity passes compute
 *    it (joint_steps.h: r_i = c r_N + s (r_N u), t_i = t_N + d_i R(r_N) u); the parent's
 *    twist and its derivative moved into O_i by B_i, plus the joint's own
 *    (S_i qd_i, S_i qdd_i + twist x S_i qd_i, S_i = (turn u, slide u)); the base's
 *    derivative is -g_0 (gravity as an acceleration of the base); then the body's wrench
 *    F_i = I_i a_i + v_i x* (I_i v_i);
 * 2. leaves to root: tau_i = S_i . F_i (+ armature qdd_i), then F_parent += B_i F_i,
 *    moved as the centroids are (eq. 32-33).
 *
 * The mass matrix composes the bodies leaves to root (C_parent += B_i C_i B_i^{-*} for
 * the centroid, eq. 24, and the rotational inertia turned and moved by the parallel-axis
 * theorem), then, for a short robot, takes each column's wrench I^c_i S_i up to the root
 * frame by frame; from DQG_DYN_CRBA_BASE_JOINTS joints it moves every S_i and I^c_i S_i
 * into the base frame once (root to leaves) and takes M_ij = S_i . F_j, 6 multiply-adds an
 * entry (a 1,000-joint chain: 6.7 us a joint before, some 1 us after). The regressor runs
 * the kinematics of 1., moves each link's twist into its link frame, and takes the ten
 * wrenches of a unit of each inertial parameter up to the root.
 *
 * Rotations: each joint's r_i turns six vectors (four down, two up), so r_i is expanded
 * once into its 3x3 matrix (by the formula of the sandwich r x r^*) and the matrix applied:
 * 9 multiplications a vector instead of the sandwich's 18. Build with -DDQG_DYN_SANDWICH
 * to apply r x r^* and r^* x r directly instead: measured the same for Newton-Euler and
 * 5-15% slower for the mass matrix, which turns each composite inertia
 * (benchmarks/ablation/bench_dynamics_ablation.py). Newton-Euler does so only for an axis
 * that is not along x, y or z (axis kind 3): for the others R_i = R(r_N) R_J is applied
 * as the plan's R(r_N), left out where it is the identity, and the turn of two components
 * by the full angle (see "B_i's rotation" below).
 *
 * Speed: batches of Newton-Euler run DQG_DYN_LANES configurations side by side (loops
 * over the lanes that the compiler vectorises, as the gravity passes' lanes), on several
 * threads that take chunks of rows as they go; the steps are compiled in a version for
 * every joint kind the plan tells apart (weights, axis kind, identity neutral rotation),
 * and one configuration and the lanes run the same steps, so that their results agree
 * bit for bit. Every call counts the non-finite values of its results with those of its
 * inputs: an overflow from finite inputs (qd = 1e200) is refused, not returned.
 */
#include "dynamics.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "batch.h"
#include "steps.h"

typedef struct dqg_v3 v3;
typedef struct dqg_v4 v4;

DQG_INLINE v3 ld3(const double *p)
{
    v3 a;
    a.x = p[0];
    a.y = p[1];
    a.z = p[2];
    return a;
}

DQG_INLINE void st3(double *p, v3 a)
{
    p[0] = a.x;
    p[1] = a.y;
    p[2] = a.z;
}

DQG_INLINE v3 add(v3 a, v3 b)
{
    a.x += b.x;
    a.y += b.y;
    a.z += b.z;
    return a;
}

DQG_INLINE v3 sub(v3 a, v3 b)
{
    a.x -= b.x;
    a.y -= b.y;
    a.z -= b.z;
    return a;
}

DQG_INLINE v3 scale(double s, v3 a)
{
    a.x *= s;
    a.y *= s;
    a.z *= s;
    return a;
}

DQG_INLINE v3 cross(v3 a, v3 b)
{
    v3 c;
    c.x = a.y * b.z - a.z * b.y;
    c.y = a.z * b.x - a.x * b.z;
    c.z = a.x * b.y - a.y * b.x;
    return c;
}

DQG_INLINE double dot(v3 a, v3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

/* I x for a symmetric inertia of six numbers (ixx, ixy, ixz, iyy, iyz, izz). */
DQG_INLINE v3 inertia_times(const double *in, v3 x)
{
    v3 y;
    y.x = in[0] * x.x + in[1] * x.y + in[2] * x.z;
    y.y = in[1] * x.x + in[3] * x.y + in[4] * x.z;
    y.z = in[2] * x.x + in[4] * x.y + in[5] * x.z;
    return y;
}

/* M a for a 3x3 matrix m read with its rows I apart and its columns J apart: (3, 1) is
 * M a for m row major, (1, 3) M^T a (constants, folded where it is inlined). */
DQG_INLINE v3 mat_apply(const double *m, int I, int J, v3 a)
{
    v3 b;
    b.x = m[0] * a.x + m[J] * a.y + m[2 * J] * a.z;
    b.y = m[I] * a.x + m[I + J] * a.y + m[I + 2 * J] * a.z;
    b.z = m[2 * I] * a.x + m[2 * I + J] * a.y + m[2 * I + 2 * J] * a.z;
    return b;
}

/* ------------------------------------------------------------------------------------ */
/* The rotation of a joint: up = r x r^* (O_i to the parent), down = r^* x r (back)      */
/* ------------------------------------------------------------------------------------ */

#if defined(DQG_DYN_SANDWICH)

/* Doubles a rotation takes in the scratch. */
#define ROT_SIZE 4

typedef struct {
    double w, x, y, z;
} rot;

DQG_INLINE rot rot_of(v4 r)
{
    rot q;
    q.w = r.w;
    q.x = r.x;
    q.y = r.y;
    q.z = r.z;
    return q;
}

/* a rotation stored and loaded with a stride S between the numbers */
DQG_INLINE void rot_stores(double *p, ptrdiff_t S, rot q)
{
    p[0] = q.w;
    p[S] = q.x;
    p[2 * S] = q.y;
    p[3 * S] = q.z;
}

DQG_INLINE rot rot_loads(const double *p, ptrdiff_t S)
{
    rot q;
    q.w = p[0];
    q.x = p[S];
    q.y = p[2 * S];
    q.z = p[3 * S];
    return q;
}

DQG_INLINE void rot_store(double *p, rot q)
{
    rot_stores(p, 1, q);
}

DQG_INLINE rot rot_load(const double *p)
{
    return rot_loads(p, 1);
}

/* r x r^* = x + w e + v x e with e = 2 v x x (v the vector part of r). */
DQG_INLINE v3 rot_up(rot q, v3 a)
{
    v3 v, e;
    v.x = q.x;
    v.y = q.y;
    v.z = q.z;
    e = cross(v, a);
    e = add(e, e);
    return add(add(a, scale(q.w, e)), cross(v, e));
}

/* r^* x r is rot_up of r^* = (w, -v): e and v change sign, so it is x - w e + v x e,
 * to the last bit (negation is exact). */
DQG_INLINE v3 rot_down(rot q, v3 a)
{
    q.x = -q.x;
    q.y = -q.y;
    q.z = -q.z;
    return rot_up(q, a);
}

#else

#define ROT_SIZE 9

/* R(r), row major: R x = r x r^*. */
typedef struct {
    double m[9];
} rot;

DQG_INLINE rot rot_of(v4 r)
{
    const double xx = r.x * r.x, yy = r.y * r.y, zz = r.z * r.z;
    const double xy = r.x * r.y, xz = r.x * r.z, yz = r.y * r.z;
    const double wx = r.w * r.x, wy = r.w * r.y, wz = r.w * r.z;
    rot R;
    R.m[0] = 1.0 - 2.0 * (yy + zz);
    R.m[1] = 2.0 * (xy - wz);
    R.m[2] = 2.0 * (xz + wy);
    R.m[3] = 2.0 * (xy + wz);
    R.m[4] = 1.0 - 2.0 * (xx + zz);
    R.m[5] = 2.0 * (yz - wx);
    R.m[6] = 2.0 * (xz - wy);
    R.m[7] = 2.0 * (yz + wx);
    R.m[8] = 1.0 - 2.0 * (xx + yy);
    return R;
}

DQG_INLINE void rot_store(double *p, rot R)
{
    memcpy(p, R.m, sizeof R.m);
}

DQG_INLINE rot rot_load(const double *p)
{
    rot R;
    memcpy(R.m, p, sizeof R.m);
    return R;
}

/* rot_store and rot_load with a stride S between the numbers */
DQG_INLINE void rot_stores(double *p, ptrdiff_t S, rot R)
{
    int k;
    for (k = 0; k < ROT_SIZE; ++k)
        p[k * S] = R.m[k];
}

DQG_INLINE rot rot_loads(const double *p, ptrdiff_t S)
{
    rot R;
    int k;
    for (k = 0; k < ROT_SIZE; ++k)
        R.m[k] = p[k * S];
    return R;
}

DQG_INLINE v3 rot_up(rot R, v3 a)
{
    return mat_apply(R.m, 3, 1, a);
}

DQG_INLINE v3 rot_down(rot R, v3 a)
{
    return mat_apply(R.m, 1, 3, a);
}

#endif

/* Scratch columns of a joint: its rotation (ROT_SIZE), t_i (3), the twist (w, v) and its
 * derivative (aw, av), the wrench (n, f); the mass matrix keeps the composite body
 * (m, h, I: 10) where the regressor and the RNEA keep the twist. */
enum {
    D_ROT = 0,
    D_T = 9,
    D_W = 12,
    D_V = 15,
    D_AW = 18,
    D_AV = 21,
    D_N = 24,
    D_F = 27,
    D_BODY = 12, /* mass matrix: (m, h, I) of the composite body */
    D_RUN = 22   /* mass matrix in the base frame: the first joint of i's run */
};
typedef char dyn_work_row_fits[D_F + 3 == DQG_DYN_WORK_ROW && ROT_SIZE <= D_T ? 1 : -1];

/* A joint's motion subspace S_i = (turn u, slide u) applied to a wrench: its effort,
 * without the moment's term if turns is 0 and without the force's if slides is 0. */
DQG_INLINE double effort_by(int turns, int slides, const double *row, v3 n, v3 f)
{
    const v3 u = ld3(row + DQG_DYN_U);
    const double torque = turns ? row[DQG_DYN_TURN] * dot(u, n) : 0.0;
    return slides ? torque + row[DQG_DYN_SLIDE] * dot(u, f) : torque;
}

/* effort_by with every term. */
DQG_INLINE double effort_of(const double *row, v3 n, v3 f)
{
    return effort_by(1, 1, row, n, f);
}

/* f(turns, slides, ...) with the constants that say which of a joint's weights are not 0,
 * so that the terms of a zero weight (a revolute joint's slide) are left out: (1, 0)
 * without a slide, (0, 1) without a turn, else (1, 1). */
#define BY_WEIGHTS(row, f, ...)                                                             \
    ((row)[DQG_DYN_SLIDE] == 0.0  ? f(1, 0, __VA_ARGS__)                                    \
     : (row)[DQG_DYN_TURN] == 0.0 ? f(0, 1, __VA_ARGS__)                                    \
                                  : f(1, 1, __VA_ARGS__))

/* B_i of joint i at q_i (eq. 35-36): its rotation and its translation t_i, as the gravity
 * passes compute them (c, s = cos, sin(turn q_i / 2)). */
DQG_INLINE void joint_placement(const double *row, double qi, rot *R, v3 *t)
{
    const double x = 0.5 * (row[DQG_DYN_TURN] * qi);
    double s, c;
    struct dqg_motion mo;
    if (x == 0.0) { /* a joint that does not turn, or at 0: what the polynomials give */
        s = x;
        c = 1.0;
    } else if (fabs(x) < DQG_SINCOS_RANGE) {
        sincos_reduced(x, &s, &c);
    } else {
        s = sin(x);
        c = cos(x);
    }
    mo = dqg_motion_at(1, c, s, row[DQG_DYN_SLIDE], qi);
    *R = rot_of(dqg_rotation_at(dqg_load4(row + DQG_DYN_RN, 1), dqg_load4(row + DQG_DYN_RNU, 1), mo));
    *t = dqg_translation_at(ld3(row + DQG_DYN_TN), ld3(row + DQG_DYN_RU), mo);
}

/* A wrench (n, f) of O_i moved into its parent by B_i: f' = R f, n' = R n + t x f'. */
DQG_INLINE void wrench_up(rot R, v3 t, v3 *n, v3 *f)
{
    const v3 fp = rot_up(R, *f);
    *n = add(rot_up(R, *n), cross(t, fp));
    *f = fp;
}

/* How many of count values are NaN or infinite. */
static ptrdiff_t count_bad(const double *x, ptrdiff_t count)
{
    ptrdiff_t bad = 0, i;
    for (i = 0; i < count; ++i)
        bad += !isfinite(x[i]);
    return bad;
}

/* Whether a row's axis kind is 3, or k in {0, 1, 2} with u = e_k exactly. */
static int axis_kind_fits(const double *row)
{
    const double kind = row[DQG_DYN_KIND];
    int k;
    if (kind == 3.0)
        return 1;
    if (!(kind == 0.0 || kind == 1.0 || kind == 2.0))
        return 0;
    for (k = 0; k < 3; ++k)
        if (row[DQG_DYN_U + k] != (k == (int)kind ? 1.0 : 0.0))
            return 0;
    return 1;
}

/* Whether a row's neutral rotation is marked as turning (1), or not (0) and is the
 * identity: r_N = (+-1, 0, 0, 0) and R(r_N) = E exactly. */
static int neutral_fits(const double *row)
{
    const double *rn = row + DQG_DYN_RN, *m = row + DQG_DYN_RNM;
    int k;
    if (row[DQG_DYN_NTURNS] == 1.0)
        return 1;
    if (row[DQG_DYN_NTURNS] != 0.0 || fabs(rn[0]) != 1.0 || rn[1] != 0.0 || rn[2] != 0.0 ||
        rn[3] != 0.0)
        return 0;
    for (k = 0; k < 9; ++k)
        if (m[k] != (k % 4 == 0 ? 1.0 : 0.0))
            return 0;
    return 1;
}

ptrdiff_t dqg_dyn_plan_check(const double *plan, ptrdiff_t n, const double *links,
                             ptrdiff_t n_links)
{
    ptrdiff_t i;
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        if (!dqg_joint_row_fits(i, row[DQG_DYN_PARENT], row[DQG_DYN_TURN], row[DQG_DYN_SLIDE]))
            return i;
        if (!(axis_kind_fits(row) && neutral_fits(row)))
            return i;
    }
    if (n > INT32_MAX)
        return n;
    for (i = 0; links != NULL && i < n_links; ++i) {
        const double j = links[i * DQG_LINK_COLUMNS + DQG_LINK_JOINT];
        if (!(j >= -1.0 && j < (double)n && j == floor(j)))
            return n_links + 1 + i;
    }
    return -1;
}

/* ------------------------------------------------------------------------------------ */
/* Recursive Newton-Euler                                                                */
/* ------------------------------------------------------------------------------------ */

/*
 * A joint's scratch is read and written through a pointer w and a stride S between its
 * columns, as the gravity passes' steps do (steps.h): S = 1 for one configuration, S =
 * DQG_DYN_LANES for lane b of DQG_DYN_LANES configurations side by side (w pointing at lane b of
 * the joint's block). Inlined with a constant S, each step compiles to what a copy written
 * for that layout would, and the loops over the lanes vectorise across them. The base has
 * a block of its own after the joints' (row n): at rest, with derivative (0, -g0), so that
 * a root joint reads its parent as any other joint does. Single and interleaved
 * configurations run the same operations in the same order: their results agree bit for
 * bit.
 */

DQG_INLINE v3 lds(const double *p, ptrdiff_t S)
{
    v3 a;
    a.x = p[0];
    a.y = p[S];
    a.z = p[2 * S];
    return a;
}

DQG_INLINE void sts(double *p, ptrdiff_t S, v3 a)
{
    p[0] = a.x;
    p[S] = a.y;
    p[2 * S] = a.z;
}

/* The base's block of a scratch of stride S: at rest, derivative (0, -g0). */
DQG_INLINE void base_block(double *w, ptrdiff_t S, v3 g0)
{
    const v3 zero = {0.0, 0.0, 0.0};
    sts(w + D_W * S, S, zero);
    sts(w + D_V * S, S, zero);
    sts(w + D_AW * S, S, zero);
    sts(w + D_AV * S, S, scale(-1.0, g0));
}

/*
 * B_i's rotation R_i = R(r_N) R_J(turn q_i) applied to the six vectors a joint moves. For
 * an axis along e_k (axis kind k < 3, the plan's sign folded into the weights) R_J turns
 * only components i, j = k + 1, k + 2 (mod 3), by c, s = cos, sin(turn q_i), got from the
 * half angle's as c_h^2 - s_h^2, 2 s_h c_h: 6 operations a vector instead of 15, none for
 * a joint that does not turn; R(r_N) (the plan's 3x3 matrix) is left out where it is the
 * identity (e = 0, most joints of most URDFs). Kind 3, any other axis, expands R_i from
 * r_i = c_h r_N + s_h (r_N u) (eq. 35-36) as before. The scratch's rotation columns hold
 * (c, s) for kinds 0-2, R_i for kind 3. The products by the zeros of u are left out of
 * the joint's own terms too.
 */

DQG_INLINE double comp(v3 a, int k)
{
    return k == 0 ? a.x : k == 1 ? a.y : a.z;
}

DQG_INLINE v3 with_comp(v3 a, int k, double x)
{
    if (k == 0)
        a.x = x;
    else if (k == 1)
        a.y = x;
    else
        a.z = x;
    return a;
}

/* R_J a (up) or R_J^T a (down, sign -1) for the axis e_k. */
DQG_INLINE v3 axis_turn(int k, double c, double s, v3 a)
{
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    const double ai = comp(a, i), aj = comp(a, j);
    return with_comp(with_comp(a, i, c * ai - s * aj), j, s * ai + c * aj);
}

/* M a and M^T a for a 3x3 matrix m, row major. */
DQG_INLINE v3 mat_times(const double *m, v3 a)
{
    return mat_apply(m, 3, 1, a);
}

DQG_INLINE v3 mat_t_times(const double *m, v3 a)
{
    return mat_apply(m, 1, 3, a);
}

/* A joint's rotation as the steps use it: R_i for kind 3, else c, s of the full angle. */
typedef struct {
    rot R;
    double c, s;
} jrot;

/* R_i^T a: from the parent into O_i. */
DQG_INLINE v3 jrot_down(int turns, int k, int e, const double *row, const jrot *J, v3 a)
{
    if (k == 3)
        return rot_down(J->R, a);
    if (e)
        a = mat_t_times(row + DQG_DYN_RNM, a);
    return turns ? axis_turn(k, J->c, -J->s, a) : a;
}

/* R_i a: from O_i into the parent. */
DQG_INLINE v3 jrot_up(int turns, int k, int e, const double *row, const jrot *J, v3 a)
{
    if (k == 3)
        return rot_up(J->R, a);
    if (turns)
        a = axis_turn(k, J->c, J->s, a);
    return e ? mat_times(row + DQG_DYN_RNM, a) : a;
}

/* acc + x u, and acc + w x (x u), for u = e_k (k < 3) or the row's u. */
DQG_INLINE v3 add_along(int k, const double *row, v3 acc, double x)
{
    if (k == 3)
        return add(acc, scale(x, ld3(row + DQG_DYN_U)));
    return with_comp(acc, k, comp(acc, k) + x);
}

DQG_INLINE v3 add_cross_along(int k, const double *row, v3 acc, v3 w, double x)
{
    if (k == 3)
        return add(acc, cross(w, scale(x, ld3(row + DQG_DYN_U))));
    {
        /* w x e_k = w_j e_i - w_i e_j for (i, j, k) cyclic */
        const int i = (k + 1) % 3, j = (k + 2) % 3;
        acc = with_comp(acc, i, comp(acc, i) + x * comp(w, j));
        return with_comp(acc, j, comp(acc, j) - x * comp(w, i));
    }
}

/* Root to leaves, joint i (weights flags turns, slides; axis kind k; e whether r_N turns)
 * at q_i, qd_i, qdd_i with c, s = cos, sin(turn q_i / 2): B_i, the twist (w, v) and its
 * derivative (aw, av) in O_i from the parent's block p, and the body's wrench
 * F_i = I_i a_i + v_i x* I_i v_i, into the joint's block w (stride S). */
DQG_INLINE void rnea_down(int turns, int slides, int k, int e, const double *row, double qi,
                          double qdi, double qddi, double c, double s, const double *p,
                          double *w, ptrdiff_t S)
{
    const double turn = row[DQG_DYN_TURN], slide = row[DQG_DYN_SLIDE];
    const double ch = turns ? c : 1.0, sh = turns ? s : 0.0;
    const struct dqg_motion mo = dqg_motion_at(slides, ch, sh, slide, qi);
    const v3 t = slides ? dqg_translation_at(ld3(row + DQG_DYN_TN), ld3(row + DQG_DYN_RU), mo)
                        : ld3(row + DQG_DYN_TN); /* t_N + 0 R(r_N) u */
    const v3 wp = lds(p + D_W * S, S), vp = lds(p + D_V * S, S);
    const v3 awp = lds(p + D_AW * S, S), avp = lds(p + D_AV * S, S);
    jrot J;
    v3 wi, vi, awi, avi;
    if (k == 3) {
        J.R = rot_of(dqg_rotation_at(dqg_load4(row + DQG_DYN_RN, 1),
                                     dqg_load4(row + DQG_DYN_RNU, 1), mo));
        rot_stores(w + D_ROT * S, S, J.R);
    } else {
        J.c = ch * ch - sh * sh;
        J.s = 2.0 * (sh * ch);
        w[D_ROT * S] = J.c;
        w[(D_ROT + 1) * S] = J.s;
    }
    if (slides) /* else t_i = t_N, which rnea_up reads from the plan */
        sts(w + D_T * S, S, t);
    /* the parent's twist and derivative, moved into O_i by B_i */
    wi = jrot_down(turns, k, e, row, &J, wp);
    vi = jrot_down(turns, k, e, row, &J, add(vp, cross(wp, t)));
    awi = jrot_down(turns, k, e, row, &J, awp);
    avi = jrot_down(turns, k, e, row, &J, add(avp, cross(awp, t)));
    /* plus the joint's: S qdd + (w, v) x S qd, and S qd */
    if (turns) {
        awi = add_along(k, row, add_cross_along(k, row, awi, wi, turn * qdi), turn * qddi);
        avi = add_cross_along(k, row, avi, vi, turn * qdi);
    }
    if (slides)
        avi = add_along(k, row, add_cross_along(k, row, avi, wi, slide * qdi), slide * qddi);
    if (turns)
        wi = add_along(k, row, wi, turn * qdi);
    if (slides)
        vi = add_along(k, row, vi, slide * qdi);
    sts(w + D_W * S, S, wi);
    sts(w + D_V * S, S, vi);
    sts(w + D_AW * S, S, awi);
    sts(w + D_AV * S, S, avi);
    {
        /* I a + v x* I v for the body's (m, h = m c, I_o), written with the acceleration
         * of O_i's origin a_o = av + w x v (102 operations instead of 120):
         * f = m a_o + aw x h + w x (w x h), n = I_o aw + w x (I_o w) + h x a_o */
        const double m = row[DQG_DYN_BODY];
        const v3 h = ld3(row + DQG_DYN_BODY + 1);
        const double *in = row + DQG_DYN_INERTIA;
        const v3 ao = add(avi, cross(wi, vi));
        sts(w + D_N * S, S,
            add(add(inertia_times(in, awi), cross(wi, inertia_times(in, wi))), cross(h, ao)));
        sts(w + D_F * S, S, add(add(scale(m, ao), cross(awi, h)), cross(wi, cross(wi, h))));
    }
}

/* Leaves to root, joint i: its effort S_i . F_i + armature_i qdd_i from its finished
 * wrench in the block w (stride S). */
DQG_INLINE double rnea_effort(int turns, int slides, int k, int e, const double *row,
                              double qddi, const double *w, ptrdiff_t S)
{
    const v3 nv = lds(w + D_N * S, S), fv = lds(w + D_F * S, S);
    (void)e;
    if (k == 3)
        return effort_by(turns, slides, row, nv, fv) + row[DQG_DYN_ARMATURE] * qddi;
    {
        const double torque = turns ? row[DQG_DYN_TURN] * comp(nv, k) : 0.0;
        const double effort = slides ? torque + row[DQG_DYN_SLIDE] * comp(fv, k) : torque;
        return effort + row[DQG_DYN_ARMATURE] * qddi;
    }
}

/* Leaves to root, joint i: F_parent += B_i F_i, from the block w into the parent's p:
 * f' = R_i f, n' = R_i n + t_i x f'. */
DQG_INLINE void rnea_up(int turns, int slides, int k, int e, const double *row, const double *w,
                        double *p, ptrdiff_t S)
{
    const v3 t = slides ? lds(w + D_T * S, S) : ld3(row + DQG_DYN_TN);
    jrot J;
    v3 nv, fv;
    if (k == 3) {
        J.R = rot_loads(w + D_ROT * S, S);
    } else {
        J.c = w[D_ROT * S];
        J.s = w[(D_ROT + 1) * S];
    }
    fv = jrot_up(turns, k, e, row, &J, lds(w + D_F * S, S));
    nv = add(jrot_up(turns, k, e, row, &J, lds(w + D_N * S, S)), cross(t, fv));
    sts(p + D_N * S, S, add(lds(p + D_N * S, S), nv));
    sts(p + D_F * S, S, add(lds(p + D_F * S, S), fv));
}

/* f(turns, slides, k, e, ...) with the row's weights flags (BY_WEIGHTS), its axis kind k
 * and whether its neutral rotation turns (e), all as constants: 24 versions of each step
 * (kind 3 ignores e). Leaving R(r_N) out where it is the identity changes no value
 * (1 x + 0 y + 0 z is x). Measured from Python, one configuration's SSE2 code ran no
 * faster with these versions than with the axis kinds' alone (their code cost the
 * processor's caches between calls what the products they leave out saved); its AVX
 * versions run Talos a sixth faster with them, UR5 and Panda the same. */
#define BY_TURNS_OF(row, f, k, ...)                                                         \
    ((row)[DQG_DYN_NTURNS] != 0.0 ? BY_WEIGHTS(row, f, k, 1, __VA_ARGS__)                  \
                                  : BY_WEIGHTS(row, f, k, 0, __VA_ARGS__))
#define BY_JOINT(row, f, ...)                                                               \
    ((row)[DQG_DYN_KIND] == 0.0   ? BY_TURNS_OF(row, f, 0, __VA_ARGS__)                     \
     : (row)[DQG_DYN_KIND] == 1.0 ? BY_TURNS_OF(row, f, 1, __VA_ARGS__)                     \
     : (row)[DQG_DYN_KIND] == 2.0 ? BY_TURNS_OF(row, f, 2, __VA_ARGS__)                     \
                                  : BY_TURNS_OF(row, f, 3, __VA_ARGS__))

/* Several versions of Newton-Euler, one configuration and the lanes, chosen when the module
 * loads (as passes.c's lanes: an ifunc resolver with GCC or Clang on x86-64 glibc Linux):
 * the AVX versions' three-operand instructions leave out the copies between registers
 * that SSE2's two take, with the same operations and results. */
#if defined(__x86_64__) && defined(__linux__) && defined(__GLIBC__) && defined(__GNUC__)
#if defined(__has_attribute)
#if __has_attribute(target_clones)
#define DYN_TARGETS __attribute__((target_clones("avx512f", "avx2", "default")))
#endif
#endif
#endif
#ifndef DYN_TARGETS
#define DYN_TARGETS
#endif

/* Root to leaves over every joint of one configuration (rnea_down); the base's block is
 * row n of work, cos and sin of turn q_i / 2 the 2 DYN_SINCOS_BLOCK doubles after it,
 * computed a block of joints at a time ahead of their steps (independent of one another,
 * the polynomials of several joints overlap), as the lanes compute them. */
DQG_INLINE void all_down(const double *plan, ptrdiff_t n, v3 g0, const double *q,
                         const double *qd, const double *qdd, double *work)
{
    double *const base = work + n * DQG_DYN_WORK_ROW;
    double *const cv = base + DQG_DYN_WORK_ROW;
    double *const sv = cv + DYN_SINCOS_BLOCK;
    ptrdiff_t start, i;
    base_block(base, 1, g0);
    for (start = 0; start < n; start += DYN_SINCOS_BLOCK) {
        const ptrdiff_t count = n - start < DYN_SINCOS_BLOCK ? n - start : DYN_SINCOS_BLOCK;
        dqg_sincos_block(q + start, plan + start * DQG_DYN_COLUMNS + DQG_DYN_TURN,
                         DQG_DYN_COLUMNS, count, 0.5, cv, sv);
        for (i = start; i < start + count; ++i) {
            const double *row = plan + i * DQG_DYN_COLUMNS;
            const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
            BY_JOINT(row, rnea_down, row, q[i], qd[i], qdd[i], cv[i - start], sv[i - start],
                    p < 0 ? base : work + p * DQG_DYN_WORK_ROW, work + i * DQG_DYN_WORK_ROW, 1);
        }
    }
}

/* How many of count values are NaN or infinite, in a loop that vectorises: x * 0 is 0 for
 * a finite x and NaN otherwise; the exact count only when some is. */
static ptrdiff_t count_bad_fast(const double *x, ptrdiff_t count)
{
    double sum = 0.0;
    ptrdiff_t i;
    for (i = 0; i < count; ++i)
        sum += x[i] * 0.0;
    return sum == 0.0 ? 0 : count_bad(x, count);
}

DYN_TARGETS
static ptrdiff_t rnea_one(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                          const double *qd, const double *qdd, double *out, double *work)
{
    const ptrdiff_t bad = count_bad_fast(q, n) + count_bad_fast(qd, n) + count_bad_fast(qdd, n);
    ptrdiff_t i;
    all_down(plan, n, ld3(g0), q, qd, qdd, work);
    /* Leaves to root: F_i is complete once every child (index > i) is in; its effort,
     * then F_parent += B_i F_i. qdd_i is read before out_i is written (out may be qdd). */
    for (i = n - 1; i >= 0; --i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        double *w = work + i * DQG_DYN_WORK_ROW;
        const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
        out[i] = BY_JOINT(row, rnea_effort, row, qdd[i], w, 1);
        if (p >= 0)
            BY_JOINT(row, rnea_up, row, w, work + p * DQG_DYN_WORK_ROW, 1);
    }
    return bad + count_bad_fast(out, n);
}

ptrdiff_t dqg_rnea(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                   const double *qd, const double *qdd, double *out, double *work)
{
    return rnea_one(plan, n, g0, q, qd, qdd, out, work);
}

/* ------------------------------------------------------------------------------------ */
/* Recursive Newton-Euler, DQG_DYN_LANES configurations side by side                         */
/* ------------------------------------------------------------------------------------ */

#define LN DQG_DYN_LANES

size_t dqg_rnea_lanes_work_size(ptrdiff_t n)
{
    return ((size_t)(n + 1) * DQG_DYN_WORK_ROW + 4 * (size_t)n + 2) * LN;
}

/* The steps for one joint in every lane: loops over the lanes inside functions whose
 * pointers are restrict, so that the compiler knows the lanes independent. */
DQG_INLINE void lanes_down(int turns, int slides, int k, int e, const double *restrict row,
                           const double *restrict qv, const double *restrict qdv,
                           const double *restrict qddv, const double *restrict cv,
                           const double *restrict sv, const double *restrict p,
                           double *restrict w)
{
    int b;
    for (b = 0; b < LN; ++b)
        rnea_down(turns, slides, k, e, row, qv[b], qdv[b], qddv[b], cv[b], sv[b], p + b, w + b,
                  LN);
}

DQG_INLINE void lanes_effort(int turns, int slides, int k, int e, const double *restrict row,
                             const double *restrict qddv, const double *restrict w,
                             double *restrict ev)
{
    int b;
    for (b = 0; b < LN; ++b)
        ev[b] = rnea_effort(turns, slides, k, e, row, qddv[b], w + b, LN);
}

DQG_INLINE void lanes_up(int turns, int slides, int k, int e, const double *restrict row,
                         const double *restrict w, double *restrict p)
{
    int b;
    for (b = 0; b < LN; ++b)
        rnea_up(turns, slides, k, e, row, w + b, p + b, LN);
}

/* cos and sin of turn q / 2 for every lane (qv) into cv, sv, as dqg_sincos_block computes
 * them (the polynomials, then the C library's for a far angle, NaN or infinity), with the
 * test for a far angle vectorised with the polynomials and the C library's loop run only
 * when some lane needs it (the inputs' NaN are counted elsewhere). */
DQG_INLINE void lanes_sincos(const double *restrict qv, double turn, double *restrict cv,
                             double *restrict sv)
{
    int64_t far = 0;
    int b;
    for (b = 0; b < LN; ++b) {
        const double x = 0.5 * (turn * qv[b]);
        sincos_reduced(x, &sv[b], &cv[b]);
        far |= (int64_t)!(fabs(x) < DQG_SINCOS_RANGE);
    }
    if (far) {
        for (b = 0; b < LN; ++b) {
            const double x = 0.5 * (turn * qv[b]);
            if (!(fabs(x) < DQG_SINCOS_RANGE)) {
                sv[b] = sin(x);
                cv[b] = cos(x);
            }
        }
    }
}

/* Rows x (LN, n) transposed into xt (n, LN); returns their NaN/inf count, plus with
 * limits lower, upper (n,) (NULL: none) how many lie outside them, counted as they go by. */
DQG_INLINE ptrdiff_t lanes_in(const double *restrict x, ptrdiff_t n, double *restrict xt,
                              const double *restrict lower, const double *restrict upper)
{
    ptrdiff_t bad = dqg_lanes_transpose(x, n, xt, LN), i;
    int b;
    if (lower != NULL) {
        int64_t outside = 0;
        for (b = 0; b < LN; ++b)
            for (i = 0; i < n; ++i)
                outside += (int64_t)(x[b * n + i] < lower[i]) | (int64_t)(x[b * n + i] > upper[i]);
        bad += (ptrdiff_t)outside;
    }
    return bad;
}

/* q, qd, qdd, out (LN, n), out possibly any of the inputs (they are copied in first);
 * with limits lower, upper (NULL: none), positions outside them count as bad. */
DYN_TARGETS
static ptrdiff_t rnea_lanes(const double *restrict plan, ptrdiff_t n, const double *restrict g0,
                            const double *q, const double *qd, const double *qdd, double *out,
                            double *restrict work, const double *lower, const double *upper)
{
    double *const base = work + n * DQG_DYN_WORK_ROW * LN;
    double *const qt = base + DQG_DYN_WORK_ROW * LN;
    double *const qdt = qt + n * LN;
    double *const qddt = qdt + n * LN;
    double *const et = qddt + n * LN;
    double *const cv = et + n * LN;
    double *const sv = cv + LN;
    ptrdiff_t bad = lanes_in(q, n, qt, lower, upper) + lanes_in(qd, n, qdt, NULL, NULL) +
                    lanes_in(qdd, n, qddt, NULL, NULL);
    ptrdiff_t i;
    int b;
    for (b = 0; b < LN; ++b)
        base_block(base + b, LN, ld3(g0));
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
        if (row[DQG_DYN_TURN] != 0.0)
            lanes_sincos(qt + i * LN, row[DQG_DYN_TURN], cv, sv);
        BY_JOINT(row, lanes_down, row, qt + i * LN, qdt + i * LN, qddt + i * LN, cv, sv,
                 p < 0 ? base : work + p * DQG_DYN_WORK_ROW * LN,
                 work + i * DQG_DYN_WORK_ROW * LN);
    }
    for (i = n - 1; i >= 0; --i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
        const double *w = work + i * DQG_DYN_WORK_ROW * LN;
        BY_JOINT(row, lanes_effort, row, qddt + i * LN, w, et + i * LN);
        if (p >= 0)
            BY_JOINT(row, lanes_up, row, w, work + p * DQG_DYN_WORK_ROW * LN);
    }
    for (b = 0; b < LN; ++b)
        for (i = 0; i < n; ++i)
            out[b * n + i] = et[i * LN + b];
    return bad + count_bad_fast(et, n * LN);
}

ptrdiff_t dqg_rnea_lanes(const double *plan, ptrdiff_t n, const double *g0, const double *q,
                         const double *qd, const double *qdd, double *out, double *work)
{
    return rnea_lanes(plan, n, g0, q, qd, qdd, out, work, NULL, NULL);
}

/* ------------------------------------------------------------------------------------ */
/* Mass matrix: composite rigid bodies                                                   */
/* ------------------------------------------------------------------------------------ */

/* A body (m, h, I: 10 doubles, I about the origin of O_i) moved by B_i = (R, t) into the
 * parent and added to the parent's composite c: m' = m, h' = R h + m t (the centroid's
 * move, eq. 24), I' = R I R^T - (t a^T + a t^T) + 2 (a . t) E + m (|t|^2 E - t t^T) with
 * a = R h (the parallel-axis theorem for a body whose centre is not at its origin). */
DQG_INLINE void body_up(rot R, v3 t, const double *b, double *c)
{
    const double m = b[0];
    const v3 a = rot_up(R, ld3(b + 1));
    const double *in = b + 4;
    v3 c0, c1, c2, r0, r1, r2;
    double at, tt;
    /* R I R^T, column by column of I R^T: (I R^T)_k = I (row k of R) */
    {
        v3 e;
        e.x = 1.0;
        e.y = 0.0;
        e.z = 0.0;
        c0 = rot_up(R, inertia_times(in, rot_down(R, e))); /* R I R^T e_x */
        e.x = 0.0;
        e.y = 1.0;
        c1 = rot_up(R, inertia_times(in, rot_down(R, e)));
        e.y = 0.0;
        e.z = 1.0;
        c2 = rot_up(R, inertia_times(in, rot_down(R, e)));
    }
    at = dot(a, t);
    tt = dot(t, t);
    r0 = c0;
    r1 = c1;
    r2 = c2;
    c[0] += m;
    c[1] += a.x + m * t.x;
    c[2] += a.y + m * t.y;
    c[3] += a.z + m * t.z;
    c[4] += r0.x - 2.0 * t.x * a.x + 2.0 * at + m * (tt - t.x * t.x);        /* ixx */
    c[5] += r1.x - (t.x * a.y + a.x * t.y) - m * t.x * t.y;                  /* ixy */
    c[6] += r2.x - (t.x * a.z + a.x * t.z) - m * t.x * t.z;                  /* ixz */
    c[7] += r1.y - 2.0 * t.y * a.y + 2.0 * at + m * (tt - t.y * t.y);        /* iyy */
    c[8] += r2.y - (t.y * a.z + a.y * t.z) - m * t.y * t.z;                  /* iyz */
    c[9] += r2.z - 2.0 * t.z * a.z + 2.0 * at + m * (tt - t.z * t.z);        /* izz */
}

/* B_i of every joint into its scratch (rotation, t_i), and the composite body of the
 * subtree of i (m, h, I about O_i's origin) leaves to root: C_parent += B_i C_i B_i^{-*}. */
static void crba_composites(const double *plan, ptrdiff_t n, const double *q, double *work)
{
    ptrdiff_t i;
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        double *w = work + i * DQG_DYN_WORK_ROW;
        rot R;
        v3 t;
        joint_placement(row, q[i], &R, &t);
        rot_store(w + D_ROT, R);
        st3(w + D_T, t);
        memcpy(w + D_BODY, row + DQG_DYN_BODY, 4 * sizeof(double));
        memcpy(w + D_BODY + 4, row + DQG_DYN_INERTIA, 6 * sizeof(double));
    }
    /* Leaves to root: the composite of i is complete once its children are in */
    for (i = n - 1; i >= 0; --i) {
        const ptrdiff_t p = (ptrdiff_t)plan[i * DQG_DYN_COLUMNS + DQG_DYN_PARENT];
        const double *w = work + i * DQG_DYN_WORK_ROW;
        if (p >= 0)
            body_up(rot_load(w + D_ROT), ld3(w + D_T), w + D_BODY,
                    work + p * DQG_DYN_WORK_ROW + D_BODY);
    }
}

/* The wrench I^c_i S_i of joint i's composite c in O_i, S_i = (turn u, slide u). */
DQG_INLINE void composite_wrench(const double *row, const double *c, v3 *nv, v3 *fv)
{
    const v3 u = ld3(row + DQG_DYN_U);
    const v3 sw = scale(row[DQG_DYN_TURN], u), sv = scale(row[DQG_DYN_SLIDE], u);
    const v3 h = ld3(c + 1);
    *nv = add(inertia_times(c + 4, sw), cross(h, sv));
    *fv = sub(scale(c[0], sv), cross(h, sw));
}

/* Column by column: each column's wrench moved up frame by frame to the root, its effort
 * at every joint on the way (some 40 operations an entry; the faster for short robots). */
static void crba_by_columns(const double *plan, ptrdiff_t n, double *out, const double *work)
{
    ptrdiff_t i, j;
    memset(out, 0, (size_t)n * (size_t)n * sizeof(double));
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        v3 nv, fv;
        composite_wrench(row, work + i * DQG_DYN_WORK_ROW + D_BODY, &nv, &fv);
        out[i * n + i] = effort_of(row, nv, fv) + row[DQG_DYN_ARMATURE];
        for (j = i;;) {
            const double *w = work + j * DQG_DYN_WORK_ROW;
            const ptrdiff_t p = (ptrdiff_t)plan[j * DQG_DYN_COLUMNS + DQG_DYN_PARENT];
            double e;
            if (p < 0)
                break;
            wrench_up(rot_load(w + D_ROT), ld3(w + D_T), &nv, &fv);
            e = effort_of(plan + p * DQG_DYN_COLUMNS, nv, fv);
            out[p * n + i] = e;
            out[i * n + p] = e;
            j = p;
        }
    }
}

#if defined(DQG_DYN_SANDWICH)
/* The rotation of a then b: the quaternion product a b. */
DQG_INLINE rot rot_then(rot a, rot b)
{
    rot c;
    c.w = a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z;
    c.x = a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y;
    c.y = a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x;
    c.z = a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w;
    return c;
}
#else
/* The rotation of a then b: the matrix product A B. */
DQG_INLINE rot rot_then(rot a, rot b)
{
    rot c;
    int r, k;
    for (r = 0; r < 3; ++r)
        for (k = 0; k < 3; ++k)
            c.m[3 * r + k] = a.m[3 * r] * b.m[k] + a.m[3 * r + 1] * b.m[3 + k] +
                             a.m[3 * r + 2] * b.m[6 + k];
    return c;
}
#endif

/* Root to leaves, once the composites are complete: the joint's placement base_from_joint
 * X_i = X_parent B_i replaces B_i in its scratch, and S_i and F_i = I^c_i S_i go into the
 * base frame as 6 arrays of n each (sf: S_i's (w, v), then F_i's (n, f)): the twist as
 * (R w, R v + t x R w), the wrench as wrench_up does. The scratch's column D_RUN holds the
 * first joint of the unbroken run of parent(k) = k - 1 that ends at i. */
static void crba_into_base(const double *plan, ptrdiff_t n, double *work, double *sf)
{
    ptrdiff_t i;
    for (i = 0; i < n; ++i) {
        const double *row = plan + i * DQG_DYN_COLUMNS;
        const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
        double *w = work + i * DQG_DYN_WORK_ROW;
        rot R = rot_load(w + D_ROT);
        v3 t = ld3(w + D_T), nv, fv, sw, sv;
        const v3 u = ld3(row + DQG_DYN_U);
        if (p >= 0) {
            const double *wp = work + p * DQG_DYN_WORK_ROW;
            const rot Rp = rot_load(wp + D_ROT);
            t = add(ld3(wp + D_T), rot_up(Rp, t));
            R = rot_then(Rp, R);
            rot_store(w + D_ROT, R);
            st3(w + D_T, t);
        }
        w[D_RUN] = p >= 0 && p == i - 1 ? work[p * DQG_DYN_WORK_ROW + D_RUN] : (double)i;
        composite_wrench(row, w + D_BODY, &nv, &fv);
        wrench_up(R, t, &nv, &fv);
        sw = rot_up(R, scale(row[DQG_DYN_TURN], u));
        sv = add(rot_up(R, scale(row[DQG_DYN_SLIDE], u)), cross(t, sw));
        sf[i] = sw.x;
        sf[n + i] = sw.y;
        sf[2 * n + i] = sw.z;
        sf[3 * n + i] = sv.x;
        sf[4 * n + i] = sv.y;
        sf[5 * n + i] = sv.z;
        sf[6 * n + i] = nv.x;
        sf[7 * n + i] = nv.y;
        sf[8 * n + i] = nv.z;
        sf[9 * n + i] = fv.x;
        sf[10 * n + i] = fv.y;
        sf[11 * n + i] = fv.z;
    }
}

/* Tiles of the lower triangle copied into the upper. */
#define CRBA_TILE 32

/* M_ij = S_i . F_j in the base frame for i an ancestor of j (or j), else 0: row j's columns
 * 0..j, the ancestors' runs a contiguous loop of 6 multiply-adds an entry that the
 * compiler vectorises, the gaps between runs zeros; then the upper triangle copied from
 * the lower, tile by tile. */
DYN_TARGETS
static void crba_rows(const double *plan, ptrdiff_t n, double *out, const double *work,
                      const double *sf)
{
    const double *s0 = sf, *s1 = sf + n, *s2 = sf + 2 * n;
    const double *s3 = sf + 3 * n, *s4 = sf + 4 * n, *s5 = sf + 5 * n;
    ptrdiff_t j, k, jb, kb;
    for (j = 0; j < n; ++j) {
        const double f0 = sf[6 * n + j], f1 = sf[7 * n + j], f2 = sf[8 * n + j];
        const double f3 = sf[9 * n + j], f4 = sf[10 * n + j], f5 = sf[11 * n + j];
        double *mrow = out + j * n;
        ptrdiff_t i = j;
        for (;;) {
            const ptrdiff_t a = (ptrdiff_t)work[i * DQG_DYN_WORK_ROW + D_RUN];
            const ptrdiff_t top = (ptrdiff_t)plan[a * DQG_DYN_COLUMNS + DQG_DYN_PARENT];
            for (k = a; k <= i; ++k)
                mrow[k] = s0[k] * f0 + s1[k] * f1 + s2[k] * f2 + s3[k] * f3 + s4[k] * f4 +
                          s5[k] * f5;
            for (k = top + 1; k < a; ++k)
                mrow[k] = 0.0;
            if (top < 0)
                break;
            i = top;
        }
        mrow[j] += plan[j * DQG_DYN_COLUMNS + DQG_DYN_ARMATURE];
    }
    for (jb = 0; jb < n; jb += CRBA_TILE)
        for (kb = 0; kb <= jb; kb += CRBA_TILE) {
            const ptrdiff_t jend = jb + CRBA_TILE < n ? jb + CRBA_TILE : n;
            for (j = jb; j < jend; ++j) {
                const ptrdiff_t kend = kb + CRBA_TILE < j ? kb + CRBA_TILE : j;
                for (k = kb; k < kend; ++k)
                    out[k * n + j] = out[j * n + k];
            }
        }
}

/* Whether every S_i . F_j is finite, from the S's and F's in the base frame alone:
 * max |S| max |F| <= DBL_MAX / 8 bounds each of the 6 terms, the sum and its rounding (NaN
 * fails the test). The n^2 entries' own test is a sum that does not vectorise, a third of
 * the time of a 1,000-joint chain's matrix. */
static int crba_bounded(ptrdiff_t n, const double *sf)
{
    double ms = 0.0, mf = 0.0;
    ptrdiff_t i;
    for (i = 0; i < 6 * n; ++i) {
        const double a = fabs(sf[i]), b = fabs(sf[6 * n + i]);
        ms = a > ms || a != a ? a : ms;
        mf = b > mf || b != b ? b : mf;
    }
    return ms <= 1e300 && mf <= 1e300 && ms * mf <= DBL_MAX / 8.0;
}

/* How many of the diagonal's entries (which add the armatures) are NaN or infinite. */
static ptrdiff_t count_bad_diagonal(const double *out, ptrdiff_t n)
{
    ptrdiff_t bad = 0, i;
    for (i = 0; i < n; ++i)
        bad += !isfinite(out[i * n + i]);
    return bad;
}

ptrdiff_t dqg_crba(const double *plan, ptrdiff_t n, const double *q, double *out,
                   double *work)
{
    const ptrdiff_t bad = count_bad(q, n);
    crba_composites(plan, n, q, work);
    if (n < DQG_DYN_CRBA_BASE_JOINTS) {
        crba_by_columns(plan, n, out, work);
    } else {
        double *sf = work + n * DQG_DYN_WORK_ROW;
        crba_into_base(plan, n, work, sf);
        crba_rows(plan, n, out, work, sf);
        if (crba_bounded(n, sf)) /* no entry off the diagonal overflows: test n, not n^2 */
            return bad + count_bad_diagonal(out, n);
    }
    return bad + count_bad_fast(out, n * n);
}

/* ------------------------------------------------------------------------------------ */
/* Regressor                                                                             */
/* ------------------------------------------------------------------------------------ */

/* The ten wrenches (n, f) in the link frame of a unit of each inertial parameter of a
 * body with twist (w, v) and derivative (aw, av) in that frame: m gives
 * (0, av + w x v); h = e gives (e x (av + w x v), aw x e + w x (w x e)); an inertia entry
 * E gives (E aw + w x (E w), 0). Those are the terms of I a + v x* I v. */
DQG_INLINE void unit_wrenches(v3 w, v3 v, v3 aw, v3 av, v3 *nv, v3 *fv)
{
    static const double units[6][6] = {
        /* (ixx, ixy, ixz, iyy, iyz, izz) of Ixx, Ixy, Iyy, Ixz, Iyz, Izz */
        {1, 0, 0, 0, 0, 0}, {0, 1, 0, 0, 0, 0}, {0, 0, 0, 1, 0, 0},
        {0, 0, 1, 0, 0, 0}, {0, 0, 0, 0, 1, 0}, {0, 0, 0, 0, 0, 1},
    };
    const v3 zero = {0.0, 0.0, 0.0};
    const v3 lin = add(av, cross(w, v));
    int k;
    nv[0] = zero;
    fv[0] = lin;
    for (k = 0; k < 3; ++k) {
        v3 e = zero;
        if (k == 0)
            e.x = 1.0;
        else if (k == 1)
            e.y = 1.0;
        else
            e.z = 1.0;
        nv[1 + k] = cross(e, lin);
        fv[1 + k] = add(cross(aw, e), cross(w, cross(w, e)));
    }
    for (k = 0; k < 6; ++k) {
        nv[4 + k] = add(inertia_times(units[k], aw), cross(w, inertia_times(units[k], w)));
        fv[4 + k] = zero;
    }
}

ptrdiff_t dqg_regressor(const double *plan, ptrdiff_t n, const double *links, ptrdiff_t n_links,
                        const double *g0, const double *q, const double *qd,
                        const double *qdd, double *out, double *work)
{
    const ptrdiff_t bad = count_bad(q, n) + count_bad(qd, n) + count_bad(qdd, n);
    const ptrdiff_t cols = 10 * n_links;
    ptrdiff_t k;
    all_down(plan, n, ld3(g0), q, qd, qdd, work);
    for (k = 0; k < n; ++k) { /* B_i as the steps below read it: R_i, t_i */
        rot R;
        v3 t;
        joint_placement(plan + k * DQG_DYN_COLUMNS, q[k], &R, &t);
        rot_store(work + k * DQG_DYN_WORK_ROW + D_ROT, R);
        st3(work + k * DQG_DYN_WORK_ROW + D_T, t);
    }
    memset(out, 0, (size_t)n * (size_t)cols * sizeof(double));
    for (k = 0; k < n_links; ++k) {
        const double *link = links + k * DQG_LINK_COLUMNS;
        const ptrdiff_t j = (ptrdiff_t)link[DQG_LINK_JOINT];
        const double *w = work + j * DQG_DYN_WORK_ROW;
        v3 nv[10], fv[10], tp, wj, awj;
        rot rp;
        int c;
        if (j < 0) /* a link fixed to the base: no effort */
            continue;
        /* the body's twist and derivative moved into the link frame by the placement */
        rp = rot_of(dqg_load4(link + DQG_LINK_R, 1));
        tp = ld3(link + DQG_LINK_T);
        wj = ld3(w + D_W);
        awj = ld3(w + D_AW);
        unit_wrenches(rot_down(rp, wj), rot_down(rp, add(ld3(w + D_V), cross(wj, tp))),
                      rot_down(rp, awj), rot_down(rp, add(ld3(w + D_AV), cross(awj, tp))), nv,
                      fv);
        for (c = 0; c < 10; ++c) {
            ptrdiff_t i = j;
            wrench_up(rp, tp, &nv[c], &fv[c]); /* into O_j */
            for (;;) {
                const double *row = plan + i * DQG_DYN_COLUMNS;
                const ptrdiff_t p = (ptrdiff_t)row[DQG_DYN_PARENT];
                const double *wi = work + i * DQG_DYN_WORK_ROW;
                out[i * cols + 10 * k + c] = effort_of(row, nv[c], fv[c]);
                if (p < 0)
                    break;
                wrench_up(rot_load(wi + D_ROT), ld3(wi + D_T), &nv[c], &fv[c]);
                i = p;
            }
        }
    }
    return bad + count_bad_fast(out, n * cols);
}

/* ------------------------------------------------------------------------------------ */
/* Batches                                                                               */
/* ------------------------------------------------------------------------------------ */

struct dyn_job {
    enum dqg_dyn_kind kind;
    const double *plan;
    ptrdiff_t n;
    const double *links;
    ptrdiff_t n_links;
    const double *g0;
    const double *q, *qd, *qdd;
    double *out;
    ptrdiff_t out_size;          /* doubles of out a row */
    const double *lower, *upper; /* the joint limits q is tested against, or NULL */
    ptrdiff_t rows, chunk;       /* on several threads: rows taken chunk at a time */
    ptrdiff_t next;              /* the first row no thread has taken (atomic) */
};

/* Atomic fetch-and-add on the job's counter where the compiler has one; elsewhere the
 * threads take fixed blocks (dqg_split_rows's) instead of chunks. */
#if defined(__GNUC__) || defined(__clang__)
#define DYN_CHUNKS 1
#define DYN_TAKE(p, k) __atomic_fetch_add((p), (k), __ATOMIC_RELAXED)
#endif

/* Newton-Euler's rows start .. stop - 1: DQG_DYN_LANES at a time in scratch from the heap,
 * the rest one by one (the same results). */
static ptrdiff_t rnea_block(const struct dyn_job *job, ptrdiff_t start, ptrdiff_t stop,
                            double *work)
{
    const ptrdiff_t n = job->n;
    ptrdiff_t bad = 0, r = start;
    if (n <= DQG_DYN_LANES_MAX_JOINTS && stop - start >= DQG_DYN_LANES) {
        double *lanes = (double *)malloc(dqg_rnea_lanes_work_size(n) * sizeof(double));
        if (lanes == NULL)
            return DQG_NO_MEMORY;
        for (; r + DQG_DYN_LANES <= stop; r += DQG_DYN_LANES)
            bad += rnea_lanes(job->plan, n, job->g0, job->q + r * n, job->qd + r * n,
                              job->qdd + r * n, job->out + r * n, lanes, job->lower,
                              job->upper);
        free(lanes);
    }
    if (job->lower != NULL && r < stop)
        bad += dqg_count_outside(job->q + r * n, stop - r, n, job->lower, job->upper);
    for (; r < stop; ++r)
        bad += dqg_rnea(job->plan, n, job->g0, job->q + r * n, job->qd + r * n,
                        job->qdd + r * n, job->out + r * n, work);
    return bad;
}

static ptrdiff_t dyn_block(const void *arg, ptrdiff_t start, ptrdiff_t stop)
{
    const struct dyn_job *job = (const struct dyn_job *)arg;
    const ptrdiff_t n = job->n;
    double stack[DQG_DYN_WORK_SIZE(DQG_DYN_STACK_JOINTS)];
    double *heap = NULL;
    double *work = stack;
    ptrdiff_t bad = 0, r;
    if (n > DQG_DYN_STACK_JOINTS) {
        heap = (double *)malloc(DQG_DYN_WORK_SIZE(n) * sizeof(double));
        if (heap == NULL)
            return DQG_NO_MEMORY;
        work = heap;
    }
    if (job->lower != NULL && job->kind != DQG_DYN_RNEA) { /* within the limits, or nothing */
        bad = dqg_count_outside(job->q + start * n, stop - start, n, job->lower, job->upper);
        if (bad > 0) {
            free(heap);
            return bad;
        }
    }
    if (job->kind == DQG_DYN_RNEA)
        bad = rnea_block(job, start, stop, work);
    for (r = start; r < stop && job->kind != DQG_DYN_RNEA; ++r) {
        const double *q = job->q + r * n;
        double *out = job->out + r * job->out_size;
        if (job->kind == DQG_DYN_CRBA)
            bad += dqg_crba(job->plan, n, q, out, work);
        else
            bad += dqg_regressor(job->plan, n, job->links, job->n_links, job->g0, q,
                                 job->qd + r * n, job->qdd + r * n, out, work);
    }
    free(heap);
    return bad;
}

#if defined(DYN_CHUNKS)
/* One thread's share of a batch: chunks of rows taken from the job's counter until none
 * is left, so that a thread slowed by other work on its core takes fewer (the rows'
 * results do not depend on which thread computes them). */
static ptrdiff_t dyn_chunks(const void *arg, ptrdiff_t start, ptrdiff_t stop)
{
    struct dyn_job *job = (struct dyn_job *)(uintptr_t)arg; /* the counter is shared */
    ptrdiff_t bad = 0;
    (void)start;
    (void)stop;
    for (;;) {
        const ptrdiff_t first = DYN_TAKE(&job->next, job->chunk);
        ptrdiff_t got;
        if (first >= job->rows)
            return bad;
        got = dyn_block(job, first,
                        job->rows - first < job->chunk ? job->rows : first + job->chunk);
        if (got == DQG_NO_MEMORY)
            return got;
        bad += got;
    }
}
#endif

ptrdiff_t dqg_dynamics_rows(enum dqg_dyn_kind kind, const double *plan, ptrdiff_t n,
                            const double *links, ptrdiff_t n_links, const double *g0,
                            const double *q, const double *qd, const double *qdd, double *out,
                            ptrdiff_t rows, int threads)
{
    return dqg_dynamics_rows_within(kind, plan, n, links, n_links, g0, q, qd, qdd, out, rows,
                                    threads, NULL, NULL);
}

ptrdiff_t dqg_dynamics_rows_within(enum dqg_dyn_kind kind, const double *plan, ptrdiff_t n,
                                   const double *links, ptrdiff_t n_links, const double *g0,
                                   const double *q, const double *qd, const double *qdd,
                                   double *out, ptrdiff_t rows, int threads,
                                   const double *lower, const double *upper)
{
    const ptrdiff_t out_size =
        kind == DQG_DYN_RNEA ? n : kind == DQG_DYN_CRBA ? n * n : 10 * n * n_links;
    struct dyn_job job = {.kind = kind, .plan = plan, .n = n, .links = links,
                          .n_links = n_links, .g0 = g0, .q = q, .qd = qd, .qdd = qdd,
                          .out = out, .out_size = out_size, .lower = lower, .upper = upper};
    double work_per_row;
    if (rows <= 0 || n <= 0) {
        if (rows > 0 && out_size > 0)
            memset(out, 0, (size_t)rows * (size_t)out_size * sizeof(double));
        return 0;
    }
    /* a joint evaluation is a joint of RNEA; the mass matrix and the regressor do more */
    work_per_row = kind == DQG_DYN_RNEA ? (double)n : (double)n + (double)out_size;
    if ((double)rows * work_per_row < DQG_DYN_PARALLEL_MIN_WORK)
        threads = 1;
#if defined(DYN_CHUNKS)
    if (threads > 1 && rows > 1) {
        /* some 16 chunks a thread, whole groups of lanes */
        const ptrdiff_t share = rows / ((ptrdiff_t)threads * 16);
        job.rows = rows;
        job.chunk = share < DQG_DYN_LANES ? DQG_DYN_LANES : share / DQG_DYN_LANES * DQG_DYN_LANES;
        job.next = 0;
        return dqg_split_rows(dyn_chunks, &job, threads < rows ? threads : rows, threads);
    }
#endif
    return dqg_split_rows(dyn_block, &job, rows, threads);
}
