/*
 * arm_model.c -- the C twin of flexctl/arm.py; see arm_model.h for the map.
 *
 * Every expression keeps the operand order of its Python counterpart, so
 * that the two agree to rounding (the matrix products differ only in the
 * summation order of numpy/BLAS).
 */
#include <math.h>
#include <stddef.h>

#include "arm_model.h"
#include "arm_data.h"

#define NQ ARM_NQ
#define ND ARM_ND
#define NL ARM_NL

/* Modes of each link and the index of its first modal coordinate in q (arm_config.h). */
static const int link_nm[NL] = ARM_LINK_MODES;
static const int link_off[NL] = ARM_LINK_OFFSET;

static int is_exact(const ArmModel *m)
{
    return m->d->model == ARM_MODEL_EXACT;
}

void arm_model_init(ArmModel *m)
{
    arm_model_init_data(m, &arm_default_data, arm_param_start);
}

const ArmData *arm_model_default_data(void)
{
    return &arm_default_data;
}

void arm_model_init_data(ArmModel *m, const ArmData *d, const double p[ARM_NP])
{
    int k;
    m->d = d;
    for (k = 0; k < ARM_NP; k++) m->p[k] = p[k];
    arm_model_update(m);
}

void arm_model_update(ArmModel *m)
{
    /* FlexibleArm._damping: 2 zeta_i m_i omega_ij on the modal coordinates. The tunable
     * parameters are zeta_1..n, viscous_1..n, coulomb_1..n, coulomb_velocity (flexctl.fmu.tunable). */
    int i, k;
    for (i = 0; i < NL; i++) m->Dd[i] = 0.0;
    m->has_friction = 0;
    for (i = 0; i < NL; i++) {
        for (k = 0; k < link_nm[i]; k++)
            m->Dd[link_off[i] + k] = 2 * m->p[ARM_P_zeta1 + i] * m->d->link_mass[i] * m->d->omega[link_off[i] - NL + k];
        if (m->p[ARM_P_viscous1 + i] != 0.0 || m->p[ARM_P_coulomb1 + i] != 0.0) m->has_friction = 1;
    }
}

int arm_param_valid(int k, double value)
{
    if (k < 0 || k >= ARM_NP || !isfinite(value)) return 0;
    if (arm_param_min_strict[k] ? !(value > arm_param_min[k]) : !(value >= arm_param_min[k])) return 0;
    if (arm_param_max_strict[k] ? !(value < arm_param_max[k]) : !(value <= arm_param_max[k])) return 0;
    return 1;
}

const char *arm_param_rule(int k)
{
    return (k >= 0 && k < ARM_NP) ? arm_param_rule_text[k] : "unknown parameter";
}

double arm_constant(int k)
{
    return (k >= 0 && k < ARM_NC) ? arm_constant_value[k] : NAN;
}

double arm_param_default(int k)
{
    return (k >= 0 && k < ARM_NP) ? arm_param_start[k] : NAN;
}

/* ------------------------------------------------------------ exact model
 * The twin of flexctl/kinetics.py (ExactKinetics). Planar vectors are complex numbers written
 * out in real arithmetic: z_i = e^{j alpha_i} = (zr, zi), the tip of link i in its own frame
 * e_i = l_i + j w_ie, the origin Jacobians Jr_0 = 0, Jr_{i+1} = Jr_i + j z_i (e_i A_i + phi_e P_i)
 * as (Jre, Jim). Every function below computes, when its flag T is set, the derivative of each
 * quantity along (tq, tdq) next to it (forward mode by hand: the line "t..." after a line is its
 * tangent); the value path is the T = 0 copy, with the tangent lines compiled away. */

typedef struct {
    double zr[NL], zi[NL];              /* e^{j alpha_i} */
    double we[NL];                      /* tip deflections (e_i = l_i + j we_i) */
    double ex[NL];                      /* foreshortened field: the tip's x, l_i - s_i(l_i) (else unset) */
    double Jre[NL + 1][NQ], Jim[NL + 1][NQ];
} Frames;

/* Link i's blocks of the foreshortened field's H tables (arm_config.h). */
static const int link_sq[NL] = ARM_LINK_SQ_OFFSET;

/* y = H v over link i's modes (H: link i's n_i x n_i block, v indexed as q). */
static inline void link_block_apply(const double *H, const double *v, int i, double *y)
{
    int a, b;
    const int n = link_nm[i], o = link_off[i];
    for (a = 0; a < n; a++) {
        double s = 0.0;
        for (b = 0; b < n; b++) s += H[a * n + b] * v[o + b];
        y[a] = s;
    }
}

/* sum_a u[off_i + a] y[a] over link i's modes. */
static inline double link_vec_dot(const double *u, const double *y, int i)
{
    double s = 0.0;
    int a;
    for (a = 0; a < link_nm[i]; a++) s += u[link_off[i] + a] * y[a];
    return s;
}

/* sum_j c[o + j] v[off_i + j] over the modes of link i (c indexed from 0 over all modes). */
static inline double link_dot(const double *c, const double *v, int i)
{
    double s = 0.0;
    int k;
    for (k = 0; k < link_nm[i]; k++) s += c[link_off[i] - NL + k] * v[link_off[i] + k];
    return s;
}

static inline double row_dot(const double *a, const double *v)
{
    double s = 0.0;
    int k;
    for (k = 0; k < NQ; k++) s += a[k] * v[k];
    return s;
}

/* sum_{k >= 1} a[k] v[k]: a frame angle less theta_0 (every alpha_i holds theta_0 once). */
static inline double row_dot_relative(const double *a, const double *v)
{
    double s = 0.0;
    int k;
    for (k = 1; k < NQ; k++) s += a[k] * v[k];
    return s;
}

/* ExactKinetics._frames (and its tangent tF along tq if T), turned by -theta_0: every frame angle
 * is alpha_i - theta_0. B and h are invariant under a rotation of the whole arm, so they are the
 * same (to rounding) as from the frames of kinetics.py, and do not depend on theta_0 even in
 * their rounding (the FMU's dependency lists say so: tests/test_fmu_n_links.py). */
static inline void exact_frames(const ArmData *d, const double *q, const double *tq, Frames *F, Frames *tF,
                                const int T)
{
    const int fs = d->fs != 0.0;
    int i, k;
    for (k = 0; k < NQ; k++) {
        F->Jre[0][k] = 0.0;
        F->Jim[0][k] = 0.0;
        if (T) tF->Jre[0][k] = tF->Jim[0][k] = 0.0;
    }
    for (i = 0; i < NL; i++) {
        const double *A = d->alpha + i * NQ;
        const double a = row_dot_relative(A, q), zr = cos(a), zi = sin(a), we = link_dot(d->phi_e, q, i);
        double Hd[ND], tHd[ND], er = d->length[i], ter = 0.0, ser, sei;
        double ta = 0.0, tzr = 0.0, tzi = 0.0, twe = 0.0, tser = 0.0, tsei = 0.0;
        if (fs) {       /* e = l - s_e + j w_e, s_e = 1/2 delta^T H(l) delta */
            link_block_apply(d->qHe + link_sq[i], q, i, Hd);
            er = d->length[i] - 0.5 * link_vec_dot(q, Hd, i);
            F->ex[i] = er;
            if (T) {
                link_block_apply(d->qHe + link_sq[i], tq, i, tHd);
                ter = -link_vec_dot(tq, Hd, i);
                tF->ex[i] = ter;
            }
        }
        ser = zr * er - zi * we;    /* z e */
        sei = zr * we + zi * er;
        F->zr[i] = zr;
        F->zi[i] = zi;
        F->we[i] = we;
        if (T) {
            ta = row_dot_relative(A, tq);
            tzr = -zi * ta;
            tzi = zr * ta;
            twe = link_dot(d->phi_e, tq, i);
            tser = tzr * er - tzi * we - zi * twe;
            tsei = tzr * we + zr * twe + tzi * er;
            if (fs) {
                tser += zr * ter;
                tsei += zi * ter;
            }
            tF->zr[i] = tzr;
            tF->zi[i] = tzi;
            tF->we[i] = twe;
        }
        /* j z (e A + Phi_e): re = -(sei A + zi Phi), im = ser A + zr Phi */
        for (k = 0; k < NQ; k++) {
            F->Jre[i + 1][k] = F->Jre[i][k] - sei * A[k];
            F->Jim[i + 1][k] = F->Jim[i][k] + ser * A[k];
            if (T) {
                tF->Jre[i + 1][k] = tF->Jre[i][k] - tsei * A[k];
                tF->Jim[i + 1][k] = tF->Jim[i][k] + tser * A[k];
            }
        }
        for (k = 0; k < link_nm[i]; k++) {
            const int c = link_off[i] + k;
            const double ph = d->phi_e[c - NL];
            F->Jre[i + 1][c] -= zi * ph;
            F->Jim[i + 1][c] += zr * ph;
            if (T) {
                tF->Jre[i + 1][c] -= tzi * ph;
                tF->Jim[i + 1][c] += tzr * ph;
            }
            if (fs) {   /* the shortening's Jacobian -H(l) delta, turned by z */
                F->Jre[i + 1][c] -= zr * Hd[k];
                F->Jim[i + 1][c] -= zi * Hd[k];
                if (T) {
                    tF->Jre[i + 1][c] -= tzr * Hd[k] + zr * tHd[k];
                    tF->Jim[i + 1][c] -= tzi * Hd[k] + zi * tHd[k];
                }
            }
        }
    }
}

