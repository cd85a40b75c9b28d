/*
 * arm_solver.h -- integration of the plant over one communication step.
 *
 * Dormand-Prince 5(4) (the same pair as scipy's RK45) with error control:
 * a step is accepted when
 *
 *     sqrt(mean_i (e_i / (atol + rtol max(|x_i|, |x_i_new|)))^2) <= 1,
 *
 * the next step is h * min(5, max(0.2, 0.9 err^(-1/5))) (no growth right
 * after a rejection), at most h_max, and the last step of a communication
 * step is shortened to land exactly on t + H. The inputs are held constant
 * over the communication step (zero-order hold, as a co-simulation master
 * provides them). The step-size proposal is part of the solver state, so a
 * restored FMU state reproduces the trajectory bit for bit.
 */
#ifndef ARM_SOLVER_H
#define ARM_SOLVER_H

#include "arm_model.h"

typedef struct {
    double rtol;   /* relative tolerance (the FMI experiment tolerance) */
    double atol;   /* absolute tolerance, all states */
    double h_max;  /* largest internal step [s] */
    double h;      /* proposal for the next internal step; 0 = not yet chosen */
    double n_steps, n_rejected, n_rhs;  /* counters (doubles: readable as FMI reals) */
} ArmSolver;

/* Default settings (tolerances from arm_config.h). */
void arm_solver_init(ArmSolver *s);
/* Advance x over H > 0 with inputs u held constant. On failure x is left
 * unchanged and the failing state is written to x_fail (may be NULL). */
ArmResult arm_solver_advance(ArmSolver *s, const ArmModel *m, const double u[ARM_NU],
                             double x[ARM_NX], double H, double x_fail[ARM_NX]);

#endif /* ARM_SOLVER_H */
