/*
 * arm_model.h -- the C twin of flexctl/arm.py (FlexibleArm), function for function.
 *
 * Generalized coordinates q = [theta_0..theta_{NL-1}, delta of link 0, delta of link 1, ...]
 * (ARM_LINK_MODES modes per link, starting at ARM_LINK_OFFSET in q), state x = [q, dq] in the
 * order of flexctl.plant.plant_signals(), inputs u = [tau[0..NL-1], d[0..NL-1]]. The equations
 * of motion are
 *
 *     B(q) q'' + h(q, q') + D q' + K q + f(theta') = Q (tau + d).
 *
 * Two kinetic energies, chosen at run time by ArmData.model (flexctl.params.ArmParameters.model):
 *   - first order (ARM_NL == 2 only, the paper's closed form; FlexibleArm._mass/_bias):
 *         B(q) = A0 + cos(theta2) A1 + sin(theta2) sum_k delta_k G_k;
 *   - exact (any number of links; the twin of flexctl/kinetics.py, ExactKinetics): B is the Gram
 *     matrix of the origin Jacobians of the link frames plus the constant part B0, h is
 *     d'Alembert's sum of J^T a_0 over the velocity-product accelerations.
 *
 * The matrices, K and the modal data of one parameter set form an ArmData. The
 * FMU bakes its ArmData (computed by flexctl when the FMU is built) into the
 * generated header arm_data.h as arm_default_data; the closed-loop engine
 * (arm_engine.h) fills ArmData at run time, one per true plant and one per
 * controller model. arm_config.h (generated) holds the sizes and value
 * references. An ArmModel points at its ArmData and holds the tunable
 * parameters (damping ratios, joint friction), so that every instance has
 * its own. There are no globals (arm_default_data is a constant).
 *
 *   arm.py                          here
 *   FlexibleArm._mass               arm_mass_matrix (ExactKinetics.mass for the exact model)
 *   FlexibleArm._bias               arm_bias_forces (ExactKinetics.bias)
 *   FlexibleArm.friction            arm_friction
 *   FlexibleArm._forces             arm_forces
 *   FlexibleArm._accel              arm_forward_dynamics (Cholesky solve)
 *   FlexibleArm.check_validity      arm_check_validity
 *   FlexibleArm.tip_deflections     arm_tip_deflections
 *   FlexibleArm.tip_slopes          arm_tip_slopes
 *   FlexibleArm.tip_angles          arm_tip_angles
 *   FlexibleArm.link_tips           arm_link_tips
 *   FlexibleArm._damping            arm_model_update
 *   plant.py updfcn / outfcn        arm_rhs / arm_outputs
 *
 * Directional derivatives (forward mode, exact up to rounding) of the
 * model functions: the *_tangent functions take a point and a direction
 * (tq, tdq, tu) and return the derivative along it.
 */
#ifndef ARM_MODEL_H
#define ARM_MODEL_H

#include "arm_config.h"

/* Result of a model evaluation (and of the integrator, arm_solver.h). */
typedef enum {
    ARM_OK = 0,
    ARM_DEFLECTION_OUT_OF_RANGE = 1, /* |w_ie| > MAX_TIP_DEFLECTION_RATIO * l_i */
    ARM_NOT_POSITIVE_DEFINITE = 2,   /* Cholesky of B(q) failed */
    ARM_NOT_FINITE = 3,              /* non-finite state, input or result */
    ARM_STEP_SIZE_UNDERFLOW = 4      /* arm_solver: error control cannot meet the tolerance */
} ArmResult;

/* ArmData.model: which kinetic energy (ArmParameters.model). */
#define ARM_MODEL_FIRST_ORDER 0.0
#define ARM_MODEL_EXACT 1.0

/* The numbers of one parameter set (flexctl.fmu.arm_data_parts), row-major.
 * All members are doubles, so an ArmData has the memory layout of one flat double
 * array of ARM_DATA_SIZE entries in member order (flexctl.engine packs it so).
 * The members up to w_max are those of the two-link first-order ArmData of before (same
 * offsets for ARM_NL == 2); the exact model's data follow. Members of the model not in use
 * are zero. */