/* d^T Mphi_i v over link i's block (Mphi is ND x ND, indexed from 0 over all modes). */
static inline double link_form(const double *Mphi, const double *u, const double *v, int i)
{
    double s = 0.0;
    int a, b;
    const int o = link_off[i] - NL;
    for (a = 0; a < link_nm[i]; a++) {
        double r = 0.0;
        for (b = 0; b < link_nm[i]; b++) r += Mphi[(o + a) * ND + o + b] * v[link_off[i] + b];
        s += u[link_off[i] + a] * r;
    }
    return s;
}

/* ------------------------------------------------- the foreshortened field
 * ExactKinetics._short_mass / _short_bias. Every point p of link i has the Jacobian
 * J_p = Jr_i + z_i c_p, c_p = j u_p A_i + (j phi(x_p) - H(x_p) delta) on the link's coordinates,
 * u_p = x_p - 1/2 delta^T H(x_p) delta + j w(x_p). The points of a link share its frame, so the
 * quadrature sums of B = sum rw Re(conj(J_p) J_p^T) and of h = sum rw Re(conj(J_p) a_p) reduce to a
 * few sums over the points of the link (each O(n_i^2)), expanded in Jr_i, z_i and A_i:
 *   B_i = m Re(conj(Jr) Jr^T) + X + X^T + Q A A^T + A P^T + P A^T + (sum rw (phi phi^T + Hd Hd^T)),
 *   X = Re(conj(Jr) (z C)^T), C = sum rw c_p = j U A + (j Vs - Y), U = sum rw u, Y = sum rw H delta,
 *   Q = sum rw |u|^2, P = sum rw (Re u phi + Im u H delta);
 *   h_i = Re(conj(Jr) (m a0 + z N)) + (Im(conj(U) b) + sum rw Im(conj(u) n)) A
 *         + (Vs Im b - Y Re b + sum rw (phi Im n - H delta Re n)),
 * with a_p = a0_i + z n_p, n_p = -w^2 u + 2 j w u' + u''_0 (w = alpha_i'), b = conj(z) a0_i, N = sum rw n.
 * T: tangents along (tq, tdq), as in the exact model. */

/* The per-point sums of link i for B (and their tangents if T). */
typedef struct {
    double m, Ur, Ui, Q, Y[ND], Vs[ND], P[ND], M[ND * ND];
} ShortMassSums;

static inline void short_mass_sums(const ArmData *d, const double *q, const double *tq, int i,
                                   ShortMassSums *S, ShortMassSums *tS, const int T)
{
    const int n = link_nm[i], o = link_off[i], np = (int)d->quad_n[i];
    int g, a, b;
    S->m = S->Ur = S->Ui = S->Q = 0.0;
    if (T) tS->Ur = tS->Ui = tS->Q = 0.0;
    for (a = 0; a < n; a++) {
        S->Y[a] = S->Vs[a] = S->P[a] = 0.0;
        if (T) tS->Y[a] = tS->P[a] = 0.0;
        for (b = 0; b < n; b++) {
            S->M[a * n + b] = 0.0;
            if (T) tS->M[a * n + b] = 0.0;
        }
    }
    for (g = 0; g < np; g++) {
        const double *H = d->qH + g * ARM_NDD + link_sq[i], *ph = d->qphi + g * ND + (o - NL);
        const double rw = d->qrw[i * ARM_QUAD_POINTS + g];
        double Hd[ND], tHd[ND], ur, ui = 0.0, tur = 0.0, tui = 0.0;
        link_block_apply(H, q, i, Hd);
        ur = d->qx[i * ARM_QUAD_POINTS + g] - 0.5 * link_vec_dot(q, Hd, i);
        for (a = 0; a < n; a++) ui += ph[a] * q[o + a];
        if (T) {
            link_block_apply(H, tq, i, tHd);
            tur = -link_vec_dot(tq, Hd, i);
            for (a = 0; a < n; a++) tui += ph[a] * tq[o + a];
        }
        S->m += rw;
        S->Ur += rw * ur;
        S->Ui += rw * ui;
        S->Q += rw * (ur * ur + ui * ui);
        if (T) {
            tS->Ur += rw * tur;
            tS->Ui += rw * tui;
            tS->Q += rw * (2.0 * (ur * tur + ui * tui));
        }
        for (a = 0; a < n; a++) {
            S->Y[a] += rw * Hd[a];
            S->Vs[a] += rw * ph[a];
            S->P[a] += rw * (ur * ph[a] + ui * Hd[a]);
            if (T) {
                tS->Y[a] += rw * tHd[a];
                tS->P[a] += rw * (tur * ph[a] + tui * Hd[a] + ui * tHd[a]);
            }
            for (b = 0; b < n; b++) {
                S->M[a * n + b] += rw * (ph[a] * ph[b] + Hd[a] * Hd[b]);
                if (T) tS->M[a * n + b] += rw * (tHd[a] * Hd[b] + Hd[a] * tHd[b]);
            }
        }
    }
}

/* B of the foreshortened field (lower triangle if `lower`) and, if T, its tangent tB (full). */
static inline void short_mass(const ArmData *d, const Frames *Fp, const Frames *tFp, const double *q,
                              const double *tq, double *B, double *tB, const int lower, const int T)
{
    const Frames *F = Fp, *tF = T ? tFp : Fp;
    int i, r, c, a, b;
    for (r = 0; r < NQ * NQ; r++) B[r] = d->Brot[r];
    if (T)
        for (r = 0; r < NQ * NQ; r++) tB[r] = 0.0;
    for (i = 0; i < NL; i++) {
        const double *A = d->alpha + i * NQ;
        const double *Jr = F->Jre[i], *Ji = F->Jim[i], *tJr = tF->Jre[i], *tJi = tF->Jim[i];
        const double zr = F->zr[i], zi = F->zi[i], tzr = T ? tF->zr[i] : 0.0, tzi = T ? tF->zi[i] : 0.0;
        const int n = link_nm[i], o = link_off[i];
        ShortMassSums S, tS = {0};
        double cr[NQ], ci[NQ], tcr[NQ], tci[NQ], P[NQ], tP[NQ], mo;
        short_mass_sums(d, q, tq, i, &S, &tS, T);
        mo = S.m + d->hub[i];
        for (r = 0; r < NQ; r++) {
            P[r] = 0.0;
            if (T) tP[r] = 0.0;
        }
        for (a = 0; a < n; a++) {
            P[o + a] = S.P[a];
            if (T) tP[o + a] = tS.P[a];
        }
        if (i > 0) {
            /* z C, C = j U A + (j Vs - Y) on the link's coordinates */
            for (r = 0; r < NQ; r++) {
                const double Cr = -S.Ui * A[r], Ci = S.Ur * A[r];
                cr[r] = zr * Cr - zi * Ci;
                ci[r] = zr * Ci + zi * Cr;
                if (T) {
                    const double tCr = -tS.Ui * A[r], tCi = tS.Ur * A[r];
                    tcr[r] = tzr * Cr + zr * tCr - tzi * Ci - zi * tCi;
                    tci[r] = tzr * Ci + zr * tCi + tzi * Cr + zi * tCr;
                }
            }
            for (a = 0; a < n; a++) {
                const double Cr = -S.Y[a], Ci = S.Vs[a];
                cr[o + a] += zr * Cr - zi * Ci;
                ci[o + a] += zr * Ci + zi * Cr;
                if (T) {
                    const double tCr = -tS.Y[a];
                    tcr[o + a] += tzr * Cr + zr * tCr - tzi * Ci;
                    tci[o + a] += tzr * Ci + tzi * Cr + zi * tCr;
                }
            }
            for (r = 0; r < NQ; r++)
                for (c = 0; c < (lower ? r + 1 : NQ); c++)
                    B[r * NQ + c] += mo * (Jr[r] * Jr[c] + Ji[r] * Ji[c])
                                   + ((Jr[r] * cr[c] + Ji[r] * ci[c]) + (Jr[c] * cr[r] + Ji[c] * ci[r]));
            if (T)
                for (r = 0; r < NQ; r++)
                    for (c = 0; c < NQ; c++)
                        tB[r * NQ + c] += mo * (tJr[r] * Jr[c] + Jr[r] * tJr[c] + tJi[r] * Ji[c] + Ji[r] * tJi[c])
                                        + (tJr[r] * cr[c] + Jr[r] * tcr[c] + tJi[r] * ci[c] + Ji[r] * tci[c])
                                        + (tJr[c] * cr[r] + Jr[c] * tcr[r] + tJi[c] * ci[r] + Ji[c] * tci[r]);
        }
        for (r = 0; r < NQ; r++)
            for (c = 0; c < (lower ? r + 1 : NQ); c++)
                B[r * NQ + c] += S.Q * (A[r] * A[c]) + (A[r] * P[c] + P[r] * A[c]);
        if (T)
            for (r = 0; r < NQ; r++)
                for (c = 0; c < NQ; c++)
                    tB[r * NQ + c] += tS.Q * (A[r] * A[c]) + (A[r] * tP[c] + tP[r] * A[c]);
        for (a = 0; a < n; a++)
            for (b = 0; b < (lower ? a + 1 : n); b++) B[(o + a) * NQ + o + b] += S.M[a * n + b];
        if (T)
            for (a = 0; a < n; a++)
                for (b = 0; b < n; b++) tB[(o + a) * NQ + o + b] += tS.M[a * n + b];
    }
    {
        const double *Jr = F->Jre[NL], *Ji = F->Jim[NL], *tJr = tF->Jre[NL], *tJi = tF->Jim[NL], mp = d->mp;
        for (r = 0; r < NQ; r++)
            for (c = 0; c < (lower ? r + 1 : NQ); c++) B[r * NQ + c] += mp * (Jr[r] * Jr[c] + Ji[r] * Ji[c]);
        if (T)
            for (r = 0; r < NQ; r++)
                for (c = 0; c < NQ; c++)
                    tB[r * NQ + c] += mp * (tJr[r] * Jr[c] + Jr[r] * tJr[c] + tJi[r] * Ji[c] + Ji[r] * tJi[c]);
    }
}

