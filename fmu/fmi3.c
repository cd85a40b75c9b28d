/*
 * fmi3.c -- FMI 3.0 glue (Model Exchange and Co-Simulation) around the arm
 * model. Only call order, argument checks, logging and state copies here;
 * the physics is in arm_model.c, the integrator in arm_solver.c.
 *
 * Every function declared by fmi3Functions.h is exported, without prefix.
 * Scheduled execution, event mode in co-simulation, clocks, configuration
 * mode and variable types other than Float64 are not provided: those
 * functions log why and return fmi3Error. Model exchange has no events:
 * no event indicators, no time events, fmi3UpdateDiscreteStates reports
 * nothing to do. A rejected call (wrong call order, bad argument,
 * non-finite value) returns fmi3Error and changes nothing; a failing model
 * evaluation inside fmi3DoStep puts the instance into its error state, left
 * by fmi3SetFMUState or fmi3Reset.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "arm_instance.h"

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_STEP = 1 << 2,        /* CS: step mode */
    S_TERMINATED = 1 << 3,
    S_ERROR = 1 << 4,
    S_EVENT = 1 << 5,       /* ME: event mode */
    S_CONTINUOUS = 1 << 6   /* ME: continuous-time mode */
};
#define S_ME (S_EVENT | S_CONTINUOUS)
#define S_RUNNING (S_STEP | S_ME)
#define S_ANY (S_INSTANTIATED | S_INIT | S_RUNNING | S_TERMINATED | S_ERROR)

typedef enum { TYPE_ME, TYPE_CS } InstanceType;

typedef struct {
    ArmInstance a;  /* must stay first */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    InstanceType type;
} Instance;

static const char *const phase_names[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                          "error", "event mode", "continuous-time mode", NULL};

static void emit3(const ArmInstance *a, ArmStatus status, const char *category, const char *message)
{
    const Instance *c = (const Instance *)a;
    if (c->logger) c->logger(c->env, (fmi3Status)status, category, message);
}

static void *alloc3(const ArmInstance *a, size_t size)
{
    (void)a;
    return malloc(size);
}

static void free3(const ArmInstance *a, void *memory)
{
    (void)a;
    free(memory);
}

static Instance *enter(fmi3Instance instance, const char *function, int allowed)
{
    Instance *c = (Instance *)instance;
    return c && arm_call_allowed(&c->a, function, allowed) ? c : NULL;
}

static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *why)
{
    if (instance) arm_unsupported(&((Instance *)instance)->a, function, why);
    return fmi3Error;
}

static fmi3Status check_sizes(Instance *c, const char *function, size_t nvr, size_t nvalues)
{
    if (nvr == nvalues) return fmi3OK;
    arm_log(&c->a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "%s: %u value references but %u values (all variables are scalars)", function, (unsigned)nvr,
            (unsigned)nvalues);
    return fmi3Error;
}

/* ------------------------------------------------------------------ common */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *c = enter(instance, "fmi3SetDebugLogging", S_ANY);
    if (!c) return fmi3Error;
    return (fmi3Status)arm_set_debug_logging(&c->a, loggingOn, nCategories, categories);
}

/* Checks shared by both instantiate functions; NULL on success, else the reason. */
static const char *instantiate_problem(fmi3String instanceName, fmi3String instantiationToken)
{
    if (!instanceName || !instanceName[0]) return "instanceName must be a non-empty string";
    if (!instantiationToken || strcmp(instantiationToken, ARM_GUID) != 0)
        return "instantiationToken does not match this FMU (" ARM_GUID ")";
    return NULL;
}

