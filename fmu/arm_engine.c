/*
 * arm_engine.c -- the closed-loop engine; see arm_engine.h.
 *
 * The zero-order-hold step mirrors flexctl.loops.zoh_plant (classical RK4 on
 * x = [q, dq], operand order kept), the sample loop mirrors the numpy
 * fallback of flexctl.loops.simulate_batch.
 */
#include <math.h>
#include <pthread.h>
#include <string.h>

#include "arm_engine.h"

#define NQ ARM_NQ
#define NX ARM_NX

/* Evaluate the plant rhs at y; on failure keep y in x_bad (if given). */
#define STAGE(y, k) do { if ((r = arm_rhs(m, y, u, k)) != ARM_OK) goto fail_at_##k; } while (0)

ArmResult arm_engine_zoh_step(const ArmModel *m, double x[NX], const double u[ARM_NU], double Ts, int substeps,
                              double *x_bad)
{
    double h = Ts / substeps, xs[NX], k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    ArmResult r;
    int n, i;
    memcpy(xs, x, sizeof xs);
    for (n = 0; n < substeps; n++) {
        STAGE(xs, k1);
        for (i = 0; i < NX; i++) y[i] = xs[i] + h / 2 * k1[i];
        STAGE(y, k2);
        for (i = 0; i < NX; i++) y[i] = xs[i] + h / 2 * k2[i];
        STAGE(y, k3);
        for (i = 0; i < NX; i++) y[i] = xs[i] + h * k3[i];
        STAGE(y, k4);
        for (i = 0; i < NX; i++) xs[i] = xs[i] + h / 6 * (k1[i] + 2 * (k2[i] + k3[i]) + k4[i]);
    }
    r = ARM_OK;
    for (i = 0; i < NX; i++)
        if (!isfinite(xs[i])) r = ARM_NOT_FINITE;
    if (r == ARM_OK) r = arm_check_validity(m, xs);   /* the end state, as simulate_batch checks it */
    if (r != ARM_OK) {
        if (x_bad) memcpy(x_bad, xs, sizeof xs);
        return r;
    }
    memcpy(x, xs, sizeof xs);
    return ARM_OK;
fail_at_k1:
    if (x_bad) memcpy(x_bad, xs, sizeof xs);
    return r;
fail_at_k2:
fail_at_k3:
fail_at_k4:
    if (x_bad) memcpy(x_bad, y, sizeof y);
    return r;
}
#undef STAGE

static void controller_init(ArmController *c, const EngineLaw *law, const ArmData *model_data,
                            const double *model_p, const double *gains)
{
    int i, ng = ctrl_n_gains(law->kind);
    memset(c, 0, sizeof *c);
    c->kind = (CtrlKind)law->kind;
    c->decoupling = (CtrlDecoupling)law->decoupling;
    c->inputs = (CtrlNetworkInput)law->inputs;
    c->prediction = law->prediction;
    c->tau_max[0] = law->tau_max[0];
    c->tau_max[1] = law->tau_max[1];
    for (i = 0; i < 5; i++) c->singletons[i] = law->singletons[i];
    for (i = 0; i < ng; i++) c->g[i] = gains[i];
    arm_model_init_data(&c->model, model_data, model_p);
}

static void fill_nan(double *a, long n)
{
    long i;
    if (a)
        for (i = 0; i < n; i++) a[i] = NAN;
}

/* Everything one batch call needs; each run reads it and writes only its own records. */
typedef struct {
    int nt, substeps, ng, nz;
    double Ts;
    const double *t, *plant_data, *plant_p, *gains, *ref, *r_samples, *x0, *z0, *d, *noise;
    const EngineLaw *law;
    const EngineSensors *sensors;
    const ArmData *model;
    const double *model_p;
    double *q_out, *dq_out, *tau_out, *s_out, *z_out, *x_fail;
    int *status, *k_fail;
    /* work sharing between threads */
    pthread_mutex_t lock;
    int next, nb;
} EngineBatch;

