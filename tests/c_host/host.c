/* A minimal FMI 2.0 co-simulation host in C, for tests/test_c_host.py.
 *
 * It runs unzipped FMUs in a fixed-step Gauss-Seidel loop (every FMU steps at every
 * communication point, in the order they are given, and reads its inputs just before its
 * own step) and prints, at every communication point, the time and the chosen outputs
 * with %.17g (they read back bit for bit). Log messages go to standard error.
 *
 * Usage: host SETUP, a text file of lines (the test writes it):
 *   libpython PATH                 the shared libpython to load first (RTLD_GLOBAL)
 *   step NUM DEN                   communication step NUM/DEN s; t_n = n*NUM/DEN, from 0
 *   steps N                        number of steps
 *   fmu NAME DIR IDENTIFIER GUID   an unzipped FMU (DIR/binaries/linux64/IDENTIFIER.so)
 *   integer NAME VR VALUE          a parameter, set in initialisation mode
 *   real NAME VR VALUE             a parameter, set in initialisation mode
 *   link FROM VR TO VR             a Real output of FMU FROM to a Real input of FMU TO
 *   print NAME VR                  a Real to print at every communication point
 * Exit code: 0 when done; 1 (message on standard error) when anything failed.
 *
 * A pythonfmu FMU's binary does not link libpython: it expects the Python C API in the
 * global symbol table, and Python's extension modules (numpy, ...) do too. So libpython
 * is dlopen'ed here with RTLD_GLOBAL before any FMU binary. The interpreter itself is
 * started by the FMU (Py_Initialize on a thread of its own) and finds its standard
 * library and packages through PYTHONHOME and PYTHONPATH (`insfmu info --host-env`).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_ITEMS 256
#define TEXT 1024

typedef struct {
    char name[TEXT], dir[TEXT], identifier[TEXT], guid[TEXT];
    void *library;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2GetRealTYPE *getReal;
    fmi2DoStepTYPE *doStep;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *freeInstance;
} Fmu;

typedef struct { int from, to; fmi2ValueReference from_vr, to_vr; } Link;
typedef struct { int fmu; fmi2ValueReference vr; char type; double value; } Item; /* parameter or print */

static Fmu fmus[MAX_FMUS];
static int n_fmus;
static Link links[MAX_ITEMS];
static int n_links;
static Item parameters[MAX_ITEMS], prints[MAX_ITEMS];
static int n_parameters, n_prints;

/* Leave without running the process's exit handlers. pythonfmu 0.7 finalises Python in
 * its library's destructor (__attribute__((destructor)) in PySlaveInstance.cpp), run by
 * exit(); in the Python processes that load these FMUs such destructors at times corrupt
 * the heap and turn a finished run's exit code into 134 (insfmu.cli.leave ends them with
 * os._exit for that). Here exit() ended cleanly in the runs we made, but nothing is left
 * to do after the last output either: flush the streams and _exit, the same workaround.
 * fmi2FreeInstance itself is safe and is called before. */
static void leave(int code)
{
    fflush(stdout);
    fflush(stderr);
    _exit(code);
}

static void fail(const char *format, ...)
{
    va_list args;
    va_start(args, format);
    fputs("host: ", stderr);
    vfprintf(stderr, format, args);
    fputc('\n', stderr);
    va_end(args);
    leave(1);
}

static const char *const status_names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
static fmi2Status logged; /* the worst status logged since the last check */

static const char *label(fmi2Status status)
{
    return (unsigned)status < 6 ? status_names[status] : "unknown";
}

/* The message is printed as text, not used as a printf format: an exception message
 * of the FMU may hold a %. */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    if (status > logged)
        logged = status;
    fprintf(stderr, "log %s [fmi2%s, %s]: %s\n", instance, label(status), category ? category : "", message);
}

/* A call fails when it returns, or logs while it runs, a status above fmi2Warning (an
 * insfmu FMU logs an exception of its block as fmi2Error, and pythonfmu may still
 * return fmi2OK for the call), as in insfmu's master. */
