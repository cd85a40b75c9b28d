/*
 * arm_engine.h -- the closed-loop engine: nb sampled-data runs of nt samples.
 *
 * Each run is the loop of flexctl.loops.closed_loop with a sampled-data
 * controller: at t_k the controller (arm_control.h) reads the plant state
 * and the eq. 41 reference, its torque tau_k is held over [t_k, t_k + Ts)
 * (zero-order hold) while the plant (arm_model.h, the true parameter set of
 * that run) is integrated by `substeps` classical RK4 steps with the input
 * tau_k + d_k; the controller states are updated by explicit Euler.
 *
 * A run stops at the first failure of the plant model (ARM_DEFLECTION_OUT_OF_RANGE,
 * ARM_NOT_POSITIVE_DEFINITE, ARM_NOT_FINITE: the rule of FlexibleArm) or of the
 * controller's nominal model; its records after that sample stay NaN.
 *
 * Interface: flat arrays in, flat arrays out, all row-major, no globals.
 * flexctl/engine.py is the Python binding and documents the layout.
 */
#ifndef ARM_ENGINE_H
#define ARM_ENGINE_H

#include "arm_control.h"

/* Why a run stopped, in status[b]: ARM_OK, an ArmResult of the plant, or
 * ENGINE_CONTROLLER_FAILED + the ArmResult of the controller's model. */
#define ENGINE_CONTROLLER_FAILED 16
#define ENGINE_MAX_THREADS 64

typedef struct {
    int kind, decoupling, inputs;  /* CtrlKind, CtrlDecoupling, CtrlNetworkInput */
    double prediction;             /* [s] */
    double tau_max[CTRL_NL];       /* [N m] per joint, INFINITY = none */
    double singletons[5];
} EngineLaw;

/*
 * NL = ARM_NL joints (arm_config.h).
 * nb runs, nt samples at times t[nt] (uniform, step Ts), `substeps` RK4 steps per sample.
 *   plant_data  nb x ARM_DATA_SIZE   true plant of each run (ArmData layout)
 *   plant_p     nb x ARM_NP          its tunable parameters
 *   model_data  ARM_DATA_SIZE        the controller's nominal model (shared)
 *   model_p     ARM_NP
 *   gains       nb x ctrl_n_gains    per-run gains
 *   ref         3 NL                 theta0[NL], thetaF[NL], tf[NL] of eq. 41
 *   x0          nb x ARM_NX          initial plant state [q, dq]
 *   z0          nb x nz              initial controller states
 *   d           nb x NL x nt         disturbance torques
 * out (each may be NULL to skip recording; records are NaN after a failure):
 *   q_out, dq_out  nb x nt x ARM_NQ  plant state at t_k
 *   tau_out, s_out nb x nt x NL      torque applied over [t_k, t_k+1), sliding variables
 *   z_out          nb x nz           controller states at the end (or at the failure)
 *   status         nb                ARM_OK or the failure code (see above)
 *   k_fail         nb                sample whose step failed, -1 if none
 *   x_fail         nb x ARM_NX       the state at which the model failed (NaN if none)
 * n_threads: runs are shared among this many POSIX threads (at most ENGINE_MAX_THREADS), created
 * for the call and joined before it returns; each run is computed by one thread, so the results
 * do not depend on n_threads. A thread advances up to ARM_LANES runs in lockstep (arm_rhs_lanes of
 * arm_model.h), each lane computing exactly what a run alone computes: the results depend neither
 * on the lanes nor on the other runs of the batch.
 * Returns the number of runs that failed.
 */
int arm_engine_run(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                   const double *plant_data, const double *plant_p, const double *model_data,
                   const double *model_p, const double *gains, const double *ref, const double *x0,
                   const double *z0, const double *d, double *q_out, double *dq_out, double *tau_out,
                   double *s_out, double *z_out, int *status, int *k_fail, double *x_fail, int n_threads);