/* The per-point sums of link i for h (and their tangents if T), at frame rate w (tw). */
typedef struct {
    double m, Ur, Ui, Nr, Ni, Tsc, Y[ND], Vs[ND], R[ND];
} ShortBiasSums;

static inline void short_bias_sums(const ArmData *d, const double *q, const double *dq, const double *tq,
                                   const double *tdq, int i, double w, double tw, ShortBiasSums *S,
                                   ShortBiasSums *tS, const int T)
{
    const int n = link_nm[i], o = link_off[i], np = (int)d->quad_n[i];
    int g, a;
    S->m = S->Ur = S->Ui = S->Nr = S->Ni = S->Tsc = 0.0;
    if (T) tS->Ur = tS->Ui = tS->Nr = tS->Ni = tS->Tsc = 0.0;
    for (a = 0; a < n; a++) {
        S->Y[a] = S->Vs[a] = S->R[a] = 0.0;
        if (T) tS->Y[a] = tS->R[a] = 0.0;
    }
    for (g = 0; g < np; g++) {
        const double *H = d->qH + g * ARM_NDD + link_sq[i], *ph = d->qphi + g * ND + (o - NL);
        const double rw = d->qrw[i * ARM_QUAD_POINTS + g];
        double Hd[ND], Hdd[ND], tHd[ND], tHdd[ND], ur, ui = 0.0, pd = 0.0, hdd, ddHdd, nr, ni;
        double tur = 0.0, tui = 0.0, tpd = 0.0, thdd = 0.0, tddHdd = 0.0, tnr = 0.0, tni = 0.0;
        link_block_apply(H, q, i, Hd);
        link_block_apply(H, dq, i, Hdd);
        ur = d->qx[i * ARM_QUAD_POINTS + g] - 0.5 * link_vec_dot(q, Hd, i);
        for (a = 0; a < n; a++) {
            ui += ph[a] * q[o + a];
            pd += ph[a] * dq[o + a];
        }
        hdd = link_vec_dot(dq, Hd, i);          /* delta'^T H delta */
        ddHdd = link_vec_dot(dq, Hdd, i);       /* delta'^T H delta' */
        /* n = -w^2 u + 2 j w u' + u''_0, u' = -delta'^T H delta + j phi.delta', u''_0 = -delta'^T H delta' */
        nr = -w * w * ur - 2.0 * w * pd - ddHdd;
        ni = -w * w * ui - 2.0 * w * hdd;
        if (T) {
            link_block_apply(H, tq, i, tHd);
            link_block_apply(H, tdq, i, tHdd);
            tur = -link_vec_dot(tq, Hd, i);
            for (a = 0; a < n; a++) {
                tui += ph[a] * tq[o + a];
                tpd += ph[a] * tdq[o + a];
            }
            thdd = link_vec_dot(dq, tHd, i) + link_vec_dot(tdq, Hd, i);
            tddHdd = 2.0 * link_vec_dot(tdq, Hdd, i);
            tnr = -2.0 * w * tw * ur - w * w * tur - 2.0 * (tw * pd + w * tpd) - tddHdd;
            tni = -2.0 * w * tw * ui - w * w * tui - 2.0 * (tw * hdd + w * thdd);
        }
        S->m += rw;
        S->Ur += rw * ur;
        S->Ui += rw * ui;
        S->Nr += rw * nr;
        S->Ni += rw * ni;
        S->Tsc += rw * (ur * ni - ui * nr);
        if (T) {
            tS->Ur += rw * tur;
            tS->Ui += rw * tui;
            tS->Nr += rw * tnr;
            tS->Ni += rw * tni;
            tS->Tsc += rw * (tur * ni + ur * tni - tui * nr - ui * tnr);
        }
        for (a = 0; a < n; a++) {
            S->Y[a] += rw * Hd[a];
            S->Vs[a] += rw * ph[a];
            S->R[a] += rw * (ph[a] * ni - Hd[a] * nr);
            if (T) {
                tS->Y[a] += rw * tHd[a];
                tS->R[a] += rw * (ph[a] * tni - tHd[a] * nr - Hd[a] * tnr);
            }
        }
    }
}

/* h of the foreshortened field and, if T, its tangent th along (tq, tdq). */
static inline void short_bias(const ArmData *d, const Frames *Fp, const Frames *tFp, const double *q,
                              const double *dq, const double *tq, const double *tdq, double *h, double *th,
                              const int T)
{
    const Frames *F = Fp, *tF = T ? tFp : Fp;
    double a0r = 0.0, a0i = 0.0, ta0r = 0.0, ta0i = 0.0;    /* velocity-product acceleration of r_i */
    int i, k, a;
    for (k = 0; k < NQ; k++) {
        h[k] = 0.0;
        if (T) th[k] = 0.0;
    }
    for (i = 0; i < NL; i++) {
        const double *A = d->alpha + i * NQ, *He = d->qHe + link_sq[i];
        const double zr = F->zr[i], zi = F->zi[i], w = row_dot(A, dq);
        const double tzr = T ? tF->zr[i] : 0.0, tzi = T ? tF->zi[i] : 0.0, tw = T ? row_dot(A, tdq) : 0.0;
        const double br = zr * a0r + zi * a0i, bi = zr * a0i - zi * a0r;     /* b = conj(z) a0 */
        const double tbr = T ? tzr * a0r + zr * ta0r + tzi * a0i + zi * ta0i : 0.0;
        const double tbi = T ? tzr * a0i + zr * ta0i - tzi * a0r - zi * ta0r : 0.0;
        const int n = link_nm[i], o = link_off[i];
        ShortBiasSums S, tS = {0};
        double Fr, Fi, coef, tcoef = 0.0, Hde[ND], Hedd[ND], pdd, nr, ni, er = F->ex[i], ei = F->we[i];
        short_bias_sums(d, q, dq, tq, tdq, i, w, tw, &S, &tS, T);
        /* the hub and the link's points at Jr_i: F = (m + hub) a0 + z N */
        Fr = (S.m + d->hub[i]) * a0r + (zr * S.Nr - zi * S.Ni);
        Fi = (S.m + d->hub[i]) * a0i + (zr * S.Ni + zi * S.Nr);
        if (i > 0) {
            const double *Jr = F->Jre[i], *Ji = F->Jim[i];
            for (k = 0; k < NQ; k++) h[k] += Jr[k] * Fr + Ji[k] * Fi;
            if (T) {
                const double *tJr = tF->Jre[i], *tJi = tF->Jim[i];
                const double tFr = (S.m + d->hub[i]) * ta0r + (tzr * S.Nr + zr * tS.Nr - tzi * S.Ni - zi * tS.Ni);
                const double tFi = (S.m + d->hub[i]) * ta0i + (tzr * S.Ni + zr * tS.Ni + tzi * S.Nr + zi * tS.Nr);
                for (k = 0; k < NQ; k++) th[k] += tJr[k] * Fr + Jr[k] * tFr + tJi[k] * Fi + Ji[k] * tFi;
            }
        }
        coef = S.Ur * bi - S.Ui * br + S.Tsc;
        for (k = 0; k < NQ; k++) h[k] += coef * A[k];
        if (T) {
            tcoef = tS.Ur * bi + S.Ur * tbi - tS.Ui * br - S.Ui * tbr + tS.Tsc;
            for (k = 0; k < NQ; k++) th[k] += tcoef * A[k];
        }
        for (a = 0; a < n; a++) {
            h[o + a] += S.Vs[a] * bi - S.Y[a] * br + S.R[a];
            if (T) th[o + a] += S.Vs[a] * tbi - tS.Y[a] * br - S.Y[a] * tbr + tS.R[a];
        }
        /* a0 += z (-w^2 e + 2 j w e' + e''_0), e = l - s_e + j w_e */
        link_block_apply(He, q, i, Hde);
        link_block_apply(He, dq, i, Hedd);
        pdd = link_dot(d->phi_e, dq, i);
        nr = -w * w * er - 2.0 * w * pdd - link_vec_dot(dq, Hedd, i);
        ni = -w * w * ei - 2.0 * w * link_vec_dot(dq, Hde, i);
        if (T) {
            double tHde[ND], tHedd[ND], tnr, tni;
            const double ter = tF->ex[i], tei = tF->we[i], tpdd = link_dot(d->phi_e, tdq, i);
            link_block_apply(He, tq, i, tHde);
            link_block_apply(He, tdq, i, tHedd);
            tnr = -2.0 * w * tw * er - w * w * ter - 2.0 * (tw * pdd + w * tpdd) - 2.0 * link_vec_dot(tdq, Hedd, i);
            tni = -2.0 * w * tw * ei - w * w * tei
                - 2.0 * (tw * link_vec_dot(dq, Hde, i) + w * (link_vec_dot(dq, tHde, i) + link_vec_dot(tdq, Hde, i)));
            ta0r += tzr * nr + zr * tnr - tzi * ni - zi * tni;
            ta0i += tzr * ni + zr * tni + tzi * nr + zi * tnr;
        }
        a0r += zr * nr - zi * ni;
        a0i += zr * ni + zi * nr;
    }
    for (k = 0; k < NQ; k++) h[k] += d->mp * (F->Jre[NL][k] * a0r + F->Jim[NL][k] * a0i);
    if (T)
        for (k = 0; k < NQ; k++)
            th[k] += d->mp * (tF->Jre[NL][k] * a0r + F->Jre[NL][k] * ta0r + tF->Jim[NL][k] * a0i + F->Jim[NL][k] * ta0i);
}