void engine_measure(const EngineSensors *s, const double x[NX], const double *noise, double qm[NQ],
                    double dqm[NQ])
{
    int i;
    for (i = 0; i < NQ; i++) {
        qm[i] = x[i];
        dqm[i] = x[NQ + i];
    }
    if (s && s->quantum > 0.0)
        for (i = 0; i < 2; i++) qm[i] = s->quantum * rint(x[i] / s->quantum);
    if (noise)
        for (i = 0; i < ARM_ND; i++) {
            qm[2 + i] = x[2 + i] + noise[i];
            dqm[2 + i] = x[NQ + 2 + i] + noise[ARM_ND + i];
        }
}

/* Run b of the batch: the reference at t[k] is r_samples[k] if given (nt x 6, shared by
 * the runs), else eq. 41 of ref. With sensors or noise, the controller reads the measurement
 * (engine_measure) and, with a delay, the torque is applied one sample late. */
static void engine_run_one(const EngineBatch *a, int b)
{
    int k, i, nt = a->nt, nz = a->nz;
    ArmData data;
    ArmModel plant;
    ArmController c;
    double x[NX], z[CTRL_MAX_STATES], u[ARM_NU], r[6], tau[2], s[2], qm[NQ], dqm[NQ], held[2] = {0.0, 0.0};
    const double *db = a->d + (long)b * 2 * nt;
    const double *noise_b = a->noise ? a->noise + (long)b * nt * 2 * ARM_ND : NULL;
    int sensed = a->sensors != NULL || a->noise != NULL, delay = a->sensors != NULL && a->sensors->delay;
    memcpy(&data, a->plant_data + (long)b * ARM_DATA_SIZE, sizeof data);
    arm_model_init_data(&plant, &data, a->plant_p + (long)b * ARM_NP);
    controller_init(&c, a->law, a->model, a->model_p, a->gains + (long)b * a->ng);
    memcpy(x, a->x0 + (long)b * NX, sizeof x);
    for (i = 0; i < nz; i++) z[i] = a->z0[(long)b * nz + i];
    a->status[b] = ARM_OK;
    a->k_fail[b] = -1;
    fill_nan(a->x_fail + (long)b * NX, NX);
    for (k = 0; k < nt; k++) {
        long rec = (long)b * nt + k;
        ArmResult res;
        if (a->r_samples) memcpy(r, a->r_samples + (long)k * 6, sizeof r);
        else ctrl_reference(a->t[k], a->ref, a->ref + 2, a->ref + 4, r);
        if (sensed) {
            engine_measure(a->sensors, x, noise_b ? noise_b + (long)k * 2 * ARM_ND : NULL, qm, dqm);
            res = ctrl_step(&c, z, qm, dqm, r, a->Ts, tau, s);
        } else {
            res = ctrl_step(&c, z, x, x + NQ, r, a->Ts, tau, s);
        }
        if (a->q_out) memcpy(a->q_out + rec * NQ, x, NQ * sizeof(double));
        if (a->dq_out) memcpy(a->dq_out + rec * NQ, x + NQ, NQ * sizeof(double));
        if (res != ARM_OK) {
            a->status[b] = ENGINE_CONTROLLER_FAILED + (int)res;
            a->k_fail[b] = k;
            memcpy(a->x_fail + (long)b * NX, x, sizeof x);
            break;
        }
        if (delay) {            /* apply the torque of the previous sample, keep this one */
            double t0 = tau[0], t1 = tau[1];
            tau[0] = held[0];
            tau[1] = held[1];
            held[0] = t0;
            held[1] = t1;
        }
        if (a->tau_out) memcpy(a->tau_out + rec * 2, tau, sizeof tau);
        if (a->s_out) memcpy(a->s_out + rec * 2, s, sizeof s);
        u[0] = tau[0];
        u[1] = tau[1];
        u[2] = db[k];
        u[3] = db[nt + k];
        res = arm_engine_zoh_step(&plant, x, u, a->Ts, a->substeps, a->x_fail + (long)b * NX);
        if (res != ARM_OK) {
            a->status[b] = (int)res;
            a->k_fail[b] = k;
            break;
        }
    }
    if (a->z_out)
        for (i = 0; i < nz; i++) a->z_out[(long)b * nz + i] = z[i];
}

