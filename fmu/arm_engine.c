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
#define NL CTRL_NL

/* Lane l of an entry-major array (NX x W) to and from a state vector. */
static void lane_get(const double *a, int l, int W, double x[NX])
{
    int i;
    for (i = 0; i < NX; i++) x[i] = a[i * W + l];
}

static void lane_put(double *a, int l, int W, const double x[NX])
{
    int i;
    for (i = 0; i < NX; i++) a[i * W + l] = x[i];
}

/* The plant rhs of W lanes at y; a lane's first failure goes to res[l], y's lane to bad. */
static inline void stage_lanes(const ArmModel *const *m, const double *y, const double *u, double *k, ArmResult *res,
                        double *bad, int W)
{
    ArmResult r[ARM_LANES];
    int l;
    arm_rhs_lanes(m, y, u, k, r, W);
    for (l = 0; l < W; l++)
        if (res[l] == ARM_OK && r[l] != ARM_OK) {
            double yl[NX];
            res[l] = r[l];
            lane_get(y, l, W, yl);
            lane_put(bad, l, W, yl);
        }
}

/* arm_engine_zoh_step for W lanes (x, u, bad entry-major: NX x W, ARM_NU x W, NX x W). Each lane
 * computes what the scalar step computes, in the same order; a lane that fails keeps its x and
 * gets its offending state in bad (the other lanes go on). W = 1 stops at the first failure. */
static inline void zoh_lanes(const ArmModel *const *m, double *x, const double *u, double Ts, int substeps,
                             ArmResult *res, double *bad, const int W)
{
    double h = Ts / substeps, xs[NX * ARM_LANES], k1[NX * ARM_LANES] = {0.0}, k2[NX * ARM_LANES] = {0.0},
           k3[NX * ARM_LANES] = {0.0}, k4[NX * ARM_LANES] = {0.0}, y[NX * ARM_LANES];
    int n, i, l, nw = NX * W;
    memcpy(xs, x, nw * sizeof(double));
    for (l = 0; l < W; l++) res[l] = ARM_OK;
    for (n = 0; n < substeps; n++) {
        stage_lanes(m, xs, u, k1, res, bad, W);
        if (W == 1 && res[0] != ARM_OK) return;
        for (i = 0; i < nw; i++) y[i] = xs[i] + h / 2 * k1[i];
        stage_lanes(m, y, u, k2, res, bad, W);
        if (W == 1 && res[0] != ARM_OK) return;
        for (i = 0; i < nw; i++) y[i] = xs[i] + h / 2 * k2[i];
        stage_lanes(m, y, u, k3, res, bad, W);
        if (W == 1 && res[0] != ARM_OK) return;
        for (i = 0; i < nw; i++) y[i] = xs[i] + h * k3[i];
        stage_lanes(m, y, u, k4, res, bad, W);
        if (W == 1 && res[0] != ARM_OK) return;
        for (i = 0; i < nw; i++) xs[i] = xs[i] + h / 6 * (k1[i] + 2 * (k2[i] + k3[i]) + k4[i]);
    }
    for (l = 0; l < W; l++) {
        double xl[NX];
        ArmResult r = ARM_OK;
        if (res[l] != ARM_OK) continue;
        lane_get(xs, l, W, xl);
        for (i = 0; i < NX; i++)
            if (!isfinite(xl[i])) r = ARM_NOT_FINITE;
        if (r == ARM_OK) r = arm_check_validity(m[l], xl);   /* the end state, as simulate_batch checks it */
        res[l] = r;
        if (r != ARM_OK) lane_put(bad, l, W, xl);
        else lane_put(x, l, W, xl);
    }
}

ArmResult arm_engine_zoh_step(const ArmModel *m, double x[NX], const double u[ARM_NU], double Ts, int substeps,
                              double *x_bad)
{
    double bad[NX];
    ArmResult r;
    zoh_lanes(&m, x, u, Ts, substeps, &r, bad, 1);
    if (r != ARM_OK && x_bad) memcpy(x_bad, bad, sizeof bad);
    return r;
}

static void controller_init(ArmController *c, const EngineLaw *law, const ArmData *model_data,
                            const double *model_p, const double *gains)
{
    int i, ng = ctrl_n_gains(law->kind);
    memset(c, 0, sizeof *c);
    c->kind = (CtrlKind)law->kind;
    c->decoupling = (CtrlDecoupling)law->decoupling;
    c->inputs = (CtrlNetworkInput)law->inputs;
    c->prediction = law->prediction;
    for (i = 0; i < NL; i++) c->tau_max[i] = law->tau_max[i];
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
    int next, nb, lanes;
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
        for (i = 0; i < NL; i++) qm[i] = s->quantum * rint(x[i] / s->quantum);
    if (noise)
        for (i = 0; i < ARM_ND; i++) {
            qm[NL + i] = x[NL + i] + noise[i];
            dqm[NL + i] = x[NQ + NL + i] + noise[ARM_ND + i];
        }
}