/* ExactKinetics.mass: B (lower triangle if `lower`, else full) and, if T, its tangent tB (full), from
 * the frames F = exact_frames(q) (and their tangent tF if T). */
static inline void exact_mass(const ArmData *d, const Frames *Fp, const Frames *tFp, const double *q,
                              const double *tq, double *B, double *tB, const int lower, const int T)
{
    const Frames *F = Fp, *tF = T ? tFp : Fp;
    int i, r, c;
    if (d->fs != 0.0) {
        short_mass(d, Fp, tFp, q, tq, B, tB, lower, T);
        return;
    }
    for (r = 0; r < NQ * NQ; r++) B[r] = d->B0[r];
    if (T)
        for (r = 0; r < NQ * NQ; r++) tB[r] = 0.0;
    for (i = 0; i < NL; i++) {
        const double *A = d->alpha + i * NQ;
        const double dMd = link_form(d->Mphi, q, q, i), tdMd = T ? 2.0 * link_form(d->Mphi, q, tq, i) : 0.0;
        const double *Jr = F->Jre[i], *Ji = F->Jim[i], *tJr = tF->Jre[i], *tJi = tF->Jim[i];
        const double zr = F->zr[i], zi = F->zi[i], mo = d->mass_o[i], S = d->S[i];
        double cr[NQ], ci[NQ], tcr[NQ], tci[NQ], Vd = 0.0, tVd = 0.0, sr, si, tsr = 0.0, tsi = 0.0;
        int k;
        for (r = 0; r < NQ; r++)
            for (c = 0; c < (lower ? r + 1 : NQ); c++) B[r * NQ + c] += dMd * (A[r] * A[c]);
        if (T)
            for (r = 0; r < NQ; r++)
                for (c = 0; c < NQ; c++) tB[r * NQ + c] += tdMd * (A[r] * A[c]);
        if (i == 0) continue;               /* Jr_0 = 0 */
        /* c = j z ((S + j V.d) A + V_row): re = -(si A + zi V_row), im = sr A + zr V_row, s = z (S + j Vd) */
        Vd = link_dot(d->V, q, i);
        sr = zr * S - zi * Vd;
        si = zr * Vd + zi * S;
        if (T) {
            tVd = link_dot(d->V, tq, i);
            tsr = tF->zr[i] * S - tF->zi[i] * Vd - zi * tVd;
            tsi = tF->zr[i] * Vd + zr * tVd + tF->zi[i] * S;
        }
        for (k = 0; k < NQ; k++) {
            cr[k] = -si * A[k];
            ci[k] = sr * A[k];
            if (T) {
                tcr[k] = -tsi * A[k];
                tci[k] = tsr * A[k];
            }
        }
        for (k = 0; k < link_nm[i]; k++) {
            const int j = link_off[i] + k;
            const double v = d->V[j - NL];
            cr[j] -= zi * v;
            ci[j] += zr * v;
            if (T) {
                tcr[j] -= tF->zi[i] * v;
                tci[j] += tF->zr[i] * v;
            }
        }
        /* mo Re(conj(J) J^T) + X + X^T, X = Re(conj(J) c^T) */
        for (r = 0; r < NQ; r++)
            for (c = 0; c < (lower ? r + 1 : NQ); c++)
                B[r * NQ + c] += mo * (Jr[r] * Jr[c] + Ji[r] * Ji[c])
                               + ((Jr[r] * cr[c] + Ji[r] * ci[c]) + (Jr[c] * cr[r] + Ji[c] * ci[r]));
        if (T)
            for (r = 0; r < NQ; r++)
                for (c = 0; c < NQ; c++)
                    tB[r * NQ + c] += mo * (tJr[r] * Jr[c] + Jr[r] * tJr[c] + tJi[r] * Ji[c] + Ji[r] * tJi[c])
                                    + (tJr[r] * cr[c] + Jr[r] * tcr[c] + tJi[r] * ci[c] + Ji[r] * tci[c])
                                    + (tJr[c] * cr[r] + Jr[c] * tcr[r] + tJi[c] * ci[r] + Ji[c] * tci[r]);
    }
    {
        const double *Jr = F->Jre[NL], *Ji = F->Jim[NL], *tJr = tF->Jre[NL], *tJi = tF->Jim[NL], mp = d->mp;
        for (r = 0; r < NQ; r++)
            for (c = 0; c < (lower ? r + 1 : NQ); c++) B[r * NQ + c] += mp * (Jr[r] * Jr[c] + Ji[r] * Ji[c]);
        if (T)
            for (r = 0; r < NQ; r++)
                for (c = 0; c < NQ; c++)
                    tB[r * NQ + c] += mp * (tJr[r] * Jr[c] + Jr[r] * tJr[c] + tJi[r] * Ji[c] + Ji[r] * tJi[c]);
    }
}

/* ExactKinetics.bias: h(q, dq) and, if T, its tangent th along (tq, tdq), from the frames F (and tF). */
static inline void exact_bias(const ArmData *d, const Frames *Fp, const Frames *tFp, const double *q,
                              const double *dq, const double *tq, const double *tdq, double *h, double *th,
                              const int T)
{
    const Frames *F = Fp, *tF = T ? tFp : Fp;
    double a0r = 0.0, a0i = 0.0, ta0r = 0.0, ta0i = 0.0;    /* velocity-product acceleration of r_i */
    int i, k;
    if (d->fs != 0.0) {
        short_bias(d, Fp, tFp, q, dq, tq, tdq, h, th, T);
        return;
    }
    for (k = 0; k < NQ; k++) {
        h[k] = 0.0;
        if (T) th[k] = 0.0;
    }
    for (i = 0; i < NL; i++) {
        const double *A = d->alpha + i * NQ;
        const double zr = F->zr[i], zi = F->zi[i], w = row_dot(A, dq), S = d->S[i], mo = d->mass_o[i];
        const double tzr = T ? tF->zr[i] : 0.0, tzi = T ? tF->zi[i] : 0.0, tw = T ? row_dot(A, tdq) : 0.0;
        /* b = conj(z) a0, in link i's frame */
        const double br = zr * a0r + zi * a0i, bi = zr * a0i - zi * a0r;
        const double tbr = T ? tzr * a0r + zr * ta0r + tzi * a0i + zi * ta0i : 0.0;
        const double tbi = T ? tzr * a0i + zr * ta0i - tzi * a0r - zi * ta0r : 0.0;
        const double Vd = link_dot(d->V, q, i), Vdd = link_dot(d->V, dq, i);
        const double dMdd = link_form(d->Mphi, q, dq, i), pdd = link_dot(d->phi_e, dq, i);
        const double tVd = T ? link_dot(d->V, tq, i) : 0.0, tVdd = T ? link_dot(d->V, tdq, i) : 0.0;
        const double tdMdd = T ? link_form(d->Mphi, tq, dq, i) + link_form(d->Mphi, q, tdq, i) : 0.0;
        const double tpdd = T ? link_dot(d->phi_e, tdq, i) : 0.0;
        const double coef = -Vd * br + S * bi + 2.0 * w * dMdd;
        const double tcoef = T ? -tVd * br - Vd * tbr + S * tbi + 2.0 * (tw * dMdd + w * tdMdd) : 0.0;
        const double er = d->length[i], ei = F->we[i], tei = T ? tF->we[i] : 0.0;
        double nr, ni, tnr, tni;
        if (i > 0) {
            /* F = mo b - w^2 (S + j Vd) - 2 w V.dd, h += Re(conj(Jr_i) z F) */
            const double Fr = mo * br - w * w * S - 2.0 * w * Vdd, Fi = mo * bi - w * w * Vd;
            const double zFr = zr * Fr - zi * Fi, zFi = zr * Fi + zi * Fr;
            const double *Jr = F->Jre[i], *Ji = F->Jim[i];
            for (k = 0; k < NQ; k++) h[k] += Jr[k] * zFr + Ji[k] * zFi;
            if (T) {
                const double tFr = mo * tbr - 2.0 * w * tw * S - 2.0 * (tw * Vdd + w * tVdd);
                const double tFi = mo * tbi - 2.0 * w * tw * Vd - w * w * tVd;
                const double tzFr = tzr * Fr + zr * tFr - tzi * Fi - zi * tFi;
                const double tzFi = tzr * Fi + zr * tFi + tzi * Fr + zi * tFr;
                const double *tJr = tF->Jre[i], *tJi = tF->Jim[i];
                for (k = 0; k < NQ; k++) th[k] += tJr[k] * zFr + Jr[k] * tzFr + tJi[k] * zFi + Ji[k] * tzFi;
            }
        }
        for (k = 0; k < NQ; k++) h[k] += coef * A[k];
        if (T)
            for (k = 0; k < NQ; k++) th[k] += tcoef * A[k];
        {
            const int o = link_off[i] - NL;
            int a, b;
            for (a = 0; a < link_nm[i]; a++) {
                double Md = 0.0, tMd = 0.0;
                for (b = 0; b < link_nm[i]; b++) {
                    Md += d->Mphi[(o + a) * ND + o + b] * q[link_off[i] + b];
                    if (T) tMd += d->Mphi[(o + a) * ND + o + b] * tq[link_off[i] + b];
                }
                h[link_off[i] + a] += d->V[o + a] * bi - w * w * Md;
                if (T) th[link_off[i] + a] += d->V[o + a] * tbi - 2.0 * w * tw * Md - w * w * tMd;
            }
        }
        /* a0 += z (-w^2 e - 2 w phi_e.dd) */
        nr = -w * w * er - 2.0 * w * pdd;
        ni = -w * w * ei;
        if (T) {
            tnr = -2.0 * w * tw * er - 2.0 * (tw * pdd + w * tpdd);
            tni = -2.0 * w * tw * ei - w * w * tei;
            ta0r += tzr * nr + zr * tnr - tzi * ni - zi * tni;
            ta0i += tzr * ni + zr * tni + tzi * nr + zi * tnr;
        }
        a0r += zr * nr - zi * ni;
        a0i += zr * ni + zi * nr;
    }
    for (k = 0; k < NQ; k++) h[k] += d->mp * (F->Jre[NL][k] * a0r + F->Jim[NL][k] * a0i);
    if (T)
        for (k = 0; k < NQ; k++)
            th[k] += d->mp * (tF->Jre[NL][k] * a0r + F->Jre[NL][k] * ta0r + tF->Jim[NL][k] * a0i + F->Jim[NL][k] * ta0i);
}

