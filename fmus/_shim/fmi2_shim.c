/*
 * FMI 2.0 co-simulation shim in front of pythonfmu 0.7's Linux binary.
 *
 * pythonfmu's binary leaves the Python C-API symbols unresolved: it only loads into a process
 * that already holds libpython (fmpy under Python). This shim is the FMU's
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's binary sits beside it as
 * <modelIdentifier>.pythonfmu.so. On the first FMI call that needs Python it:
 *
 *  1. keeps the process's Python if there is one: Py_IsInitialized resolves in the global
 *     scope and returns true (fmpy, libcosimpy, any Python host). Nothing else is loaded and
 *     the FMU behaves exactly like the plain pythonfmu binary;
 *  2. otherwise loads the Python shared library with RTLD_GLOBAL, trying in order
 *     $SMA_COSIM_LIBPYTHON (if set, the only candidate), the path recorded at build time
 *     (SHIM_LIBPYTHON_PATH) and the soname (SHIM_LIBPYTHON_SONAME) on the default search path;
 *  3. dlopens pythonfmu's binary (RTLD_LOCAL) and forwards every fmi2* function to it.
 *
 * If a step fails, fmi2Instantiate returns NULL after a message naming what was tried, through
 * the host's FMI logger (status fmi2Fatal) and on stderr.
 *
 * When the shim loaded the interpreter (a non-Python host), pythonfmu 0.7 embeds it, and its
 * ELF destructor at exit resets a global that the C++ exit handlers have already destroyed.
 * The shim therefore registers an exit handler after the first instantiation (so it runs
 * before those C++ handlers) that calls pythonfmu's finalizePythonInterpreter while all is
 * alive; the late reset then has nothing to free. The handler also runs if the host unloads
 * the shim, which is when the plain binary would have finalised too.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef SHIM_LIBPYTHON_PATH
#define SHIM_LIBPYTHON_PATH ""
#endif
#ifndef SHIM_LIBPYTHON_SONAME
#define SHIM_LIBPYTHON_SONAME "libpython3.so"
#endif
#ifndef SHIM_PYTHON_VERSION
#define SHIM_PYTHON_VERSION "3"
#endif
#define SHIM_ENV "SMA_COSIM_LIBPYTHON"
#define REAL_SUFFIX ".pythonfmu.so"

typedef void finalizeTYPE(void);

/* Every fmi2 function pythonfmu's binary exports, except the two the shim answers itself. */
#define FMI2_FORWARDED(X) \
    X(fmi2SetDebugLogging) \
    X(fmi2Instantiate) \
    X(fmi2FreeInstance) \
    X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) \
    X(fmi2Terminate) \
    X(fmi2Reset) \
    X(fmi2GetReal) \
    X(fmi2GetInteger) \
    X(fmi2GetBoolean) \
    X(fmi2GetString) \
    X(fmi2SetReal) \
    X(fmi2SetInteger) \
    X(fmi2SetBoolean) \
    X(fmi2SetString) \
    X(fmi2GetFMUstate) \
    X(fmi2SetFMUstate) \
    X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) \
    X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) \
    X(fmi2DoStep) \
    X(fmi2CancelStep) \
    X(fmi2GetStatus) \
    X(fmi2GetRealStatus) \
    X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

static struct {
#define FIELD(name) name##TYPE *name;
    FMI2_FORWARDED(FIELD)
#undef FIELD
    finalizeTYPE *finalize;
} real;

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static pthread_mutex_t teardown_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded;         /* pythonfmu's binary is loaded and every function resolved */
static int embedded;       /* this shim loaded or found an uninitialised interpreter */
static int teardown_armed; /* exit handler registered */
static char failure[4096]; /* why loading failed */

static void fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(failure, sizeof failure, fmt, ap);
    va_end(ap);
}

static int python_running(void)
{
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    return is_initialized != NULL && is_initialized() != 0;
}

/* Load the Python library globally; 0 and `failure` set if no candidate loads. */
static int load_libpython(void)
{
    char tried[3000] = "";
    size_t used = 0;
    const char *env = getenv(SHIM_ENV);
    const char *candidates[2];
    int n = 0;
    if (env != NULL && env[0] != '\0') {
        candidates[n++] = env;
    } else {
        if (SHIM_LIBPYTHON_PATH[0] != '\0')
            candidates[n++] = SHIM_LIBPYTHON_PATH;
        candidates[n++] = SHIM_LIBPYTHON_SONAME;
    }
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL)
        return 1; /* a Python library is loaded but not initialised: pythonfmu starts it */
    for (int i = 0; i < n; i++) {
        if (dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL) != NULL)
            return 1;
        const char *why = dlerror();
        int w = snprintf(tried + used, sizeof tried - used, "%s%s (%s)", i ? "; " : "",
                         candidates[i], why ? why : "not loadable");
        if (w > 0 && (size_t)w < sizeof tried - used)
            used += (size_t)w;
    }
    fail("cannot load the Python " SHIM_PYTHON_VERSION " library that this FMU runs on: "
         "tried %s. Install Python " SHIM_PYTHON_VERSION " with its shared library "
         "(Debian: libpython" SHIM_PYTHON_VERSION ") or set " SHIM_ENV " to its path",
         tried);
    return 0;
}