typedef struct {
    double A0[ARM_NQ * ARM_NQ];       /* first order: B(q) = A0 + cos(theta2) A1 + sin(theta2) sum_k delta_k G_k */
    double A1[ARM_NQ * ARM_NQ];
    double G[ARM_ND * ARM_NQ * ARM_NQ];
    double Kd[ARM_NQ];                /* diagonal of K */
    double link_mass[ARM_NL];         /* m_i = rho_i l_i (for D = 2 zeta m omega) */
    double omega[ARM_ND];             /* clamped-mass frequencies, link 0 first */
    double phi_e[ARM_ND];             /* tip values of the mode shapes */
    double dphi_e[ARM_ND];            /* tip slopes of the mode shapes */
    double length[ARM_NL];            /* l_i */
    double w_max[ARM_NL];             /* MAX_TIP_DEFLECTION_RATIO * l_i */
    double model;                     /* ARM_MODEL_FIRST_ORDER or ARM_MODEL_EXACT */
    /* exact model (ExactKinetics) */
    double B0[ARM_NQ * ARM_NQ];       /* the constant part of B */
    double alpha[ARM_NL * ARM_NQ];    /* frame angles alpha = A q, row i = link i */
    double S[ARM_NL];                 /* int rho x dx of each link */
    double mass_o[ARM_NL];            /* m_i + hub mass at link i's origin (0 hub for link 0) */
    double V[ARM_ND];                 /* int rho phi dx */
    double Mphi[ARM_ND * ARM_ND];     /* int rho phi phi^T dx, block diagonal (one block per link) */
    double mp;                        /* payload mass */
    /* the foreshortened field (ExactKinetics._short_*; exact model only, zero otherwise). Link i's
     * quadrature has quad_n[i] <= ARM_QUAD_POINTS points (x_g, rho w_g, phi(x_g), H(x_g) = int_0^x_g
     * phi' phi'^T); its H blocks are n_i x n_i, at ARM_LINK_SQ_OFFSET[i] in each point's ARM_NDD. */
    double fs;                        /* 1 if the field is foreshortened, else 0 */
    double hub[ARM_NL];               /* hub mass at link i's origin (0 for link 0) */
    double Brot[ARM_NQ * ARM_NQ];     /* rotor and payload inertias: the constant part of B */
    double quad_n[ARM_NL];            /* points of link i's quadrature */
    double qx[ARM_NL * ARM_QUAD_POINTS];      /* points on [0, l_i], row i = link i */
    double qrw[ARM_NL * ARM_QUAD_POINTS];     /* rho_i times the weights */
    double qphi[ARM_QUAD_POINTS * ARM_ND];    /* phi at point g of each link: [g * ND + mode] */
    double qH[ARM_QUAD_POINTS * ARM_NDD];     /* H(x_g): [g * NDD + ARM_LINK_SQ_OFFSET[i] + a n_i + b] */
    double qHe[ARM_NDD];                      /* H(l_i), same blocks */
    /* the curvature energy V4 = 1/2 sum_i EI_i int w_i''^2 w_i'^2 (flexctl.bending; exact model only,
     * zero otherwise): link i's Gauss rule has curv_n[i] <= ARM_CURV_POINTS points */
    double curv;                              /* 1 if the elastic force has dV4/dq, else 0 */
    double curv_n[ARM_NL];                    /* points of link i's rule */
    double cd1[ARM_CURV_POINTS * ARM_ND];     /* phi' at point g of each link: [g * ND + mode] */
    double cd2[ARM_CURV_POINTS * ARM_ND];     /* phi'' there */
    double cc[ARM_NL * ARM_CURV_POINTS];      /* EI_i times the weights, row i = link i */
} ArmData;
#define ARM_DATA_SIZE (2 * ARM_NQ * ARM_NQ + ARM_ND * ARM_NQ * ARM_NQ + ARM_NQ + 3 * ARM_ND + 3 * ARM_NL \
                       + 1 + ARM_NQ * ARM_NQ + ARM_NL * ARM_NQ + 2 * ARM_NL + ARM_ND + ARM_ND * ARM_ND + 1 \
                       + 1 + 2 * ARM_NL + ARM_NQ * ARM_NQ + 2 * ARM_NL * ARM_QUAD_POINTS \
                       + ARM_QUAD_POINTS * ARM_ND + ARM_QUAD_POINTS * ARM_NDD + ARM_NDD \
                       + 1 + ARM_NL + 2 * ARM_CURV_POINTS * ARM_ND + ARM_NL * ARM_CURV_POINTS)

/* One instance's model: its data, the tunable parameters and what depends on them. */
typedef struct {
    const ArmData *d;   /* the parameter set (arm_default_data, or an engine's) */
    double p[ARM_NP];   /* tunable parameters, indexed by ARM_P_* (arm_config.h) */
    double Dd[ARM_NQ];  /* diagonal of the modal damping matrix D */
    int has_friction;   /* any viscous or Coulomb coefficient non-zero */
} ArmModel;

/* Point at the build-time data, set the tunable parameters to their build-time values, update. */
void arm_model_init(ArmModel *m);
/* The build-time data (arm_data.h) that arm_model_init points at. */
const ArmData *arm_model_default_data(void);
/* Point at data d, set the tunable parameters to p[ARM_NP] (unchecked), update. */
void arm_model_init_data(ArmModel *m, const ArmData *d, const double p[ARM_NP]);
/* Recompute D and the friction flag after a change of m->p (FlexibleArm._damping). */
void arm_model_update(ArmModel *m);
/* Non-zero if `value` is admissible for tunable parameter k (the ArmParameters rule). */
int arm_param_valid(int k, double value);
/* Text of the rule checked by arm_param_valid, for error messages. */
const char *arm_param_rule(int k);
/* Build-time parameter k (ARM_C_*), for reading through the FMI interface. */
double arm_constant(int k);
/* Start value of tunable parameter k. */
double arm_param_default(int k);