/* ExactKinetics.link_tips: tips[2 i], tips[2 i + 1] of link i; and, if T, their tangent along tq. */
static inline void exact_link_tips(const ArmData *d, const double *q, const double *tq, double *tips,
                                   double *ttips, const int T)
{
    double rr = 0.0, ri = 0.0, trr = 0.0, tri = 0.0;
    int i;
    for (i = 0; i < NL; i++) {
        const double a = row_dot(d->alpha + i * NQ, q), zr = cos(a), zi = sin(a);
        const double ei = link_dot(d->phi_e, q, i);
        double er = d->length[i], ter = 0.0, Hd[ND];
        if (d->fs != 0.0) {     /* the foreshortened tip l - 1/2 delta^T H(l) delta */
            link_block_apply(d->qHe + link_sq[i], q, i, Hd);
            er = d->length[i] - 0.5 * link_vec_dot(q, Hd, i);
            if (T) ter = -link_vec_dot(tq, Hd, i);
        }
        rr += zr * er - zi * ei;
        ri += zr * ei + zi * er;
        tips[2 * i] = rr;
        tips[2 * i + 1] = ri;
        if (T) {
            const double ta = row_dot(d->alpha + i * NQ, tq), tzr = -zi * ta, tzi = zr * ta;
            const double tei = link_dot(d->phi_e, tq, i);
            trr += tzr * er - tzi * ei - zi * tei;
            tri += tzr * ei + zr * tei + tzi * er;
            if (d->fs != 0.0) {
                trr += zr * ter;
                tri += zi * ter;
            }
            ttips[2 * i] = trr;
            ttips[2 * i + 1] = tri;
        }
    }
}

/* ------------------------------------------------------ the curvature energy
 * flexctl.bending.CurvatureEnergy.force / force_tangent: per link, a1 = phi'(x_g) delta,
 * a2 = phi''(x_g) delta at the rule's points, dV4/d delta = d1^T (c a1 a2^2) + d2^T (c a1^2 a2);
 * f (NQ entries, zero on the angles) and, if T, its derivative tf along tq. */
static inline void curvature_force(const ArmData *d, const double *q, const double *tq, double *f, double *tf,
                                   const int T)
{
    int i, g, a, k;
    for (k = 0; k < NQ; k++) {
        f[k] = 0.0;
        if (T) tf[k] = 0.0;
    }
    for (i = 0; i < NL; i++) {
        const int n = link_nm[i], o = link_off[i], np = (int)d->curv_n[i];
        for (g = 0; g < np; g++) {
            const double *d1 = d->cd1 + g * ND + (o - NL), *d2 = d->cd2 + g * ND + (o - NL);
            const double c = d->cc[i * ARM_CURV_POINTS + g];
            double a1 = 0.0, a2 = 0.0, f1, f2;
            for (a = 0; a < n; a++) {
                a1 += d1[a] * q[o + a];
                a2 += d2[a] * q[o + a];
            }
            f1 = c * a1 * a2 * a2;
            f2 = c * a1 * a2 * a1;
            for (a = 0; a < n; a++) f[o + a] += f1 * d1[a] + f2 * d2[a];
            if (T) {
                double t1 = 0.0, t2 = 0.0, g1, g2;
                for (a = 0; a < n; a++) {
                    t1 += d1[a] * tq[o + a];
                    t2 += d2[a] * tq[o + a];
                }
                g1 = c * (a2 * a2 * t1 + 2.0 * a1 * a2 * t2);
                g2 = c * (2.0 * a1 * a2 * t1 + a1 * a1 * t2);
                for (a = 0; a < n; a++) tf[o + a] += g1 * d1[a] + g2 * d2[a];
            }
        }
    }
}

void arm_curvature_force(const ArmModel *m, const double q[NQ], double f[NQ])
{
    curvature_force(m->d, q, NULL, f, NULL, 0);
}

/* ------------------------------------------------------------------ lanes
 * The model functions below evaluate W independent points ("lanes", W <= ARM_LANES, each with
 * its own ArmModel) side by side: arrays are entry-major, a[i * W + l] is entry i of lane l, and
 * the lane loop is innermost, so that the W dependency chains (sums, the Cholesky factor's square
 * roots and divisions) interleave in the processor. Every lane performs exactly the operations
 * of one scalar evaluation, in the same order: W = 1 *is* the scalar API (arm_mass_matrix,
 * arm_bias_forces, arm_forces, arm_forward_dynamics, arm_rhs), so there is one C copy of each
 * equation, and a lane's results do not depend on W or on the other lanes. */

/* B(q) (lower: only the lower triangle with the diagonal, all that the Cholesky factor reads):
 * A0 + cos(theta2) A1 + sin(theta2) (sum_k delta_k G_k), with c2, s2 = cos, sin of theta2. */
static inline void mass_lanes(const ArmModel *const *m, const double *q, const double *c2, const double *s2,
                              double *B, int lower, const int W)
{
    const double *A0[ARM_LANES], *A1[ARM_LANES], *G[ARM_LANES];
    int r, c, k, l;
    for (l = 0; l < W; l++) {
        A0[l] = m[l]->d->A0;
        A1[l] = m[l]->d->A1;
        G[l] = m[l]->d->G;
    }
    for (r = 0; r < NQ; r++)
        for (c = 0; c < (lower ? r + 1 : NQ); c++) {
            const int i = r * NQ + c;
            double g[ARM_LANES];
            for (l = 0; l < W; l++) g[l] = 0.0;
            for (k = 0; k < ND; k++)
                for (l = 0; l < W; l++) g[l] += q[(2 + k) * W + l] * G[l][k * NQ * NQ + i];
            for (l = 0; l < W; l++) B[i * W + l] = A0[l][i] + c2[l] * A1[l][i] + s2[l] * g[l];
        }
}

void arm_mass_matrix(const ArmModel *m, const double q[NQ], double B[NQ * NQ])
{
    double c2, s2;
    if (is_exact(m)) {
        Frames F;
        exact_frames(m->d, q, NULL, &F, NULL, 0);
        exact_mass(m->d, &F, NULL, q, NULL, B, NULL, 0, 0);
        return;
    }
    c2 = cos(q[1]);
    s2 = sin(q[1]);
    mass_lanes(&m, q, &c2, &s2, B, 0, 1);
}

/* Lane l of an entry-major array (n x W) to a plain vector, and back. */
static inline void lane_get(const double *a, int n, int l, int W, double *v)
{
    int i;
    for (i = 0; i < n; i++) v[i] = a[i * W + l];
}

static inline void lane_put(double *a, int n, int l, int W, const double *v)
{
    int i;
    for (i = 0; i < n; i++) a[i * W + l] = v[i];
}

/* B of every lane (lower triangle): the first-order lanes side by side, the exact ones each from
 * their frames F[l]. */
static inline void mass_model_lanes(const ArmModel *const *m, const double *q, const double *c2, const double *s2,
                                    const Frames *F, double *B, const int W)
{
    int l, any_first = 0;
    for (l = 0; l < W; l++)
        if (!is_exact(m[l])) any_first = 1;
    if (any_first) mass_lanes(m, q, c2, s2, B, 1, W);
    for (l = 0; l < W; l++) {
        if (!is_exact(m[l])) continue;
        if (W == 1) {
            exact_mass(m[0]->d, &F[0], NULL, q, NULL, B, NULL, 1, 0);
        } else {
            double ql[NQ], Bl[NQ * NQ];
            lane_get(q, NQ, l, W, ql);
            exact_mass(m[l]->d, &F[l], NULL, ql, NULL, Bl, NULL, 1, 0);
            lane_put(B, NQ * NQ, l, W, Bl);
        }
    }
}