/* arm_engine_run with the reference given per sample instead of eq. 41 (e.g. an input-shaped
 * reference, flexctl.shaping): r_samples is nt x 3 NL, [theta_d[NL], dtheta_d[NL], ddtheta_d[NL]] at
 * t[k], shared by the nb runs. The controller reads r_samples[k] where arm_engine_run reads
 * ctrl_reference(t[k]); nothing else differs. */
int arm_engine_run_sampled(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                           const double *plant_data, const double *plant_p, const double *model_data,
                           const double *model_p, const double *gains, const double *r_samples,
                           const double *x0, const double *z0, const double *d, double *q_out,
                           double *dq_out, double *tau_out, double *s_out, double *z_out, int *status,
                           int *k_fail, double *x_fail, int n_threads);

/* Sensor and actuator models (flexctl.sensors.SensorModel); NULL = ideal measurement.
 *   quantum  encoder resolution Delta [rad]: theta_m = Delta rint(theta / Delta); 0 = exact
 *   delay    non-zero: the torque computed at t_k is applied over [t_k+1, t_k+2), zero over [t_0, t_1)
 * The noise of arm_engine_run_sensed (nb x nt x 2 ARM_ND, NULL = none) is added to the measured
 * delta (first ARM_ND entries of a row) and ddelta (the next ARM_ND). The joint rates are exact.
 * The controller reads the measured state; the plant integrates the true one. */
typedef struct {
    double quantum;
    int delay;
} EngineSensors;

/* arm_engine_run (r_samples == NULL: eq. 41 of ref) or arm_engine_run_sampled (r_samples given,
 * ref unused) with the sensor model `sensors` and the noise array `noise` (each may be NULL).
 * tau_out records the torque applied over [t_k, t_k+1) (with a delay, the one computed at t_k-1). */
int arm_engine_run_sensed(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                          const double *plant_data, const double *plant_p, const double *model_data,
                          const double *model_p, const double *gains, const double *ref,
                          const double *r_samples, const EngineSensors *sensors, const double *noise,
                          const double *x0, const double *z0, const double *d, double *q_out,
                          double *dq_out, double *tau_out, double *s_out, double *z_out, int *status,
                          int *k_fail, double *x_fail, int n_threads);

/* The measurement (flexctl.sensors.SensorModel.measure) of x = [q, dq] with one noise row
 * (2 ARM_ND entries, or NULL): qm, dqm. */
void engine_measure(const EngineSensors *s, const double x[ARM_NX], const double *noise, double qm[ARM_NQ],
                    double dqm[ARM_NQ]);

/* One zero-order-hold plant step: x <- x after Ts with u = [tau, d] held (substeps RK4 steps).
 * Returns ARM_OK or the model failure (at an RK4 stage, or an end state out of range); on
 * failure x is unchanged and the offending state is copied to x_bad (if not NULL). */
ArmResult arm_engine_zoh_step(const ArmModel *m, double x[ARM_NX], const double u[ARM_NU], double Ts,
                              int substeps, double *x_bad);

/* Binding helpers for the C-backed python-control blocks (flexctl.engine). */
int engine_data_size(void);
int engine_n_params(void);
int engine_nq(void);
int engine_ny(void);
int engine_plant_rhs(const double *data, const double *p, const double *x, const double *u, double *dx);
void engine_plant_outputs(const double *data, const double *x, double *y);
int engine_plant_zoh(const double *data, const double *p, double *x, const double *u, double Ts, int substeps);
int engine_controller_eval(const EngineLaw *law, const double *model_data, const double *model_p,
                           const double *gains, const double *z, const double *q, const double *dq,
                           const double *r, double *tau, double *s, double *rate);
int engine_n_gains(int kind);
int engine_n_states(int kind);
/* Eq. 41 at t for ref = [theta0[NL], thetaF[NL], tf[NL]]: r = [theta_d, dtheta_d, ddtheta_d]. */
void engine_reference(double t, const double *ref, double *r);
/* The number of joints NL (ARM_NL) the library was built for. */
int engine_nl(void);
const char *engine_result_text(int code);

#endif /* ARM_ENGINE_H */
