/*
 * arm_instance.h -- what the FMI 2 and FMI 3 glue share: one instance's data
 * (a single struct, no globals), variable access by value reference,
 * logging by category, FMU state copies and the communication step.
 *
 * Value references are laid out in blocks defined by the generated
 * arm_config.h: states, inputs, outputs that are not states, state
 * derivatives, tunable parameters, solver settings, build-time constants and
 * (FMI 3) the independent variable time.
 */
#ifndef ARM_INSTANCE_H
#define ARM_INSTANCE_H

#include <stddef.h>

#include "arm_model.h"
#include "arm_solver.h"

/* Status codes, numerically equal to fmi2Status and fmi3Status. */
typedef enum {
    ARM_STATUS_OK = 0,
    ARM_STATUS_WARNING = 1,
    ARM_STATUS_DISCARD = 2,
    ARM_STATUS_ERROR = 3,
    ARM_STATUS_FATAL = 4
} ArmStatus;

/* What may be set now (the glue maps its own call-order state onto this). */
typedef enum {
    ARM_SET_BEFORE_INIT = 0,  /* instantiated: start values, parameters, inputs */
    ARM_SET_INIT = 1,         /* initialization mode: the same */
    ARM_SET_RUNNING = 2       /* stepping / ME modes: inputs and tunable parameters only */
} ArmSetPhase;

/* Everything that an FMU state holds: plain data, copied with memcpy. */
typedef struct {
    int phase;               /* the glue's call-order state */
    double time;             /* current time [s] */
    double x[ARM_NX];        /* [q, dq] */
    double u[ARM_NU];        /* [tau, d] */
    ArmModel model;          /* tunable parameters */
    ArmSolver solver;        /* tolerances and step-size proposal */
} ArmState;

typedef struct ArmInstance ArmInstance;

/* Deliver one finished log message to the importer's callback. */
typedef void ArmEmitFunction(const ArmInstance *a, ArmStatus status, const char *category,
                             const char *message);

struct ArmInstance {
    ArmState s;
    char name[128];          /* instance name (truncated copy) */
    int logging_on;          /* debug logging switched on by the importer */
    unsigned categories;     /* enabled log categories, bit ARM_CAT_* */
    ArmEmitFunction *emit;   /* set by the glue */
    int model_failed;        /* the last arm_do_step failed in the model, not on its arguments */
};

/* Fresh instance with the build-time start values. */
void arm_instance_init(ArmInstance *a, const char *name, int logging_on, ArmEmitFunction *emit);
/* Back to the start values, keeping name, logging and callback (fmiXReset). */
void arm_instance_reset(ArmInstance *a);
/* printf-style message in one category; see arm_instance.c for the filter. */
void arm_log(const ArmInstance *a, ArmStatus status, int category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* fmiXSetDebugLogging: on/off, and the categories to enable (all if n == 0). */
ArmStatus arm_set_debug_logging(ArmInstance *a, int on, size_t n, const char *const categories[]);

/* Get / set reals by value reference. Setting validates every value first:
 * on any error nothing is changed. */
ArmStatus arm_get_real(ArmInstance *a, const unsigned vr[], size_t n, double values[]);
ArmStatus arm_set_real(ArmInstance *a, const unsigned vr[], size_t n, const double values[],
                       ArmSetPhase phase);

/* Model exchange: states, time and derivatives. */
ArmStatus arm_set_time(ArmInstance *a, double time);
ArmStatus arm_set_states(ArmInstance *a, const double x[], size_t n);
ArmStatus arm_get_states(ArmInstance *a, double x[], size_t n);
ArmStatus arm_get_derivatives(ArmInstance *a, double dx[], size_t n);
ArmStatus arm_get_nominals(ArmInstance *a, double nominals[], size_t n);
/* Check the state at the end of initialization (model validity). */
ArmStatus arm_check_state(ArmInstance *a);

/* Co-simulation: advance from `t` (must be the instance's time) by H > 0. */
ArmStatus arm_do_step(ArmInstance *a, double t, double H);
/* Experiment tolerance (fmi2SetupExperiment / fmi3EnterInitializationMode). */
ArmStatus arm_set_tolerance(ArmInstance *a, double tolerance);

/* FMU state serialization: a header (magic, size, GUID) and the ArmState. */
size_t arm_serialized_size(void);
void arm_serialize(const ArmState *state, unsigned char *bytes);
ArmStatus arm_deserialize(const ArmInstance *a, const unsigned char *bytes, size_t size, ArmState *state);

#endif /* ARM_INSTANCE_H */