static Instance *new_instance(fmi3String instanceName, fmi3Boolean loggingOn, InstanceType type,
                              fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage, const char *function)
{
    Instance *c = (Instance *)calloc(1, sizeof *c);
    if (!c) {
        if (logMessage) logMessage(env, fmi3Fatal, "logStatusFatal", "out of memory");
        return NULL;
    }
    c->env = env;
    c->logger = logMessage;
    c->type = type;
    arm_instance_init(&c->a, instanceName, loggingOn, emit3);
    c->a.alloc = alloc3;
    c->a.release = free3;
    c->a.phase_names = phase_names;
    c->a.s.phase = S_INSTANTIATED;
    arm_log(&c->a, ARM_STATUS_OK, ARM_CAT_logCalls, "%s(%s)", function, instanceName);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    const char *problem = instantiate_problem(instanceName, instantiationToken);
    (void)resourcePath; (void)visible;
    if (!problem && !ARM_HAS_MODEL_EXCHANGE)
        problem = "this FMU is co-simulation only (a sampled-data block)";
    if (problem) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", problem);
        return NULL;
    }
    return new_instance(instanceName, loggingOn, TYPE_ME, instanceEnvironment, logMessage,
                        "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    const char *problem = instantiate_problem(instanceName, instantiationToken);
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!problem && (eventModeUsed || nRequiredIntermediateVariables > 0))
        problem = "event mode and intermediate variables are not supported (hasEventMode and "
                  "providesIntermediateUpdate are false)";
    if (problem) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", problem);
        return NULL;
    }
    return new_instance(instanceName, loggingOn, TYPE_CS, instanceEnvironment, logMessage,
                        "fmi3InstantiateCoSimulation");
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: not supported (co-simulation only)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!c) return;
    arm_log(&c->a, ARM_STATUS_OK, ARM_CAT_logCalls, "fmi3FreeInstance");
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *c = enter(instance, "fmi3EnterInitializationMode", S_INSTANTIATED);
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) return fmi3Error;
    if (toleranceDefined && arm_set_tolerance(&c->a, tolerance) != ARM_STATUS_OK) return fmi3Error;
    if (arm_set_time(&c->a, startTime) != ARM_STATUS_OK) return fmi3Error;
    c->a.s.phase = S_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = enter(instance, "fmi3ExitInitializationMode", S_INIT);
    if (!c) return fmi3Error;
    if (arm_check_state(&c->a) != ARM_STATUS_OK) return fmi3Error;
    c->a.s.phase = c->type == TYPE_ME ? S_EVENT : S_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (c && c->type == TYPE_CS) return unsupported(instance, "fmi3EnterEventMode", "hasEventMode is false");
    c = enter(instance, "fmi3EnterEventMode", S_ME);
    if (!c) return fmi3Error;
    c->a.s.phase = S_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = enter(instance, "fmi3Terminate", S_RUNNING);
    if (!c) return fmi3Error;
    c->a.s.phase = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *c = enter(instance, "fmi3Reset", S_ANY);
    if (!c) return fmi3Error;
    arm_instance_reset(&c->a);
    c->a.s.phase = S_INSTANTIATED;
    return fmi3OK;
}

