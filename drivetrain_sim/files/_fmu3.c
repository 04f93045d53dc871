/*
 * The drivetrain as an FMI 3.0 co-simulation FMU (files/fmu.py builds it).
 *
 * The FMI 3.0 functions around _fmu_model.h, the model FMI 2.0's _fmu2.c
 * wraps too. Value references are one space in FMI 3.0: 0 is time, then the
 * Float64 variables (the model's reals), the Booleans, the Strings. The
 * functions this FMU has nothing for (model exchange, clocks, other integer
 * types, serialized states) are generated from fmpy's fmi3FunctionTypes.h
 * into fmi3_stubs.h: each returns fmi3Error. See docs/fmu.md.
 */
#include <stdbool.h>

#include "_fmu_model.h"

#include "fmi3Functions.h"

#define VR_REALS 1
#define VR_BOOLEANS (VR_REALS + MODEL_REALS)
#define VR_STRINGS (VR_BOOLEANS + MODEL_BOOLEANS)
#define VR_END (VR_STRINGS + MODEL_STRINGS)

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Callbacks3;

static void log_fmi3(Instance *in, int status, const char *category, const char *text)
{
    const Callbacks3 *cb = in->environment;
    if (cb->log != NULL)
        cb->log(cb->environment, (fmi3Status)status, category, text);
}

static fmi3Status bad_reference(Instance *in, const char *what, fmi3ValueReference vr)
{
    say(in, STATUS_ERROR, "logStatusError", "%s: value reference %u is no variable of this "
        "type here", what, (unsigned)vr);
    return fmi3Error;
}

static double now(const Instance *in)
{
    return in->st.start_time + in->st.steps * MODEL_STEP;
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n,
                               const fmi3String categories[])
{
    (void)n;
    (void)categories;
    ((Instance *)instance)->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String path,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment,
                                          fmi3LogMessageCallback log)
{
    (void)name;
    (void)token;
    (void)path;
    (void)visible;
    (void)logging;
    if (log)
        log(environment, fmi3Error, "logStatusError", "this FMU is for co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String path, fmi3Boolean visible,
    fmi3Boolean logging, fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback clock_update, fmi3LockPreemptionCallback lock,
    fmi3UnlockPreemptionCallback unlock)
{
    (void)clock_update;
    (void)lock;
    (void)unlock;
    return fmi3InstantiateModelExchange(name, token, path, visible, logging, environment, log);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String path, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return,
    const fmi3ValueReference required[], size_t n_required,
    fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
    fmi3IntermediateUpdateCallback intermediate)
{
    (void)path;
    (void)visible;
    (void)event_mode;
    (void)early_return;
    (void)required;
    (void)n_required;
    (void)intermediate;
    if (token == NULL || strcmp(token, MODEL_GUID) != 0) {
        if (log)
            log(environment, fmi3Error, "logStatusError",
                "the instantiation token is not this FMU's");
        return NULL;
    }
    Callbacks3 *cb = malloc(sizeof(*cb));
    Instance *in = cb ? new_instance(name, logging, log_fmi3, cb) : NULL;
    if (in == NULL) {
        free(cb);
        return NULL;
    }
    cb->environment = environment;
    cb->log = log;
    return in;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance != NULL)
        free(((Instance *)instance)->environment);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined,
                                       fmi3Float64 tolerance, fmi3Float64 start,
                                       fmi3Boolean stop_defined, fmi3Float64 stop)
{
    (void)tolerance_defined;
    (void)tolerance;
    (void)stop_defined;
    (void)stop;
    Instance *in = instance;
    if (!isfinite(start)) {
        say(in, STATUS_ERROR, "logStatusError", "fmi3EnterInitializationMode: the start time "
            "%g is not a finite number", start);
        return fmi3Error;
    }
    in->st.start_time = start;
    in->st.phase = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *in = instance;
    steady_start(in);
    in->st.phase = 2;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    (void)instance;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ((Instance *)instance)->st.phase = 3;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    start_values(instance);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 values[], size_t n_values)
{
    Instance *in = instance;
    if (n_values < n)
        return bad_reference(in, "fmi3GetFloat64", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) {
            values[i] = now(in);
            continue;
        }
        if (vr[i] < VR_REALS || vr[i] >= VR_BOOLEANS)
            return bad_reference(in, "fmi3GetFloat64", vr[i]);
        const RealVariable *v = &REALS[vr[i] - VR_REALS];
        values[i] = v->causality == C_OUTPUT ? output(in, v) : in->st.reals[vr[i] - VR_REALS];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 values[], size_t n_values)
{
    Instance *in = instance;
    fmi3Status status = fmi3OK;
    if (n_values < n)
        return bad_reference(in, "fmi3SetFloat64", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_REALS || vr[i] >= VR_BOOLEANS)
            return bad_reference(in, "fmi3SetFloat64", vr[i]);
        if (set_real(in, vr[i] - VR_REALS, values[i]) != STATUS_OK)
            status = fmi3Error;
    }
    return status;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Boolean values[], size_t n_values)
{
    Instance *in = instance;
    if (n_values < n)
        return bad_reference(in, "fmi3GetBoolean", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_BOOLEANS || vr[i] >= VR_STRINGS)
            return bad_reference(in, "fmi3GetBoolean", vr[i]);
        values[i] = in->st.booleans[vr[i] - VR_BOOLEANS] != 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Boolean values[], size_t n_values)
{
    Instance *in = instance;
    fmi3Status status = fmi3OK;
    if (n_values < n)
        return bad_reference(in, "fmi3SetBoolean", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_BOOLEANS || vr[i] >= VR_STRINGS)
            return bad_reference(in, "fmi3SetBoolean", vr[i]);
        if (set_boolean(in, vr[i] - VR_BOOLEANS, values[i] ? 1 : 0) != STATUS_OK)
            status = fmi3Error;
    }
    return status;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         fmi3String values[], size_t n_values)
{
    Instance *in = instance;
    if (n_values < n)
        return bad_reference(in, "fmi3GetString", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_STRINGS || vr[i] >= VR_END)
            return bad_reference(in, "fmi3GetString", vr[i]);
        values[i] = STRINGS[vr[i] - VR_STRINGS].start;
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                         const fmi3String values[], size_t n_values)
{
    Instance *in = instance;
    if (n_values < n)
        return bad_reference(in, "fmi3SetString", n_values);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < VR_STRINGS || vr[i] >= VR_END)
            return bad_reference(in, "fmi3SetString", vr[i]);
        if (set_string(in, vr[i] - VR_STRINGS, values[i]) != STATUS_OK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    State *copy = *state != NULL ? *state : malloc(sizeof(State));
    if (copy == NULL)
        return fmi3Error;
    *copy = ((Instance *)instance)->st;
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state)
{
    if (state == NULL)
        return fmi3Error;
    ((Instance *)instance)->st = *(State *)state;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    (void)instance;
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean no_rollback, fmi3Boolean *event_handling_needed,
                      fmi3Boolean *terminate, fmi3Boolean *early_return,
                      fmi3Float64 *last_successful_time)
{
    (void)no_rollback;
    Instance *in = instance;
    int status = do_step(in, "fmi3DoStep", t, h);
    if (event_handling_needed)
        *event_handling_needed = false;
    if (terminate)
        *terminate = false;
    if (early_return)
        *early_return = false;
    if (last_successful_time)
        *last_successful_time = now(in);
    return (fmi3Status)status;
}

#include "fmi3_stubs.h"