static inline void bias_lanes(const ArmModel *const *m, const double *q, const double *dq, const double *c2,
                              const double *s2, double *h, const int W)
{
    /* FlexibleArm._bias. Rows of P: A1 dq, G_1 dq, ..., G_nd dq. With them
     *   B' dq              = -s2 th2' A1 dq + sum_k (c2 th2' delta_k + s2 delta_k') G_k dq
     *   d(dq^T B dq)/dth2  = dq^T (-s2 A1 + c2 sum_k delta_k G_k) dq
     *   d(dq^T B dq)/dd_k  = s2 dq^T G_k dq */
    double P[(ND + 1) * NQ * ARM_LANES], w[(ND + 1) * ARM_LANES], Pd[(ND + 1) * ARM_LANES], s[ARM_LANES];
    const double *row[ARM_LANES], *A1[ARM_LANES], *G[ARM_LANES];
    int i, j, k, l;
    for (l = 0; l < W; l++) {
        A1[l] = m[l]->d->A1;
        G[l] = m[l]->d->G;
    }
    for (k = 0; k < ND + 1; k++)
        for (j = 0; j < NQ; j++) {
            for (l = 0; l < W; l++) {
                row[l] = k == 0 ? A1[l] + j * NQ : G[l] + ((k - 1) * NQ + j) * NQ;
                s[l] = 0.0;
            }
            for (i = 0; i < NQ; i++)
                for (l = 0; l < W; l++) s[l] += row[l][i] * dq[i * W + l];
            for (l = 0; l < W; l++) P[(k * NQ + j) * W + l] = s[l];
        }
    for (l = 0; l < W; l++) w[l] = -s2[l] * dq[W + l];
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++)
            w[(k + 1) * W + l] = (c2[l] * dq[W + l]) * q[(2 + k) * W + l] + s2[l] * dq[(2 + k) * W + l];
    for (j = 0; j < NQ; j++) {            /* h = w P */
        for (l = 0; l < W; l++) s[l] = 0.0;
        for (k = 0; k < ND + 1; k++)
            for (l = 0; l < W; l++) s[l] += w[k * W + l] * P[(k * NQ + j) * W + l];
        for (l = 0; l < W; l++) h[j * W + l] = s[l];
    }
    for (k = 0; k < ND + 1; k++) {        /* Pd = P dq */
        for (l = 0; l < W; l++) s[l] = 0.0;
        for (i = 0; i < NQ; i++)
            for (l = 0; l < W; l++) s[l] += P[(k * NQ + i) * W + l] * dq[i * W + l];
        for (l = 0; l < W; l++) Pd[k * W + l] = s[l];
    }
    for (l = 0; l < W; l++) s[l] = 0.0;
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++) s[l] += q[(2 + k) * W + l] * Pd[(k + 1) * W + l];
    for (l = 0; l < W; l++) h[W + l] -= 0.5 * (c2[l] * s[l] - s2[l] * Pd[l]);
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++) h[(2 + k) * W + l] -= (0.5 * s2[l]) * Pd[(k + 1) * W + l];
}

void arm_bias_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double h[NQ])
{
    double c2, s2;
    if (is_exact(m)) {
        Frames F;
        exact_frames(m->d, q, NULL, &F, NULL, 0);
        exact_bias(m->d, &F, NULL, q, dq, NULL, NULL, h, NULL, 0);
        return;
    }
    c2 = cos(q[1]);
    s2 = sin(q[1]);
    bias_lanes(&m, q, dq, &c2, &s2, h, 1);
}

void arm_friction(const ArmModel *m, const double dq[NQ], double f[NL])
{
    int i;
    for (i = 0; i < NL; i++)
        f[i] = m->p[ARM_P_viscous1 + i] * dq[i] + m->p[ARM_P_coulomb1 + i] * tanh(dq[i] / m->p[ARM_P_coulomb_velocity]);
}

/* rhs = Q u - h - D dq - K q - f (u: NL x W; F[l]: the frames of the exact lanes). */
static inline void forces_lanes(const ArmModel *const *m, const double *q, const double *dq, const double *u,
                                const double *c2, const double *s2, const Frames *F, double *rhs, const int W)
{
    double h[NQ * ARM_LANES];
    int i, l, any_first = 0;
    for (l = 0; l < W; l++)
        if (!is_exact(m[l])) any_first = 1;
    if (any_first) bias_lanes(m, q, dq, c2, s2, h, W);
    for (l = 0; l < W; l++) {
        if (!is_exact(m[l])) continue;
        if (W == 1) {
            exact_bias(m[0]->d, &F[0], NULL, q, dq, NULL, NULL, h, NULL, 0);
        } else {
            double ql[NQ], dql[NQ], hl[NQ];
            lane_get(q, NQ, l, W, ql);
            lane_get(dq, NQ, l, W, dql);
            exact_bias(m[l]->d, &F[l], NULL, ql, dql, NULL, NULL, hl, NULL, 0);
            lane_put(h, NQ, l, W, hl);
        }
    }
    for (i = 0; i < NQ; i++)
        for (l = 0; l < W; l++)
            rhs[i * W + l] = -h[i * W + l] - m[l]->Dd[i] * dq[i * W + l] - m[l]->d->Kd[i] * q[i * W + l];
    for (l = 0; l < W; l++) {
        if (m[l]->d->curv != 0.0) {     /* the elastic force K q + dV4/dq */
            double ql[NQ], fc[NQ];
            lane_get(q, NQ, l, W, ql);
            curvature_force(m[l]->d, ql, NULL, fc, NULL, 0);
            for (i = NL; i < NQ; i++) rhs[i * W + l] -= fc[i];
        }
        for (i = 0; i < NL; i++) rhs[i * W + l] += u[i * W + l];
        if (m[l]->has_friction) {
            double v[NQ] = {0.0}, f[NL];
            for (i = 0; i < NL; i++) v[i] = dq[i * W + l];
            arm_friction(m[l], v, f);
            for (i = 0; i < NL; i++) rhs[i * W + l] -= f[i];
        }
    }
}

void arm_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], const double u[NL], double rhs[NQ])
{
    double c2 = 0.0, s2 = 0.0;
    Frames F;
    if (is_exact(m)) {
        exact_frames(m->d, q, NULL, &F, NULL, 0);
    } else {
        c2 = cos(q[1]);
        s2 = sin(q[1]);
    }
    forces_lanes(&m, q, dq, u, &c2, &s2, &F, rhs, 1);
}

/* Cholesky factor L (lower triangle, overwriting A; n x n per lane) of W symmetric matrices;
 * ok[l] = 0 where lane l is not positive definite (its factor is then meaningless). */
static inline void cholesky_lanes(double *A, const int n, int *ok, const int W)
{
    int i, j, k, l;
    double d[ARM_LANES], s[ARM_LANES];
    for (l = 0; l < W; l++) ok[l] = 1;
    for (j = 0; j < n; j++) {
        for (l = 0; l < W; l++) d[l] = A[(j * n + j) * W + l];
        for (k = 0; k < j; k++)
            for (l = 0; l < W; l++) d[l] -= A[(j * n + k) * W + l] * A[(j * n + k) * W + l];
        for (l = 0; l < W; l++) {
            if (!(d[l] > 0.0)) {
                ok[l] = 0;
                d[l] = 1.0;         /* keep the lane finite; its result is discarded */
            }
            d[l] = sqrt(d[l]);
            A[(j * n + j) * W + l] = d[l];
        }
        if (W == 1 && !ok[0]) return;
        for (i = j + 1; i < n; i++) {
            for (l = 0; l < W; l++) s[l] = A[(i * n + j) * W + l];
            for (k = 0; k < j; k++)
                for (l = 0; l < W; l++) s[l] -= A[(i * n + k) * W + l] * A[(j * n + k) * W + l];
            for (l = 0; l < W; l++) A[(i * n + j) * W + l] = s[l] / d[l];
        }
    }
}

/* Solve L L^T x = b in place per lane (b becomes x). */
static inline void cholesky_solve_lanes(const double *L, double *b, const int n, const int W)
{
    int i, k, l;
    double s[ARM_LANES];
    for (i = 0; i < n; i++) {          /* L y = b */
        for (l = 0; l < W; l++) s[l] = b[i * W + l];
        for (k = 0; k < i; k++)
            for (l = 0; l < W; l++) s[l] -= L[(i * n + k) * W + l] * b[k * W + l];
        for (l = 0; l < W; l++) b[i * W + l] = s[l] / L[(i * n + i) * W + l];
    }
    for (i = n - 1; i >= 0; i--) {     /* L^T x = y */
        for (l = 0; l < W; l++) s[l] = b[i * W + l];
        for (k = i + 1; k < n; k++)
            for (l = 0; l < W; l++) s[l] -= L[(k * n + i) * W + l] * b[k * W + l];
        for (l = 0; l < W; l++) b[i * W + l] = s[l] / L[(i * n + i) * W + l];
    }
}