/* A worker thread: takes the next run until none is left (dynamic scheduling). */
static void *engine_worker(void *arg)
{
    EngineBatch *a = (EngineBatch *)arg;
    for (;;) {
        int b;
        pthread_mutex_lock(&a->lock);
        b = a->next++;
        pthread_mutex_unlock(&a->lock);
        if (b >= a->nb) break;
        engine_run_one(a, b);
    }
    return NULL;
}

/* The batch on n_threads threads, created for this call and joined before it returns (no thread
 * outlives the call, so a process that forks later, e.g. a process pool, inherits none). */
static int engine_run(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                      const double *plant_data, const double *plant_p, const double *model_data,
                      const double *model_p, const double *gains, const double *ref, const double *r_samples,
                      const EngineSensors *sensors, const double *noise,
                      const double *x0, const double *z0, const double *d, double *q_out, double *dq_out,
                      double *tau_out, double *s_out, double *z_out, int *status, int *k_fail, double *x_fail,
                      int n_threads)
{
    EngineBatch a;
    ArmData model;
    pthread_t threads[ENGINE_MAX_THREADS];
    int b, n, started = 0, failed = 0;
    memcpy(&model, model_data, sizeof model);
    fill_nan(q_out, (long)nb * nt * NQ);
    fill_nan(dq_out, (long)nb * nt * NQ);
    fill_nan(tau_out, (long)nb * nt * 2);
    fill_nan(s_out, (long)nb * nt * 2);
    a.nt = nt; a.substeps = substeps; a.ng = ctrl_n_gains(law->kind); a.nz = ctrl_n_states(law->kind);
    a.Ts = Ts; a.t = t; a.plant_data = plant_data; a.plant_p = plant_p; a.gains = gains; a.ref = ref;
    a.r_samples = r_samples; a.sensors = sensors; a.noise = noise; a.x0 = x0; a.z0 = z0; a.d = d; a.law = law; a.model = &model;
    a.model_p = model_p; a.q_out = q_out; a.dq_out = dq_out; a.tau_out = tau_out; a.s_out = s_out;
    a.z_out = z_out; a.x_fail = x_fail; a.status = status; a.k_fail = k_fail; a.next = 0; a.nb = nb;
    n = n_threads < 1 ? 1 : (n_threads > ENGINE_MAX_THREADS ? ENGINE_MAX_THREADS : n_threads);
    if (n > nb) n = nb;
    pthread_mutex_init(&a.lock, NULL);
    for (b = 1; b < n; b++)       /* the calling thread is worker 0 */
        if (pthread_create(&threads[started], NULL, engine_worker, &a) == 0) started++;
    engine_worker(&a);
    for (b = 0; b < started; b++) pthread_join(threads[b], NULL);
    pthread_mutex_destroy(&a.lock);
    for (b = 0; b < nb; b++)
        if (status[b] != ARM_OK) failed++;
    return failed;
}

int arm_engine_run(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                   const double *plant_data, const double *plant_p, const double *model_data,
                   const double *model_p, const double *gains, const double *ref, const double *x0,
                   const double *z0, const double *d, double *q_out, double *dq_out, double *tau_out,
                   double *s_out, double *z_out, int *status, int *k_fail, double *x_fail, int n_threads)
{
    return engine_run(nb, nt, t, Ts, substeps, law, plant_data, plant_p, model_data, model_p, gains, ref, NULL,
                      NULL, NULL, x0, z0, d, q_out, dq_out, tau_out, s_out, z_out, status, k_fail, x_fail, n_threads);
}