static void load(void)
{
    Dl_info self;
    if (dladdr((void *)&load, &self) == 0 || self.dli_fname == NULL) {
        fail("cannot find the path of the FMU's own binary");
        return;
    }
    if (!python_running()) {
        embedded = 1;
        if (!load_libpython())
            return;
    }
    char path[4096];
    size_t len = strlen(self.dli_fname);
    if (len < 3 || strcmp(self.dli_fname + len - 3, ".so") != 0 ||
        len - 3 + sizeof REAL_SUFFIX > sizeof path) {
        fail("unexpected binary name %s", self.dli_fname);
        return;
    }
    memcpy(path, self.dli_fname, len - 3);
    strcpy(path + len - 3, REAL_SUFFIX);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        const char *why = dlerror();
        fail("cannot load pythonfmu's binary %s: %s", path, why ? why : "unknown error");
        return;
    }
#define RESOLVE(name)                                                                        \
    if ((real.name = (name##TYPE *)dlsym(handle, #name)) == NULL) {                          \
        fail("%s does not export " #name, path);                                             \
        return;                                                                              \
    }
    FMI2_FORWARDED(RESOLVE)
#undef RESOLVE
    real.finalize = (finalizeTYPE *)dlsym(handle, "finalizePythonInterpreter");
    loaded = 1;
}

static int ensure_loaded(void)
{
    pthread_once(&load_once, load);
    return loaded;
}

/*
 * pythonfmu takes the GIL with PyGILState_Ensure on every call. On a thread that Python does
 * not know (libcosim's workers, a C host's threads) that creates a thread state and its frame
 * stack, and PyGILState_Release destroys them again: most of a call's cost. Give each such
 * thread one thread state that lives as long as the interpreter, released right away, so
 * pythonfmu's Ensure/Release only take and drop the GIL (the cost: a few kilobytes per such
 * thread until the interpreter finalises). Threads Python knows are left alone.
 */
static __thread int thread_known;

static void keep_thread_state(void)
{
    static int (*is_initialized)(void);
    static void *(*this_thread_state)(void);
    static int (*gil_ensure)(void);
    static void *(*save_thread)(void);
    if (thread_known)
        return;
    if (is_initialized == NULL) {
        is_initialized = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        this_thread_state = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
        gil_ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        save_thread = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    }
    if (is_initialized == NULL || this_thread_state == NULL || gil_ensure == NULL ||
        save_thread == NULL || !is_initialized())
        return;
    thread_known = 1;
    if (this_thread_state() != NULL)
        return;
    gil_ensure();  /* a new thread state, counted once, holding the GIL */
    save_thread(); /* drop the GIL; the thread state stays this thread's */
}

static void teardown(void)
{
    if (real.finalize != NULL)
        real.finalize();
}

/* Copy `text` with every '%' doubled: FMI loggers treat the message as a printf format. */
static void escape_percent(char *out, size_t size, const char *text)
{
    size_t j = 0;
    for (size_t i = 0; text[i] != '\0' && j + 2 < size; i++) {
        out[j++] = text[i];
        if (text[i] == '%')
            out[j++] = '%';
    }
    out[j] = '\0';
}

static void report(const fmi2CallbackFunctions *functions, fmi2String instanceName)
{
    const char *name = instanceName ? instanceName : "?";
    fprintf(stderr, "FMU instance %s: %s\n", name, failure);
    fflush(stderr);
    if (functions != NULL && functions->logger != NULL) {
        char message[2 * sizeof failure];
        escape_percent(message, sizeof message, failure);
        functions->logger(functions->componentEnvironment, name, fmi2Fatal, "logStatusFatal",
                          message);
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    if (!ensure_loaded()) {
        report(functions, instanceName);
        return NULL;
    }
    keep_thread_state();
    fmi2Component c = real.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation,
                                           functions, visible, loggingOn);
    keep_thread_state(); /* the interpreter may have started just now */
    if (c != NULL && embedded) {
        pthread_mutex_lock(&teardown_lock);
        if (!teardown_armed && atexit(teardown) == 0)
            teardown_armed = 1;
        pthread_mutex_unlock(&teardown_lock);
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c != NULL && loaded) {
        keep_thread_state();
        real.fmi2FreeInstance(c);
    }
}

/* pythonfmu's own export, called by the FMUs' Python exit hook in Python hosts. */
__attribute__((visibility("default"))) void finalizePythonInterpreter(void)
{
    if (loaded)
        teardown();
}

#define FORWARD(name, params, args)                                                          \
    fmi2Status name params                                                                   \
    {                                                                                        \
        if (!loaded)                                                                         \
            return fmi2Error;                                                                \
        keep_thread_state();                                                                 \
        return real.name args;                                                               \
    }

FORWARD(fmi2SetDebugLogging,
        (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]),
        (c, on, n, categories))
FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
         fmi2Boolean stopDefined, fmi2Real stop),
        (c, tolDefined, tol, start, stopDefined, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2GetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2GetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2GetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2SetReal,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size),
        (c, s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size),
        (c, s, b, size))
FORWARD(fmi2DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s), (c, b, size, s))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
         size_t nz, const fmi2Real dv[], fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         const fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
        (c, t, h, noSetPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v),
        (c, s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v),
        (c, s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v),
        (c, s, v))