int arm_cholesky_factor(double *A, int n)
{
    int ok;
    if (n == NQ) cholesky_lanes(A, NQ, &ok, 1);        /* constant sizes: unrolled copies */
    else if (n == ND) cholesky_lanes(A, ND, &ok, 1);
    else cholesky_lanes(A, n, &ok, 1);
    return ok;
}

void arm_cholesky_solve(const double *L, double *b, int n)
{
    if (n == NQ) cholesky_solve_lanes(L, b, NQ, 1);
    else if (n == ND) cholesky_solve_lanes(L, b, ND, 1);
    else cholesky_solve_lanes(L, b, n, 1);
}

/* Solve A x = b for symmetric positive definite A (NQ x NQ, overwritten by its
 * Cholesky factor); b is overwritten by x. Returns 0 if A is not positive definite. */
static int cholesky_solve(double A[NQ * NQ], double b[NQ])
{
    int ok;
    cholesky_lanes(A, NQ, &ok, 1);
    if (!ok) return 0;
    cholesky_solve_lanes(A, b, NQ, 1);
    return 1;
}

/* arm_forward_dynamics per lane: q, dq NQ x W, u NL x W, ddq NQ x W (written for ARM_OK lanes only). */
static inline void forward_dynamics_lanes(const ArmModel *const *m, const double *q, const double *dq,
                                          const double *u, double *ddq, ArmResult *res, const int W)
{
    double B[NQ * NQ * ARM_LANES], x[NQ * ARM_LANES], c2[ARM_LANES], s2[ARM_LANES];
    Frames F[ARM_LANES];
    int i, l, ok[ARM_LANES];
    for (l = 0; l < W; l++) {
        double ql[NQ];
        for (i = 0; i < NQ; i++) ql[i] = q[i * W + l];
        res[l] = arm_check_validity(m[l], ql);
        if (is_exact(m[l])) {
            c2[l] = s2[l] = 0.0;    /* unused */
            exact_frames(m[l]->d, ql, NULL, &F[l], NULL, 0);   /* once, for B and h */
        } else {
            c2[l] = cos(q[W + l]);  /* theta2's cosine and sine once, for B and h */
            s2[l] = sin(q[W + l]);
        }
    }
    if (W == 1 && res[0] != ARM_OK) return;
    mass_model_lanes(m, q, c2, s2, F, B, W);
    forces_lanes(m, q, dq, u, c2, s2, F, x, W);
    cholesky_lanes(B, NQ, ok, W);
    if (W > 1 || ok[0]) cholesky_solve_lanes(B, x, NQ, W);
    for (l = 0; l < W; l++) {
        if (res[l] != ARM_OK) continue;
        if (!ok[l]) {
            res[l] = ARM_NOT_POSITIVE_DEFINITE;
            for (i = 0; i < NQ; i++)
                if (!isfinite(q[i * W + l]) || !isfinite(dq[i * W + l])) res[l] = ARM_NOT_FINITE;
            for (i = 0; i < NL; i++)
                if (!isfinite(u[i * W + l])) res[l] = ARM_NOT_FINITE;
            continue;
        }
        for (i = 0; i < NQ; i++)
            if (!isfinite(x[i * W + l])) res[l] = ARM_NOT_FINITE;
        if (res[l] == ARM_OK)
            for (i = 0; i < NQ; i++) ddq[i * W + l] = x[i * W + l];
    }
}

ArmResult arm_forward_dynamics(const ArmModel *m, const double q[NQ], const double dq[NQ],
                               const double u[NL], double ddq[NQ])
{
    ArmResult r;
    forward_dynamics_lanes(&m, q, dq, u, ddq, &r, 1);
    return r;
}

/* arm_rhs per lane: x NX x W, u ARM_NU x W, dx NX x W. */
static inline void rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx,
                             ArmResult *res, const int W)
{
    double ut[NL * ARM_LANES];
    int i, l;
    for (i = 0; i < NL; i++)
        for (l = 0; l < W; l++) ut[i * W + l] = u[i * W + l] + u[(NL + i) * W + l];   /* tau + d */
    for (i = 0; i < NQ * W; i++) dx[i] = x[NQ * W + i];
    forward_dynamics_lanes(m, x, x + NQ * W, ut, dx + NQ * W, res, W);
}

#if ARM_LANES < 4
#error "ARM_LANES must be >= 4 (arm_rhs_lanes has copies for 1, 2, 3 and ARM_LANES lanes)"
#endif

void arm_rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx, ArmResult *res,
                   int W)
{
    /* a copy with a constant lane count for each W, so that the compiler unrolls the lane loops */
    switch (W) {
    case 1: rhs_lanes(m, x, u, dx, res, 1); break;
    case 2: rhs_lanes(m, x, u, dx, res, 2); break;
    case 3: rhs_lanes(m, x, u, dx, res, 3); break;
    case ARM_LANES: rhs_lanes(m, x, u, dx, res, ARM_LANES); break;
    default: if (W >= 1 && W < ARM_LANES) rhs_lanes(m, x, u, dx, res, W);
    }
}

ArmResult arm_check_validity(const ArmModel *m, const double q[NQ])
{
    double w[NL];
    int i;
    arm_tip_deflections(m, q, w);
    for (i = 0; i < NL; i++)
        if (!isfinite(w[i])) return ARM_NOT_FINITE;
    for (i = 0; i < NL; i++)
        if (fabs(w[i]) > m->d->w_max[i]) return ARM_DEFLECTION_OUT_OF_RANGE;
    return ARM_OK;
}

/* sum_j c_ij delta_ij for every link i, for c = tip values or tip slopes. */
static void link_sums(const double c[ND], const double q[NQ], double out[NL])
{
    int i;
    for (i = 0; i < NL; i++) out[i] = link_dot(c, q, i);
}

void arm_tip_deflections(const ArmModel *m, const double q[NQ], double w[NL])
{
    link_sums(m->d->phi_e, q, w);
}

void arm_tip_slopes(const ArmModel *m, const double q[NQ], double wp[NL])
{
    link_sums(m->d->dphi_e, q, wp);
}

void arm_tip_angles(const ArmModel *m, const double q[NQ], double angles[NL])
{
    double w[NL];
    int i;
    arm_tip_deflections(m, q, w);
    for (i = 0; i < NL; i++) angles[i] = q[i] + w[i] / m->d->length[i];
}

/* (re, im) complex product, as numpy computes it. */
static void cmul(double ar, double ai, double br, double bi, double *re, double *im)
{
    *re = ar * br - ai * bi;
    *im = ar * bi + ai * br;
}

void arm_link_tips(const ArmModel *m, const double q[NQ], double tips[2 * NL])
{
    /* First order (NL == 2), FlexibleArm._complex_parts / link_tips:
     * tip1 = E1 a, tip2 = E1 (a + b E2 c), E_i = exp(j theta_i),
     * a = l1 + j w1e, b = 1 + j w1e', c = l2 + j w2e. */
    double w[NL], wp[NL], e1r, e1i, e2r, e2i;
    double ar, ai, br, bi, cr, ci, tr, ti, sr, si;
    if (is_exact(m)) {
        exact_link_tips(m->d, q, NULL, tips, NULL, 0);
        return;
    }
    e1r = cos(q[0]); e1i = sin(q[0]); e2r = cos(q[1]); e2i = sin(q[1]);
    arm_tip_deflections(m, q, w);
    arm_tip_slopes(m, q, wp);
    ar = m->d->length[0]; ai = w[0];
    br = 1.0; bi = wp[0];
    cr = m->d->length[1]; ci = w[1];
    cmul(e1r, e1i, ar, ai, &tips[0], &tips[1]);
    cmul(br, bi, e2r, e2i, &tr, &ti);   /* b E2 */
    cmul(tr, ti, cr, ci, &sr, &si);     /* (b E2) c */
    cmul(e1r, e1i, ar + sr, ai + si, &tips[2], &tips[3]);
}

ArmResult arm_rhs(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU], double dx[ARM_NX])
{
    ArmResult r;
    rhs_lanes(&m, x, u, dx, &r, 1);
    return r;
}

void arm_outputs(const ArmModel *m, const double x[ARM_NX], double y[ARM_NY])
{
    /* theta, dtheta, delta, ddelta, tip (end effector), tip_angle, tip_deflection */
    double tips[2 * NL], w[NL];
    int i, n = 0;
    for (i = 0; i < NL; i++) y[n++] = x[i];
    for (i = 0; i < NL; i++) y[n++] = x[NQ + i];
    for (i = 0; i < ND; i++) y[n++] = x[NL + i];
    for (i = 0; i < ND; i++) y[n++] = x[NQ + NL + i];
    arm_link_tips(m, x, tips);
    y[n++] = tips[2 * NL - 2];
    y[n++] = tips[2 * NL - 1];
    arm_tip_deflections(m, x, w);
    for (i = 0; i < NL; i++) y[n++] = x[i] + w[i] / m->d->length[i];
    for (i = 0; i < NL; i++) y[n++] = w[i];
}

/* ------------------------------------------------------------- tangents */

