/*
 * A minimal non-Python FMI 2.0 co-simulation host for the interoperability tests.
 *
 * It links no Python: it dlopens an unpacked FMU's binaries/linux64/<id>.so, resolves the
 * fmi2 functions, instantiates with a logger callback that prints to stderr ("log: ..."),
 * initialises, then for each row of its script sets the inputs, does one step and prints
 * the time and the outputs with %.17g (so doubles round-trip exactly) on stdout.
 *
 *   fmi2_host <unpacked FMU dir> <modelIdentifier> <guid> <script>
 *
 * Script lines (value references and values in text):
 *   start R|I|B|S <vr> <value>  set during initialisation mode (String: rest of the line)
 *   input R|B <vr>              an input column of the rows, in order
 *   output <vr>                 a Real output printed after each step, in order
 *   step <size>                 communication step size
 *   keep-loaded                 do not dlclose the FMU at the end (default: unload it)
 *   initial                     print the time and the outputs after initialisation
 *   row <v1> <v2> ...           one step: the input values, then fmi2DoStep
 *
 * Exit status: 0 on success, 1 if fmi2Instantiate returns NULL, 2 on a bad script or
 * binary, 3 if an FMI call returns anything but fmi2OK/fmi2Warning.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define MAX_VARS 64

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "log: [%d] %s %s: ", (int)status, instance ? instance : "",
            category ? category : "");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *resolve(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "error: the FMU does not export %s\n", name);
        exit(2);
    }
    return f;
}

static void check(fmi2Status status, const char *call)
{
    if (status != fmi2OK && status != fmi2Warning) {
        fprintf(stderr, "error: %s returned status %d\n", call, (int)status);
        exit(3);
    }
}

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: %s <unpacked FMU dir> <modelIdentifier> <guid> <script>\n",
                argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    char binary[4096], resources[4200];
    snprintf(binary, sizeof binary, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    FILE *script = fopen(argv[4], "r");
    if (script == NULL) {
        fprintf(stderr, "error: cannot open %s\n", argv[4]);
        return 2;
    }

    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "error: dlopen %s: %s\n", binary, dlerror());
        return 2;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)resolve(lib, "fmi2Instantiate");
    fmi2FreeInstanceTYPE *free_instance =
        (fmi2FreeInstanceTYPE *)resolve(lib, "fmi2FreeInstance");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)resolve(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)resolve(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)resolve(lib, "fmi2ExitInitializationMode");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)resolve(lib, "fmi2Terminate");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)resolve(lib, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)resolve(lib, "fmi2SetInteger");
    fmi2SetBooleanTYPE *set_boolean = (fmi2SetBooleanTYPE *)resolve(lib, "fmi2SetBoolean");
    fmi2SetStringTYPE *set_string = (fmi2SetStringTYPE *)resolve(lib, "fmi2SetString");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)resolve(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)resolve(lib, "fmi2DoStep");
    fmi2GetVersionTYPE *get_version = (fmi2GetVersionTYPE *)resolve(lib, "fmi2GetVersion");
    if (strcmp(get_version(), "2.0") != 0) {
        fprintf(stderr, "error: fmi2GetVersion returned %s\n", get_version());
        return 2;
    }

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c =
        instantiate(id, fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2True);
    if (c == NULL) {
        fprintf(stderr, "error: fmi2Instantiate returned NULL\n");
        return 1;
    }
    check(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(enter(c), "fmi2EnterInitializationMode");

    char line[65536];
    char input_kind[MAX_VARS];
    fmi2ValueReference input_vr[MAX_VARS], output_vr[MAX_VARS];
    fmi2Real outputs[MAX_VARS];
    int n_inputs = 0, n_outputs = 0, initialised = 0, keep_loaded = 0;
    double h = 0.0, t = 0.0;
    while (fgets(line, sizeof line, script) != NULL) {
        char kind;
        unsigned vr;
        char *rest;
        line[strcspn(line, "\n")] = '\0';
        if (strncmp(line, "start ", 6) == 0) {
            if (sscanf(line + 6, "%c %u", &kind, &vr) != 2) {
                fprintf(stderr, "error: bad line: %s\n", line);
                return 2;
            }
            rest = strchr(line + 8, ' '); /* after "start K " and the value reference */
            rest = rest ? rest + 1 : line + strlen(line);
            if (kind == 'R') {
                fmi2Real v = strtod(rest, NULL);
                check(set_real(c, &vr, 1, &v), "fmi2SetReal");
            } else if (kind == 'I') {
                fmi2Integer v = (fmi2Integer)strtol(rest, NULL, 10);
                check(set_integer(c, &vr, 1, &v), "fmi2SetInteger");
            } else if (kind == 'B') {
                fmi2Boolean v = strtol(rest, NULL, 10) != 0;
                check(set_boolean(c, &vr, 1, &v), "fmi2SetBoolean");
            } else {
                fmi2String v = rest;
                check(set_string(c, &vr, 1, &v), "fmi2SetString");
            }
        } else if (strncmp(line, "input ", 6) == 0 && n_inputs < MAX_VARS) {
            if (sscanf(line + 6, "%c %u", &input_kind[n_inputs], &input_vr[n_inputs]) != 2)
                return 2;
            n_inputs++;
        } else if (strncmp(line, "output ", 7) == 0 && n_outputs < MAX_VARS) {
            if (sscanf(line + 7, "%u", &output_vr[n_outputs]) != 1)
                return 2;
            n_outputs++;
        } else if (strncmp(line, "step ", 5) == 0) {
            h = strtod(line + 5, NULL);
        } else if (strcmp(line, "keep-loaded") == 0) {
            keep_loaded = 1;
        } else if (strcmp(line, "initial") == 0) { /* the outputs after initialisation */
            if (!initialised) {
                check(exit_init(c), "fmi2ExitInitializationMode");
                initialised = 1;
            }
            check(get_real(c, output_vr, (size_t)n_outputs, outputs), "fmi2GetReal");
            printf("%.17g", t);
            for (int i = 0; i < n_outputs; i++)
                printf(" %.17g", outputs[i]);
            putchar('\n');
        } else if (strncmp(line, "row", 3) == 0) {
            if (!initialised) {
                check(exit_init(c), "fmi2ExitInitializationMode");
                initialised = 1;
            }
            char *p = line + 3;
            for (int i = 0; i < n_inputs; i++) {
                char *end;
                double v = strtod(p, &end);
                if (end == p) {
                    fprintf(stderr, "error: row has fewer than %d values: %s\n", n_inputs, line);
                    return 2;
                }
                p = end;
                if (input_kind[i] == 'B') {
                    fmi2Boolean b = v != 0.0;
                    check(set_boolean(c, &input_vr[i], 1, &b), "fmi2SetBoolean");
                } else {
                    check(set_real(c, &input_vr[i], 1, &v), "fmi2SetReal");
                }
            }
            check(do_step(c, t, h, fmi2True), "fmi2DoStep");
            t += h;
            check(get_real(c, output_vr, (size_t)n_outputs, outputs), "fmi2GetReal");
            printf("%.17g", t);
            for (int i = 0; i < n_outputs; i++)
                printf(" %.17g", outputs[i]);
            putchar('\n');
        } else if (line[0] != '\0' && line[0] != '#') {
            fprintf(stderr, "error: bad line: %s\n", line);
            return 2;
        }
    }
    fclose(script);
    if (!initialised)
        check(exit_init(c), "fmi2ExitInitializationMode");
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    if (!keep_loaded)
        dlclose(lib);
    fflush(stdout);
    return 0;
}