/* One run in progress on a worker's lane. */
typedef struct {
    int b, k;                       /* the run and its sample; b < 0: the lane is idle */
    ArmData data;
    ArmModel plant;
    ArmController c;
    double x[NX], z[CTRL_MAX_STATES], held[NL], u[ARM_NU];
} EngineLane;

/* Start run b on lane L. */
static void lane_start(const EngineBatch *a, EngineLane *L, int b)
{
    int i;
    L->b = b;
    L->k = 0;
    memcpy(&L->data, a->plant_data + (long)b * ARM_DATA_SIZE, sizeof L->data);
    arm_model_init_data(&L->plant, &L->data, a->plant_p + (long)b * ARM_NP);
    controller_init(&L->c, a->law, a->model, a->model_p, a->gains + (long)b * a->ng);
    memcpy(L->x, a->x0 + (long)b * NX, sizeof L->x);
    for (i = 0; i < a->nz; i++) L->z[i] = a->z0[(long)b * a->nz + i];
    for (i = 0; i < NL; i++) L->held[i] = 0.0;
    a->status[b] = ARM_OK;
    a->k_fail[b] = -1;
    fill_nan(a->x_fail + (long)b * NX, NX);
}

/* End the run on lane L (its final controller states) and leave the lane idle. */
static void lane_finish(const EngineBatch *a, EngineLane *L)
{
    int i;
    if (a->z_out)
        for (i = 0; i < a->nz; i++) a->z_out[(long)L->b * a->nz + i] = L->z[i];
    L->b = -1;
}

/* The controller's part of sample k of lane L's run: the reference at t[k] (r_samples[k] if given,
 * nt x 3 NL shared by the runs, else eq. 41 of ref); with sensors or noise the controller reads the
 * measurement (engine_measure), and with a delay the torque is applied one sample late. Records
 * the sample and sets L->u; returns 0 if the controller failed (the run then ends). */
static int lane_control(const EngineBatch *a, EngineLane *L)
{
    int b = L->b, k = L->k, nt = a->nt, i;
    long rec = (long)b * nt + k;
    double r[3 * NL], tau[NL], s[NL], qm[NQ], dqm[NQ];
    ArmResult res;
    if (a->r_samples) memcpy(r, a->r_samples + (long)k * 3 * NL, sizeof r);
    else ctrl_reference(a->t[k], a->ref, a->ref + NL, a->ref + 2 * NL, r);
    if (a->sensors || a->noise) {
        const double *nk = a->noise ? a->noise + ((long)b * nt + k) * 2 * ARM_ND : NULL;
        engine_measure(a->sensors, L->x, nk, qm, dqm);
        res = ctrl_step(&L->c, L->z, qm, dqm, r, a->Ts, tau, s);
    } else {
        res = ctrl_step(&L->c, L->z, L->x, L->x + NQ, r, a->Ts, tau, s);
    }
    if (a->q_out) memcpy(a->q_out + rec * NQ, L->x, NQ * sizeof(double));
    if (a->dq_out) memcpy(a->dq_out + rec * NQ, L->x + NQ, NQ * sizeof(double));
    if (res != ARM_OK) {
        a->status[b] = ENGINE_CONTROLLER_FAILED + (int)res;
        a->k_fail[b] = k;
        memcpy(a->x_fail + (long)b * NX, L->x, sizeof L->x);
        return 0;
    }
    if (a->sensors && a->sensors->delay)    /* apply the torque of the previous sample, keep this one */
        for (i = 0; i < NL; i++) {
            double now = tau[i];
            tau[i] = L->held[i];
            L->held[i] = now;
        }
    if (a->tau_out) memcpy(a->tau_out + rec * NL, tau, sizeof tau);
    if (a->s_out) memcpy(a->s_out + rec * NL, s, sizeof s);
    for (i = 0; i < NL; i++) {
        L->u[i] = tau[i];
        L->u[NL + i] = a->d[((long)b * NL + i) * nt + k];
    }
    return 1;
}