int arm_engine_run_sampled(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                           const double *plant_data, const double *plant_p, const double *model_data,
                           const double *model_p, const double *gains, const double *r_samples,
                           const double *x0, const double *z0, const double *d, double *q_out,
                           double *dq_out, double *tau_out, double *s_out, double *z_out, int *status,
                           int *k_fail, double *x_fail, int n_threads)
{
    return engine_run(nb, nt, t, Ts, substeps, law, plant_data, plant_p, model_data, model_p, gains, NULL,
                      r_samples, NULL, NULL, x0, z0, d, q_out, dq_out, tau_out, s_out, z_out, status, k_fail, x_fail,
                      n_threads);
}

int arm_engine_run_sensed(int nb, int nt, const double *t, double Ts, int substeps, const EngineLaw *law,
                          const double *plant_data, const double *plant_p, const double *model_data,
                          const double *model_p, const double *gains, const double *ref,
                          const double *r_samples, const EngineSensors *sensors, const double *noise,
                          const double *x0, const double *z0, const double *d, double *q_out,
                          double *dq_out, double *tau_out, double *s_out, double *z_out, int *status,
                          int *k_fail, double *x_fail, int n_threads)
{
    return engine_run(nb, nt, t, Ts, substeps, law, plant_data, plant_p, model_data, model_p, gains,
                      r_samples ? NULL : ref, r_samples, sensors, noise, x0, z0, d, q_out, dq_out, tau_out,
                      s_out, z_out, status, k_fail, x_fail, n_threads);
}

/* ------------------------------------------------------------ binding helpers */
int engine_data_size(void) { return ARM_DATA_SIZE; }
int engine_n_params(void) { return ARM_NP; }
int engine_nq(void) { return NQ; }
int engine_ny(void) { return ARM_NY; }
int engine_n_gains(int kind) { return ctrl_n_gains(kind); }
int engine_n_states(int kind) { return ctrl_n_states(kind); }

/* The flat arrays of the binding are copied into typed structs (no aliasing through casts). */
int engine_plant_rhs(const double *data, const double *p, const double *x, const double *u, double *dx)
{
    ArmData d;
    ArmModel m;
    memcpy(&d, data, sizeof d);
    arm_model_init_data(&m, &d, p);
    return (int)arm_rhs(&m, x, u, dx);
}

void engine_plant_outputs(const double *data, const double *x, double *y)
{
    ArmData d;
    ArmModel m;
    memcpy(&d, data, sizeof d);
    m.d = &d;
    arm_outputs(&m, x, y);
}

int engine_plant_zoh(const double *data, const double *p, double *x, const double *u, double Ts, int substeps)
{
    ArmData d;
    ArmModel m;
    memcpy(&d, data, sizeof d);
    arm_model_init_data(&m, &d, p);
    return (int)arm_engine_zoh_step(&m, x, u, Ts, substeps, NULL);
}

int engine_controller_eval(const EngineLaw *law, const double *model_data, const double *model_p,
                           const double *gains, const double *z, const double *q, const double *dq,
                           const double *r, double *tau, double *s, double *rate)
{
    ArmData d;
    ArmController c;
    memcpy(&d, model_data, sizeof d);
    controller_init(&c, law, &d, model_p, gains);
    return (int)ctrl_evaluate(&c, z, q, dq, r, tau, s, rate);
}

void engine_reference(double t, const double *ref, double *r)
{
    ctrl_reference(t, ref, ref + 2, ref + 4, r);
}

const char *engine_result_text(int code)
{
    if (code >= ENGINE_CONTROLLER_FAILED) return arm_result_text((ArmResult)(code - ENGINE_CONTROLLER_FAILED));
    return arm_result_text((ArmResult)code);
}