/* B(q), row-major ARM_NQ x ARM_NQ. */
void arm_mass_matrix(const ArmModel *m, const double q[ARM_NQ], double B[ARM_NQ * ARM_NQ]);
/* h(q, dq) = B' dq - 1/2 d(dq^T B dq)/dq (Coriolis and centrifugal forces). */
void arm_bias_forces(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ], double h[ARM_NQ]);
/* Joint friction: viscous * w + coulomb * tanh(w / coulomb_velocity), w = dq[0..NL-1]. */
void arm_friction(const ArmModel *m, const double dq[ARM_NQ], double f[ARM_NL]);
/* dV4/dq of the curvature energy (flexctl.bending; zero on the angles), all zero unless ArmData.curv. */
void arm_curvature_force(const ArmModel *m, const double q[ARM_NQ], double f[ARM_NQ]);
/* rhs = Q u - h - D dq - K q - dV4/dq - f, with u = tau + d (ARM_NL entries). */
void arm_forces(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ],
                const double u[ARM_NL], double rhs[ARM_NQ]);
/* Solve B(q) ddq = arm_forces(...) by Cholesky. ddq is written only on ARM_OK. */
ArmResult arm_forward_dynamics(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ],
                               const double u[ARM_NL], double ddq[ARM_NQ]);
/* ARM_DEFLECTION_OUT_OF_RANGE if a tip deflection leaves the model's range. */
ArmResult arm_check_validity(const ArmModel *m, const double q[ARM_NQ]);

void arm_tip_deflections(const ArmModel *m, const double q[ARM_NQ], double w[ARM_NL]);
void arm_tip_slopes(const ArmModel *m, const double q[ARM_NQ], double wp[ARM_NL]);
void arm_tip_angles(const ArmModel *m, const double q[ARM_NQ], double angles[ARM_NL]);
/* Tips of every link: tips = [x_0, y_0, x_1, y_1, ...]; the last is the end effector. */
void arm_link_tips(const ArmModel *m, const double q[ARM_NQ], double tips[2 * ARM_NL]);

/* The plant block: dx = [dq, ddq] for u = [tau, d] (plant.py updfcn). */
ArmResult arm_rhs(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU], double dx[ARM_NX]);
/* The plant outputs y in plant_signals() order (plant.py outfcn). */
void arm_outputs(const ArmModel *m, const double x[ARM_NX], double y[ARM_NY]);
/* Tangents: derivative of the function along the direction marked t*. */
void arm_mass_matrix_tangent(const ArmModel *m, const double q[ARM_NQ], const double tq[ARM_NQ], double tB[ARM_NQ * ARM_NQ]);
void arm_bias_forces_tangent(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ], const double tq[ARM_NQ],
                             const double tdq[ARM_NQ], double th[ARM_NQ]);
void arm_friction_tangent(const ArmModel *m, const double dq[ARM_NQ], const double tdq[ARM_NQ], double tf[ARM_NL]);
/* Tangent of arm_rhs at (x, u) along (tx, tu); dx must hold arm_rhs(m, x, u). */
ArmResult arm_rhs_tangent(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU],
                          const double dx[ARM_NX], const double tx[ARM_NX], const double tu[ARM_NU],
                          double tdx[ARM_NX]);
/* Tangent of arm_outputs at x along tx. */
void arm_outputs_tangent(const ArmModel *m, const double x[ARM_NX], const double tx[ARM_NX], double ty[ARM_NY]);

/* Cholesky factor L (lower triangle, row-major n x n, overwriting A) of a symmetric positive
 * definite A; returns 0 if A is not positive definite. */
int arm_cholesky_factor(double *A, int n);
/* Solve L L^T x = b in place (b becomes x) with the factor of arm_cholesky_factor. */
void arm_cholesky_solve(const double *L, double *b, int n);

/* Lanes: W <= ARM_LANES evaluations of arm_rhs side by side, each with its own model m[l]:
 * x (ARM_NX x W), u (ARM_NU x W) and dx (ARM_NX x W) are entry-major, x[i * W + l] is entry i of
 * lane l; res[l] is lane l's result, dx's lane is written as arm_rhs writes it. Each lane performs
 * the operations of arm_rhs in the same order (arm_rhs is the W = 1 case), so its results equal
 * arm_rhs's bit for bit whatever W and the other lanes; the lanes only interleave in time. */
#define ARM_LANES 4     /* >= 4: arm_rhs_lanes has constant-size copies for 1, 2, 3 and ARM_LANES lanes */
void arm_rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx, ArmResult *res,
                   int W);

/* Human-readable text of a result code. */
const char *arm_result_text(ArmResult r);

#endif /* ARM_MODEL_H */