static void check(const Fmu *fmu, const char *call, double t, fmi2Status status)
{
    const fmi2Status worst_logged = logged;
    logged = fmi2OK;
    if (status > fmi2Warning || worst_logged > fmi2Warning)
        fail("%s: %s at t = %.17g returned fmi2%s and logged fmi2%s at worst (see its log above)",
             fmu->name, call, t, label(status), label(worst_logged));
}

static int find_fmu(const char *name)
{
    for (int i = 0; i < n_fmus; i++)
        if (strcmp(fmus[i].name, name) == 0)
            return i;
    fail("setup: no fmu line names '%s' before it is used", name);
    return -1;
}

static void *symbol(Fmu *fmu, const char *name)
{
    void *address = dlsym(fmu->library, name);
    if (address == NULL)
        fail("%s: no symbol %s in its binary (%s)", fmu->name, name, dlerror());
    return address;
}

static void load(Fmu *fmu)
{
    char path[3 * TEXT];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", fmu->dir, fmu->identifier);
    fmu->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (fmu->library == NULL)
        fail("%s: cannot load %s: %s", fmu->name, path, dlerror());
    fmu->instantiate = symbol(fmu, "fmi2Instantiate");
    fmu->setupExperiment = symbol(fmu, "fmi2SetupExperiment");
    fmu->enterInitializationMode = symbol(fmu, "fmi2EnterInitializationMode");
    fmu->exitInitializationMode = symbol(fmu, "fmi2ExitInitializationMode");
    fmu->setReal = symbol(fmu, "fmi2SetReal");
    fmu->setInteger = symbol(fmu, "fmi2SetInteger");
    fmu->getReal = symbol(fmu, "fmi2GetReal");
    fmu->doStep = symbol(fmu, "fmi2DoStep");
    fmu->terminate = symbol(fmu, "fmi2Terminate");
    fmu->freeInstance = symbol(fmu, "fmi2FreeInstance");
}

/* Copy every linked output into the inputs of FMU `to`. */
static void write_inputs(int to, double t)
{
    for (int k = 0; k < n_links; k++) {
        const Link *l = &links[k];
        fmi2Real value;
        if (l->to != to)
            continue;
        check(&fmus[l->from], "fmi2GetReal", t, fmus[l->from].getReal(fmus[l->from].c, &l->from_vr, 1, &value));
        check(&fmus[to], "fmi2SetReal", t, fmus[to].setReal(fmus[to].c, &l->to_vr, 1, &value));
    }
}

static void print_row(double t)
{
    printf("%.17g", t);
    for (int k = 0; k < n_prints; k++) {
        const Fmu *fmu = &fmus[prints[k].fmu];
        fmi2Real value;
        check(fmu, "fmi2GetReal", t, fmu->getReal(fmu->c, &prints[k].vr, 1, &value));
        printf(" %.17g", value);
    }
    putchar('\n');
}

