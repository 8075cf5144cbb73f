/*
 * dqgravity: one joint's arithmetic in the two passes, as pure functions of small values.
 *
 * The one definition of the steps: the C core (csrc/steps.h, which loads and stores a
 * joint's scratch around them) compiles these functions, and the generated C of
 * dqgravity.fast.codegen is computed from them: dqgravity.fast.symbolic reads the text
 * between the STEPS markers and evaluates it, with a model's constants as numbers and the
 * joint angles and gravity as symbols, and the generated file holds the polynomials that
 * come out (products with an exact zero gone, as a hand expansion would write them). So
 * the text between the markers keeps to the part of C that reader knows (its docstring
 * lists it): DQG_REAL, DQG_INLINE, int flags, structs of reals, declarations,
 * assignments, return, + - *, ?: and && on flags, integer literals and calls of the steps
 * themselves; no floating literal, no library call, no header, no loop. Anything else is
 * a SyntaxError of the generator, not a difference from the core.
 *
 * A joint moves its subtree by the rule of dqgravity.model.joint_types.joint_rates, given
 * as data: it turns by turn q_i about its axis u and slides by slide q_i along it, and its
 * effort is turn torque + slide force (the virtual work of that motion). A caller passes
 * the weights turn and slide, and c, s = cos, sin(turn q_i / 2). Two flags, turns and
 * slides (0 or 1), let a caller that knows a weight to be 0 say so with a constant: the
 * term of that weight is then left out (the same value, up to the sign of a zero), which
 * the compiler cannot do by itself for 0 x (x may be infinite or NaN). Pass 1, 1 to
 * compute every term.
 */
#ifndef DQGRAVITY_JOINT_STEPS_H
#define DQGRAVITY_JOINT_STEPS_H

#ifndef DQG_REAL
#define DQG_REAL double
#endif

#ifndef DQG_INLINE
#define DQG_INLINE static inline
#endif

/* STEPS BEGIN */
/* A vector (x, y, z). */
struct dqg_v3 {
    DQG_REAL x, y, z;
};

/* A quaternion (w, x, y, z), or a centroid (m, m c). */
struct dqg_v4 {
    DQG_REAL w, x, y, z;
};

/* A joint's motion at q_i: c, s the cosine and sine of turn q_i / 2, d = slide q_i. */
struct dqg_motion {
    DQG_REAL c, s, d;
};

/* A joint's motion at q_i from c, s, the cosine and sine of turn q_i / 2: d = slide q_i,
 * or 0 if slides is 0. */
DQG_INLINE struct dqg_motion dqg_motion_at(int slides, DQG_REAL c, DQG_REAL s, DQG_REAL slide,
                                           DQG_REAL q)
{
    struct dqg_motion mo;
    mo.c = c;
    mo.s = s;
    mo.d = slides ? slide * q : 0;
    return mo;
}

/* The rotation of B_i = N_i J_i (eq. 35-36): r_i = r_N (c + s u) = c r_N + s (r_N u). */
DQG_INLINE struct dqg_v4 dqg_rotation_at(struct dqg_v4 rn, struct dqg_v4 rnu,
                                         struct dqg_motion mo)
{
    struct dqg_v4 r;
    r.w = mo.c * rn.w + mo.s * rnu.w;
    r.x = mo.c * rn.x + mo.s * rnu.x;
    r.y = mo.c * rn.y + mo.s * rnu.y;
    r.z = mo.c * rn.z + mo.s * rnu.z;
    return r;
}

/* The translation of B_i: t_i = t_N + d R(r_N) u, the translation of N_i plus the slide. */
DQG_INLINE struct dqg_v3 dqg_translation_at(struct dqg_v3 tn, struct dqg_v3 ru,
                                            struct dqg_motion mo)
{
    struct dqg_v3 t;
    t.x = tn.x + mo.d * ru.x;
    t.y = tn.y + mo.d * ru.y;
    t.z = tn.z + mo.d * ru.z;
    return t;
}

/* Gravity in the joint frame (eq. 34): r^* g r = g - w e + v x e with e = 2 v x g, v the
 * vector part of r. */
DQG_INLINE struct dqg_v3 dqg_gravity_in(struct dqg_v4 r, struct dqg_v3 g)
{
    const DQG_REAL hx = r.y * g.z - r.z * g.y;
    const DQG_REAL hy = r.z * g.x - r.x * g.z;
    const DQG_REAL hz = r.x * g.y - r.y * g.x;
    const DQG_REAL ex = hx + hx, ey = hy + hy, ez = hz + hz;
    struct dqg_v3 gi;
    gi.x = g.x - r.w * ex + (r.y * ez - r.z * ey);
    gi.y = g.y - r.w * ey + (r.z * ex - r.x * ez);
    gi.z = g.z - r.w * ez + (r.x * ey - r.y * ex);
    return gi;
}

/* The effort of a joint with axis u from its finished accumulated centroid a = A_i =
 * (m, M) and its gravity g = g_i (eq. 28-29): turn torque + slide force, with
 * torque = -(dual(A) x g) . u and force = -direct(A) g . u; without the torque term if
 * turns is 0, without the force term if slides is 0. */
DQG_INLINE DQG_REAL dqg_effort(int turns, int slides, DQG_REAL turn, DQG_REAL slide,
                               struct dqg_v3 u, struct dqg_v4 a, struct dqg_v3 g)
{
    const DQG_REAL force = -a.w * (g.x * u.x + g.y * u.y + g.z * u.z);
    const DQG_REAL torque = -((a.y * g.z - a.z * g.y) * u.x + (a.z * g.x - a.x * g.z) * u.y +
                              (a.x * g.y - a.y * g.x) * u.z);
    return turns && slides ? turn * torque + slide * force
           : turns         ? turn * torque
                           : slide * force;
}

/* The parent's accumulated centroid p plus B_i A_i B_i^{-*} (eq. 32-33) for a = A_i and
 * B_i = (r, t): the mass is unchanged and the moment M = m c becomes m t + r M r^*
 * (eq. 24), with r M r^* = M + w e + v x e, e = 2 v x M. */
DQG_INLINE struct dqg_v4 dqg_moved_into(struct dqg_v4 r, struct dqg_v3 t, struct dqg_v4 a,
                                        struct dqg_v4 p)
{
    const DQG_REAL hx = r.y * a.z - r.z * a.y;
    const DQG_REAL hy = r.z * a.x - r.x * a.z;
    const DQG_REAL hz = r.x * a.y - r.y * a.x;
    const DQG_REAL ex = hx + hx, ey = hy + hy, ez = hz + hz;
    p.w += a.w;
    p.x += a.x + r.w * ex + (r.y * ez - r.z * ey) + a.w * t.x;
    p.y += a.y + r.w * ey + (r.z * ex - r.x * ez) + a.w * t.y;
    p.z += a.z + r.w * ez + (r.x * ey - r.y * ex) + a.w * t.z;
    return p;
}
/* STEPS END */

#endif /* DQGRAVITY_JOINT_STEPS_H */