/* The next run of the batch, or -1 (dynamic scheduling between the threads). */
static int next_run(EngineBatch *a)
{
    int b;
    pthread_mutex_lock(&a->lock);
    b = a->next < a->nb ? a->next++ : -1;
    pthread_mutex_unlock(&a->lock);
    return b;
}

/* A worker thread: up to a->lanes runs in lockstep (one ZOH step of all of them at a time, see
 * arm_rhs_lanes), each lane taking the next run when its run ends. A run's numbers are those of
 * the scalar step whatever the lanes, the threads and the other runs. */
static void *engine_worker(void *arg)
{
    EngineBatch *a = (EngineBatch *)arg;
    EngineLane lanes[ARM_LANES];
    int l, W = a->lanes, busy = 0;
    for (l = 0; l < W; l++) {
        lanes[l].b = next_run(a);
        if (lanes[l].b >= 0) {
            lane_start(a, &lanes[l], lanes[l].b);
            busy++;
        }
    }
    while (busy > 0) {
        const ArmModel *pm[ARM_LANES];
        double X[NX * ARM_LANES], U[ARM_NU * ARM_LANES], bad[NX * ARM_LANES];
        ArmResult res[ARM_LANES];
        int act[ARM_LANES], na = 0, j, i;
        for (l = 0; l < W; l++) {
            if (lanes[l].b < 0) continue;
            if (lane_control(a, &lanes[l])) act[na++] = l;
            else lane_finish(a, &lanes[l]);
        }
        for (j = 0; j < na; j++) {
            EngineLane *L = &lanes[act[j]];
            pm[j] = &L->plant;
            lane_put(X, j, na, L->x);
            for (i = 0; i < ARM_NU; i++) U[i * na + j] = L->u[i];
        }
        if (na == ARM_LANES) zoh_lanes(pm, X, U, a->Ts, a->substeps, res, bad, ARM_LANES);
        else if (na == 1) zoh_lanes(pm, X, U, a->Ts, a->substeps, res, bad, 1);
        else if (na > 0) zoh_lanes(pm, X, U, a->Ts, a->substeps, res, bad, na);
        for (j = 0; j < na; j++) {
            EngineLane *L = &lanes[act[j]];
            if (res[j] != ARM_OK) {
                double xb[NX];
                lane_get(bad, j, na, xb);
                memcpy(a->x_fail + (long)L->b * NX, xb, sizeof xb);
                a->status[L->b] = (int)res[j];
                a->k_fail[L->b] = L->k;
                lane_finish(a, L);
                continue;
            }
            lane_get(X, j, na, L->x);
            if (++L->k == a->nt) lane_finish(a, L);
        }
        busy = 0;
        for (l = 0; l < W; l++) {
            if (lanes[l].b < 0) {
                int b = next_run(a);
                if (b >= 0) lane_start(a, &lanes[l], b);
            }
            if (lanes[l].b >= 0) busy++;
        }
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
    fill_nan(tau_out, (long)nb * nt * NL);
    fill_nan(s_out, (long)nb * nt * NL);
    a.nt = nt; a.substeps = substeps; a.ng = ctrl_n_gains(law->kind); a.nz = ctrl_n_states(law->kind);
    a.Ts = Ts; a.t = t; a.plant_data = plant_data; a.plant_p = plant_p; a.gains = gains; a.ref = ref;
    a.r_samples = r_samples; a.sensors = sensors; a.noise = noise; a.x0 = x0; a.z0 = z0; a.d = d; a.law = law; a.model = &model;
    a.model_p = model_p; a.q_out = q_out; a.dq_out = dq_out; a.tau_out = tau_out; a.s_out = s_out;
    a.z_out = z_out; a.x_fail = x_fail; a.status = status; a.k_fail = k_fail; a.next = 0; a.nb = nb;
    n = n_threads < 1 ? 1 : (n_threads > ENGINE_MAX_THREADS ? ENGINE_MAX_THREADS : n_threads);
    if (n > nb) n = nb;
    a.lanes = (nb + n - 1) / n;             /* lanes per thread: all threads busy for small batches */
    if (a.lanes > ARM_LANES) a.lanes = ARM_LANES;
    if (a.lanes < 1) a.lanes = 1;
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
    ctrl_reference(t, ref, ref + NL, ref + 2 * NL, r);
}

int engine_nl(void) { return NL; }

const char *engine_result_text(int code)
{
    if (code >= ENGINE_CONTROLLER_FAILED) return arm_result_text((ArmResult)(code - ENGINE_CONTROLLER_FAILED));
    return arm_result_text((ArmResult)code);
}