int main(int argc, char **argv)
{
    char line[5 * TEXT], word[TEXT], a[TEXT], b[TEXT], libpython[TEXT] = "";
    long num = 0, den = 0, steps = -1;
    FILE *setup;

    if (argc != 2)
        fail("usage: %s SETUP (see the top of host.c)", argv[0]);
    setup = fopen(argv[1], "r");
    if (setup == NULL)
        fail("cannot open the setup file %s", argv[1]);
    while (fgets(line, sizeof line, setup) != NULL) {
        unsigned from_vr, to_vr;
        Item item = {0};
        if (sscanf(line, "%1023s", word) != 1)
            continue;
        if (strcmp(word, "libpython") == 0 && sscanf(line, "%*s %1023s", libpython) == 1)
            continue;
        if (strcmp(word, "step") == 0 && sscanf(line, "%*s %ld %ld", &num, &den) == 2 && num > 0 && den > 0)
            continue;
        if (strcmp(word, "steps") == 0 && sscanf(line, "%*s %ld", &steps) == 1 && steps >= 0)
            continue;
        if (strcmp(word, "fmu") == 0 && n_fmus < MAX_FMUS) {
            Fmu *fmu = &fmus[n_fmus];
            if (sscanf(line, "%*s %1023s %1023s %1023s %1023s", fmu->name, fmu->dir, fmu->identifier, fmu->guid) == 4) {
                n_fmus++;
                continue;
            }
        }
        if ((strcmp(word, "integer") == 0 || strcmp(word, "real") == 0) && n_parameters < MAX_ITEMS
            && sscanf(line, "%*s %1023s %u %lf", a, &item.vr, &item.value) == 3) {
            item.fmu = find_fmu(a);
            item.type = word[0];
            parameters[n_parameters++] = item;
            continue;
        }
        if (strcmp(word, "link") == 0 && n_links < MAX_ITEMS
            && sscanf(line, "%*s %1023s %u %1023s %u", a, &from_vr, b, &to_vr) == 4) {
            links[n_links++] = (Link){find_fmu(a), find_fmu(b), from_vr, to_vr};
            continue;
        }
        if (strcmp(word, "print") == 0 && n_prints < MAX_ITEMS && sscanf(line, "%*s %1023s %u", a, &item.vr) == 2) {
            item.fmu = find_fmu(a);
            prints[n_prints++] = item;
            continue;
        }
        fail("setup %s: cannot read the line: %s", argv[1], line);
    }
    fclose(setup);
    if (libpython[0] == '\0' || den == 0 || steps < 0 || n_fmus == 0)
        fail("setup %s: needs the lines libpython, step, steps and at least one fmu", argv[1]);

    /* Python's C API first, global, so that the FMU binaries and numpy's extension
     * modules resolve their Py* symbols against it. */
    if (dlopen(libpython, RTLD_NOW | RTLD_GLOBAL) == NULL)
        fail("cannot load libpython %s: %s", libpython, dlerror());

    const double h = (double)num / (double)den, stop = (double)(steps * num) / (double)den;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    for (int i = 0; i < n_fmus; i++) {
        Fmu *fmu = &fmus[i];
        char resources[2 * TEXT];
        load(fmu);
        snprintf(resources, sizeof resources, "file://%s/resources", fmu->dir);
        fmu->c = fmu->instantiate(fmu->name, fmi2CoSimulation, fmu->guid, resources, &callbacks, fmi2False, fmi2True);
        if (fmu->c == NULL)
            fail("%s: fmi2Instantiate returned NULL (see its log above)", fmu->name);
        check(fmu, "fmi2Instantiate", 0.0, fmi2OK);
        check(fmu, "fmi2SetupExperiment", 0.0, fmu->setupExperiment(fmu->c, fmi2False, 0.0, 0.0, fmi2True, stop));
        check(fmu, "fmi2EnterInitializationMode", 0.0, fmu->enterInitializationMode(fmu->c));
        for (int k = 0; k < n_parameters; k++) {
            const Item *p = &parameters[k];
            if (p->fmu != i)
                continue;
            if (p->type == 'i') {
                fmi2Integer value = (fmi2Integer)p->value;
                check(fmu, "fmi2SetInteger", 0.0, fmu->setInteger(fmu->c, &p->vr, 1, &value));
            } else {
                check(fmu, "fmi2SetReal", 0.0, fmu->setReal(fmu->c, &p->vr, 1, &p->value));
            }
        }
    }
    for (int i = 0; i < n_fmus; i++) {  /* in order: each sees its sources' initial outputs */
        write_inputs(i, 0.0);
        check(&fmus[i], "fmi2ExitInitializationMode", 0.0, fmus[i].exitInitializationMode(fmus[i].c));
    }
    print_row(0.0);
    for (long n = 0; n < steps; n++) {
        /* t_n as one correctly rounded division, never accumulated (as insfmu's master) */
        const double t = (double)(n * num) / (double)den, t_next = (double)((n + 1) * num) / (double)den;
        for (int i = 0; i < n_fmus; i++) {
            write_inputs(i, t);
            check(&fmus[i], "fmi2DoStep", t, fmus[i].doStep(fmus[i].c, t, h, fmi2True));
        }
        print_row(t_next);
    }
    for (int i = 0; i < n_fmus; i++) {
        check(&fmus[i], "fmi2Terminate", stop, fmus[i].terminate(fmus[i].c));
        fmus[i].freeInstance(fmus[i].c);
    }
    leave(0);
}