void arm_mass_matrix_tangent(const ArmModel *m, const double q[NQ], const double tq[NQ], double tB[NQ * NQ])
{
    /* d/dq of A0 + c2 A1 + s2 sum_k delta_k G_k along tq */
    double c2 = cos(q[1]), s2 = sin(q[1]);
    int i, k;
    if (is_exact(m)) {
        double B[NQ * NQ];
        Frames F, tF;
        exact_frames(m->d, q, tq, &F, &tF, 1);
        exact_mass(m->d, &F, &tF, q, tq, B, tB, 0, 1);
        return;
    }
    for (i = 0; i < NQ * NQ; i++) {
        double g = 0.0, tg = 0.0;
        for (k = 0; k < ND; k++) {
            g += q[2 + k] * m->d->G[k * NQ * NQ + i];
            tg += tq[2 + k] * m->d->G[k * NQ * NQ + i];
        }
        tB[i] = tq[1] * (-s2 * m->d->A1[i] + c2 * g) + s2 * tg;
    }
}

void arm_bias_forces_tangent(const ArmModel *m, const double q[NQ], const double dq[NQ], const double tq[NQ],
                             const double tdq[NQ], double th[NQ])
{
    /* Differentiates arm_bias_forces term by term (P, w, Pd and their tangents tP, tw, tPd). */
    double c2 = cos(q[1]), s2 = sin(q[1]), tc2 = -s2 * tq[1], ts2 = c2 * tq[1];
    double P[ND + 1][NQ], tP[ND + 1][NQ], w[ND + 1], tw[ND + 1], Pd[ND + 1], tPd[ND + 1], a, ta, b, tb;
    int i, j, k;
    if (is_exact(m)) {
        double h[NQ];
        Frames F, tF;
        exact_frames(m->d, q, tq, &F, &tF, 1);
        exact_bias(m->d, &F, &tF, q, dq, tq, tdq, h, th, 1);
        return;
    }
    for (k = 0; k < ND + 1; k++)
        for (j = 0; j < NQ; j++) {
            const double *row = k == 0 ? m->d->A1 + j * NQ : m->d->G + ((k - 1) * NQ + j) * NQ;
            a = 0.0;
            ta = 0.0;
            for (i = 0; i < NQ; i++) {
                a += row[i] * dq[i];
                ta += row[i] * tdq[i];
            }
            P[k][j] = a;
            tP[k][j] = ta;
        }
    w[0] = -s2 * dq[1];
    tw[0] = -ts2 * dq[1] - s2 * tdq[1];
    for (k = 0; k < ND; k++) {
        w[k + 1] = (c2 * dq[1]) * q[2 + k] + s2 * dq[2 + k];
        tw[k + 1] = (tc2 * dq[1] + c2 * tdq[1]) * q[2 + k] + (c2 * dq[1]) * tq[2 + k]
                  + ts2 * dq[2 + k] + s2 * tdq[2 + k];
    }
    for (j = 0; j < NQ; j++) {
        a = 0.0;
        for (k = 0; k < ND + 1; k++) a += tw[k] * P[k][j] + w[k] * tP[k][j];
        th[j] = a;
    }
    for (k = 0; k < ND + 1; k++) {
        a = 0.0;
        ta = 0.0;
        for (i = 0; i < NQ; i++) {
            a += P[k][i] * dq[i];
            ta += tP[k][i] * dq[i] + P[k][i] * tdq[i];
        }
        Pd[k] = a;
        tPd[k] = ta;
    }
    b = 0.0;
    tb = 0.0;
    for (k = 0; k < ND; k++) {
        b += q[2 + k] * Pd[k + 1];
        tb += tq[2 + k] * Pd[k + 1] + q[2 + k] * tPd[k + 1];
    }
    th[1] -= 0.5 * (tc2 * b + c2 * tb - ts2 * Pd[0] - s2 * tPd[0]);
    for (k = 0; k < ND; k++) th[2 + k] -= 0.5 * (ts2 * Pd[k + 1] + s2 * tPd[k + 1]);
}

void arm_friction_tangent(const ArmModel *m, const double dq[NQ], const double tdq[NQ], double tf[NL])
{
    int i;
    for (i = 0; i < NL; i++) {
        double cv = m->p[ARM_P_coulomb_velocity], th = tanh(dq[i] / cv);
        double visc = m->p[ARM_P_viscous1 + i];
        double coul = m->p[ARM_P_coulomb1 + i];
        tf[i] = visc * tdq[i] + coul * (1.0 - th * th) * tdq[i] / cv;
    }
}

ArmResult arm_rhs_tangent(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU],
                          const double dx[ARM_NX], const double tx[ARM_NX], const double tu[ARM_NU],
                          double tdx[ARM_NX])
{
    /* dx = [dq, a] with B a = r:  B ta = tr - tB a. */
    const double *q = x, *dq = x + NQ, *tq = tx, *tdq = tx + NQ, *acc = dx + NQ;
    double B[NQ * NQ], tB[NQ * NQ], th[NQ], tf[NL], t[NQ];
    int i, j;
    (void)u;
    arm_mass_matrix(m, q, B);
    arm_mass_matrix_tangent(m, q, tq, tB);
    arm_bias_forces_tangent(m, q, dq, tq, tdq, th);
    for (i = 0; i < NQ; i++) {
        double s = -th[i] - m->Dd[i] * tdq[i] - m->d->Kd[i] * tq[i];
        for (j = 0; j < NQ; j++) s -= tB[i * NQ + j] * acc[j];
        t[i] = s;
    }
    if (m->d->curv != 0.0) {
        double fc[NQ], tfc[NQ];
        curvature_force(m->d, q, tq, fc, tfc, 1);
        for (i = NL; i < NQ; i++) t[i] -= tfc[i];
    }
    for (i = 0; i < NL; i++) t[i] += tu[i] + tu[NL + i];
    if (m->has_friction) {
        arm_friction_tangent(m, dq, tdq, tf);
        for (i = 0; i < NL; i++) t[i] -= tf[i];
    }
    if (!cholesky_solve(B, t)) return ARM_NOT_POSITIVE_DEFINITE;
    for (i = 0; i < NQ; i++) {
        tdx[i] = tdq[i];
        tdx[NQ + i] = t[i];
    }
    return ARM_OK;
}

void arm_outputs_tangent(const ArmModel *m, const double x[ARM_NX], const double tx[ARM_NX], double ty[ARM_NY])
{
    /* Everything but the end-effector position is linear in x. For the tip,
     * p = E1 (a + b E2 c) with E_i = exp(j theta_i), a = l1 + j w1e, b = 1 + j w1e', c = l2 + j w2e:
     * dp = j dth1 p + E1 (da + db E2 c + b j dth2 E2 c + b E2 dc). */
    double w[NL], wp[NL], tw[NL], twp[NL], e1r, e1i, e2r, e2i;
    double ar, ai, br, bi, cr, ci, pr, pi, sr, si, ur, ui, vr, vi, zr, zi;
    int i;
    arm_outputs(m, tx, ty);  /* the linear part, and the state outputs */
    if (is_exact(m)) {
        double tips[2 * NL], ttips[2 * NL];
        exact_link_tips(m->d, x, tx, tips, ttips, 1);
        ty[2 * NQ] = ttips[2 * NL - 2];
        ty[2 * NQ + 1] = ttips[2 * NL - 1];
        arm_tip_deflections(m, tx, tw);
        for (i = 0; i < NL; i++) ty[2 * NQ + 2 + i] = tx[i] + tw[i] / m->d->length[i];
        for (i = 0; i < NL; i++) ty[2 * NQ + 2 + NL + i] = tw[i];
        return;
    }
    e1r = cos(x[0]); e1i = sin(x[0]); e2r = cos(x[1]); e2i = sin(x[1]);
    arm_tip_deflections(m, x, w);
    arm_tip_slopes(m, x, wp);
    arm_tip_deflections(m, tx, tw);
    arm_tip_slopes(m, tx, twp);
    ar = m->d->length[0]; ai = w[0];
    br = 1.0; bi = wp[0];
    cr = m->d->length[1]; ci = w[1];
    cmul(br, bi, e2r, e2i, &ur, &ui);              /* b E2 */
    cmul(ur, ui, cr, ci, &sr, &si);                /* b E2 c */
    cmul(e1r, e1i, ar + sr, ai + si, &pr, &pi);    /* p */
    /* z = da + db E2 c + j dth2 (b E2 c) + (b E2) dc, with da = j tw1, db = j twp1, dc = j tw2 */
    cmul(e2r, e2i, cr, ci, &vr, &vi);              /* E2 c */
    zr = -twp[0] * vi - tx[1] * si - ui * tw[1];
    zi = tw[0] + twp[0] * vr + tx[1] * sr + ur * tw[1];
    cmul(e1r, e1i, zr, zi, &vr, &vi);
    ty[2 * ARM_NQ] = -tx[0] * pi + vr;
    ty[2 * ARM_NQ + 1] = tx[0] * pr + vi;
    ty[2 * ARM_NQ + 2] = tx[0] + tw[0] / m->d->length[0];
    ty[2 * ARM_NQ + 3] = tx[1] + tw[1] / m->d->length[1];
    ty[2 * ARM_NQ + 4] = tw[0];
    ty[2 * ARM_NQ + 5] = tw[1];
}

const char *arm_result_text(ArmResult r)
{
    switch (r) {
    case ARM_OK: return "ok";
    case ARM_DEFLECTION_OUT_OF_RANGE: return "tip deflection beyond the model's range";
    case ARM_NOT_POSITIVE_DEFINITE: return "B(q) is not positive definite";
    case ARM_NOT_FINITE: return "non-finite state, input or result";
    case ARM_STEP_SIZE_UNDERFLOW: return "step size underflow: the integrator cannot meet the tolerance";
    }
    return "unknown error";
}
