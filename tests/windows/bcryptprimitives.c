/* A stand-in for Windows' bcryptprimitives.dll, for running the win64 FMU binaries under Wine
 * in the tests only; it is never packaged.
 *
 * Rust's standard library (x86_64-pc-windows-gnu) imports ProcessPrng from
 * bcryptprimitives.dll, which every Windows since Windows 10 has but Wine 8 does not, so
 * without this the DLL does not load under Wine. ProcessPrng fills a buffer with random
 * bytes; here they come from RtlGenRandom (advapi32's SystemFunction036), which Wine has.
 * The FMU uses no randomness that reaches its results (std seeds its hash maps with it).
 */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length); /* RtlGenRandom */

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x10000000 ? 0x10000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
