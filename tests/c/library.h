/* Loading a shared library and finding its exports: dlopen, or LoadLibrary when built with
 * MinGW-w64 for Windows. Shared by the C drivers of the packaged FMU binaries (through
 * fmi2_driver.h, and tests/windows/driver3.c); everything is static.
 */
#ifndef LIBRARY_H
#define LIBRARY_H

#include <stdio.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library_t;
static inline library_t open_library(const char *path) { return LoadLibraryA(path); }
static inline void *symbol(library_t lib, const char *name) {
    FARPROC f = GetProcAddress(lib, name);
    void *p;
    memcpy(&p, &f, sizeof p); /* a function address as a data pointer, for the cast below */
    return p;
}
static inline void close_library(library_t lib) { FreeLibrary(lib); }
static inline void print_load_error(const char *path) {
    fprintf(stderr, "LoadLibrary(%s) failed: error %lu\n", path, (unsigned long)GetLastError());
}
#else
#include <dlfcn.h>
typedef void *library_t;
static inline library_t open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static inline void *symbol(library_t lib, const char *name) { return dlsym(lib, name); }
static inline void close_library(library_t lib) { dlclose(lib); }
static inline void print_load_error(const char *path) { fprintf(stderr, "dlopen(%s): %s\n", path, dlerror()); }
#endif

#endif
