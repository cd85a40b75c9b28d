/*
 * fmi3.c -- FMI 3.0 Co-Simulation glue around the arm model. Only call
 * order, argument checks, logging and state copies here; the physics is in
 * arm_model.c, the integrator in arm_solver.c.
 *
 * Every function declared by fmi3Functions.h is exported, without prefix.
 * Model exchange, scheduled execution, event mode, clocks, configuration
 * mode and variable types other than Float64 are not provided: those
 * functions log why and return fmi3Error. A rejected call (wrong call
 * order, bad argument, non-finite value) returns fmi3Error and changes
 * nothing; a failing model evaluation inside fmi3DoStep puts the instance
 * into its error state, left by fmi3SetFMUState or fmi3Reset.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "arm_instance.h"

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_STEP = 1 << 2,
    S_TERMINATED = 1 << 3,
    S_ERROR = 1 << 4
};
#define S_ANY (S_INSTANTIATED | S_INIT | S_STEP | S_TERMINATED | S_ERROR)

typedef struct {
    ArmInstance a;  /* must stay first */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
} Instance;

static const char *const phase_names[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                          "error", NULL};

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

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: the FMI 3 build is co-simulation only "
                   "(use the FMI 2 build for model exchange)");
    return NULL;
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
    Instance *c;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instanceName || !instanceName[0]) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, ARM_GUID) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: instantiationToken does not match this FMU (" ARM_GUID ")");
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: event mode and intermediate variables are not supported "
                       "(hasEventMode and providesIntermediateUpdate are false)");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof *c);
    if (!c) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Fatal, "logStatusFatal", "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    c->env = instanceEnvironment;
    c->logger = logMessage;
    arm_instance_init(&c->a, instanceName, loggingOn, emit3);
    c->a.alloc = alloc3;
    c->a.release = free3;
    c->a.phase_names = phase_names;
    c->a.s.phase = S_INSTANTIATED;
    arm_log(&c->a, ARM_STATUS_OK, ARM_CAT_logCalls, "fmi3InstantiateCoSimulation(%s)", instanceName);
    return c;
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
    c->a.s.phase = S_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterEventMode", "hasEventMode is false");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = enter(instance, "fmi3Terminate", S_STEP);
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
    Instance *c = enter(instance, "fmi3SetFloat64", S_INSTANTIATED | S_INIT | S_STEP);
    if (!c || check_sizes(c, "fmi3SetFloat64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)arm_set_real(&c->a, valueReferences, nValueReferences, values,
                                    c->a.s.phase == S_STEP ? ARM_SET_RUNNING : ARM_SET_INIT);
}

/* The FMU has Float64 variables only: the other types accept empty requests. */
static fmi3Status no_variables(fmi3Instance instance, const char *function, size_t nvr, int allowed)
{
    Instance *c = enter(instance, function, allowed);
    return c ? (fmi3Status)arm_no_variables(&c->a, function, nvr) : fmi3Error;
}

#define S_SETTABLE (S_INSTANTIATED | S_INIT | S_STEP)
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
    Instance *c = enter(instance, "fmi3GetDirectionalDerivative", S_INIT | S_STEP | S_TERMINATED | S_ERROR);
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
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates", "hasEventMode is false");
}

/* ---------------------------------------------------------- model exchange */

#define CS_ONLY "the FMI 3 build is co-simulation only (the FMI 2 build provides model exchange)"

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterContinuousTimeMode", CS_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep", CS_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return unsupported(instance, "fmi3SetTime", CS_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives", CS_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators", CS_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators", CS_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates", CS_ONLY);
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
    Instance *c = enter(instance, "fmi3DoStep", S_STEP);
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