/* --------------------------------------------------------------- variables */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    Instance *c = enter(instance, "fmi3GetFloat64", S_ANY);
    if (!c || check_sizes(c, "fmi3GetFloat64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)arm_get_real(&c->a, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    Instance *c = enter(instance, "fmi3SetFloat64", S_INSTANTIATED | S_INIT | S_RUNNING);
    if (!c || check_sizes(c, "fmi3SetFloat64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)arm_set_real(&c->a, valueReferences, nValueReferences, values,
                                    c->a.s.phase & S_RUNNING ? ARM_SET_RUNNING : ARM_SET_INIT);
}

/* The FMU has Float64 variables only: the other types accept empty requests. */
static fmi3Status no_variables(fmi3Instance instance, const char *function, size_t nvr, int allowed)
{
    Instance *c = enter(instance, function, allowed);
    return c ? (fmi3Status)arm_no_variables(&c->a, function, nvr) : fmi3Error;
}

#define S_SETTABLE (S_INSTANTIATED | S_INIT | S_RUNNING)
#define NO_GETTER(name, type)                                                                              \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[],                    \
                    size_t nValueReferences, type values[], size_t nValues)                               \
    {                                                                                                      \
        (void)valueReferences; (void)values; (void)nValues;                                                \
        return no_variables(instance, #name, nValueReferences, S_ANY);                                     \
    }
#define NO_SETTER(name, type)                                                                              \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[],                    \
                    size_t nValueReferences, const type values[], size_t nValues)                         \
    {                                                                                                      \
        (void)valueReferences; (void)values; (void)nValues;                                                \
        return no_variables(instance, #name, nValueReferences, S_SETTABLE);                                \
    }

NO_GETTER(fmi3GetFloat32, fmi3Float32)
NO_GETTER(fmi3GetInt8, fmi3Int8)
NO_GETTER(fmi3GetUInt8, fmi3UInt8)
NO_GETTER(fmi3GetInt16, fmi3Int16)
NO_GETTER(fmi3GetUInt16, fmi3UInt16)
NO_GETTER(fmi3GetInt32, fmi3Int32)
NO_GETTER(fmi3GetUInt32, fmi3UInt32)
NO_GETTER(fmi3GetInt64, fmi3Int64)
NO_GETTER(fmi3GetUInt64, fmi3UInt64)
NO_GETTER(fmi3GetBoolean, fmi3Boolean)
NO_GETTER(fmi3GetString, fmi3String)
NO_SETTER(fmi3SetFloat32, fmi3Float32)
NO_SETTER(fmi3SetInt8, fmi3Int8)
NO_SETTER(fmi3SetUInt8, fmi3UInt8)
NO_SETTER(fmi3SetInt16, fmi3Int16)
NO_SETTER(fmi3SetUInt16, fmi3UInt16)
NO_SETTER(fmi3SetInt32, fmi3Int32)
NO_SETTER(fmi3SetUInt32, fmi3UInt32)
NO_SETTER(fmi3SetInt64, fmi3Int64)
NO_SETTER(fmi3SetUInt64, fmi3UInt64)
NO_SETTER(fmi3SetBoolean, fmi3Boolean)
NO_SETTER(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3GetBinary", nValueReferences, S_ANY);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3SetBinary", nValueReferences, S_SETTABLE);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    return no_variables(instance, "fmi3GetClock", nValueReferences, S_ANY);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    return no_variables(instance, "fmi3SetClock", nValueReferences, S_SETTABLE);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies", "see ModelStructure in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies", "see ModelStructure in modelDescription.xml");
}

/* --------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = enter(instance, "fmi3GetFMUState", S_ANY);
    return c ? (fmi3Status)arm_get_fmu_state(&c->a, FMUState) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *c = enter(instance, "fmi3SetFMUState", S_ANY);
    return c ? (fmi3Status)arm_set_fmu_state(&c->a, FMUState) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = enter(instance, "fmi3FreeFMUState", S_ANY);
    if (!c) return fmi3Error;
    arm_free_fmu_state(&c->a, FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    Instance *c = enter(instance, "fmi3SerializedFMUStateSize", S_ANY);
    (void)FMUState;
    return c ? (fmi3Status)arm_serialized_state_size(&c->a, size) : fmi3Error;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    Instance *c = enter(instance, "fmi3SerializeFMUState", S_ANY);
    return c ? (fmi3Status)arm_serialize_fmu_state(&c->a, FMUState, serializedState, size) : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    Instance *c = enter(instance, "fmi3DeserializeFMUState", S_ANY);
    return c ? (fmi3Status)arm_deserialize_fmu_state(&c->a, serializedState, size, FMUState) : fmi3Error;
}

/* ------------------------------------------------------------ derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    Instance *c = enter(instance, "fmi3GetDirectionalDerivative", S_INIT | S_RUNNING | S_TERMINATED | S_ERROR);
    if (!c || check_sizes(c, "fmi3GetDirectionalDerivative", nKnowns, nSeed) != fmi3OK
        || check_sizes(c, "fmi3GetDirectionalDerivative", nUnknowns, nSensitivity) != fmi3OK)
        return fmi3Error;
    return (fmi3Status)arm_directional_derivative(&c->a, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

/* ------------------------------------------- configuration mode and clocks */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EvaluateDiscreteStates", "the FMU has no discrete states");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    Instance *c = enter(instance, "fmi3UpdateDiscreteStates", S_EVENT);
    if (!c) return fmi3Error;
    /* no discrete states, no events: nothing to do */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------- model exchange */

static Instance *enter_me(fmi3Instance instance, const char *function, int allowed)
{
    Instance *c = enter(instance, function, allowed);
    if (c && c->type != TYPE_ME) {
        arm_log(&c->a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s: only for model-exchange instances", function);
        return NULL;
    }
    return c;
}

#define S_ME_READ (S_INIT | S_ME | S_TERMINATED | S_ERROR)

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    Instance *c = enter_me(instance, "fmi3EnterContinuousTimeMode", S_EVENT);
    if (!c) return fmi3Error;
    c->a.s.phase = S_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    Instance *c = enter_me(instance, "fmi3CompletedIntegratorStep", S_CONTINUOUS);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    Instance *c = enter_me(instance, "fmi3SetTime", S_ME);
    return c ? (fmi3Status)arm_set_time(&c->a, time) : fmi3Error;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    Instance *c = enter_me(instance, "fmi3SetContinuousStates", S_ME);
    return c ? (fmi3Status)arm_set_states(&c->a, continuousStates, nContinuousStates) : fmi3Error;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    Instance *c = enter_me(instance, "fmi3GetContinuousStateDerivatives", S_ME_READ);
    return c ? (fmi3Status)arm_get_derivatives(&c->a, derivatives, nContinuousStates) : fmi3Error;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    Instance *c = enter_me(instance, "fmi3GetEventIndicators", S_ME_READ);
    (void)eventIndicators;
    if (!c) return fmi3Error;
    return (fmi3Status)arm_no_variables(&c->a, "fmi3GetEventIndicators (the model has no event indicators)",
                                        nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Instance *c = enter_me(instance, "fmi3GetContinuousStates", S_ME_READ);
    return c ? (fmi3Status)arm_get_states(&c->a, continuousStates, nContinuousStates) : fmi3Error;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    Instance *c = enter_me(instance, "fmi3GetNominalsOfContinuousStates", S_ANY);
    return c ? (fmi3Status)arm_get_nominals(&c->a, nominals, nContinuousStates) : fmi3Error;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    Instance *c = enter_me(instance, "fmi3GetNumberOfEventIndicators", S_ANY);
    if (!c) return fmi3Error;
    if (!nEventIndicators) return unsupported(instance, "fmi3GetNumberOfEventIndicators", "the pointer is NULL");
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    Instance *c = enter_me(instance, "fmi3GetNumberOfContinuousStates", S_ANY);
    if (!c) return fmi3Error;
    if (!nContinuousStates) return unsupported(instance, "fmi3GetNumberOfContinuousStates", "the pointer is NULL");
    *nContinuousStates = ARM_NX;
    return fmi3OK;
}

/* ----------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterStepMode", "hasEventMode is false: fmi3ExitInitializationMode "
                                                      "enters step mode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *c = (Instance *)instance;
    if (c && c->type != TYPE_CS) {
        arm_log(&c->a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "fmi3DoStep: only for co-simulation instances");
        return fmi3Error;
    }
    c = enter(instance, "fmi3DoStep", S_STEP);
    ArmStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    status = arm_do_step(&c->a, currentCommunicationPoint, communicationStepSize);
    if (status == ARM_STATUS_ERROR && c->a.model_failed) c->a.s.phase = S_ERROR;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->a.s.time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition", "scheduled execution is not supported");
}
