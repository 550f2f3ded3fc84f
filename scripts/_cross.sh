# shellcheck shell=bash
# Sourced by scripts/setup-cross, scripts/package and scripts/test (not run on its own): the
# Windows cross toolchain's names and environment. Call from the repository root.
#
# Sets CG_WIN_TARGET (the Rust target), CG_MINGW_CC (the MinGW-w64 C compiler, also cargo's
# linker for the target: exported as CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER, so no cargo
# configuration file is needed) and CG_WINE (the Wine loader, which Debian's wine64 package
# puts under lib/wine, not on PATH; empty if not installed). WINEPREFIX is a prefix under
# target/ (created on first use, which takes a while) and WINEDEBUG silences Wine's own
# diagnostics. `cg_cross_present` says whether all three are there and, if not, names what
# is missing in CG_CROSS_MISSING.

CG_WIN_TARGET=x86_64-pc-windows-gnu
CG_MINGW_CC=x86_64-w64-mingw32-gcc
export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER="$CG_MINGW_CC"
export WINEPREFIX="${WINEPREFIX:-$PWD/target/wine}"
export WINEDEBUG="${WINEDEBUG:--all}"
# No desktop integration, no Mono or Gecko installer dialogs when the prefix is created.
export WINEDLLOVERRIDES="${WINEDLLOVERRIDES:-mscoree,mshtml=;winemenubuilder.exe=d}"

cg_cross_find() {  # sets CG_WINE to the Wine loader of the wine64 package, or ""
    CG_WINE=""
    if command -v wine64 >/dev/null 2>&1; then
        CG_WINE="$(command -v wine64)"
        return 0
    fi
    local f
    while IFS= read -r f; do
        case "$f" in
            */lib/wine/wine64 | */lib64/wine/wine64 | */wine/wine64)
                if [ -x "$f" ] && [ ! -d "$f" ]; then
                    CG_WINE="$f"
                    return 0
                fi
                ;;
        esac
    done < <(dpkg -L wine64 2>/dev/null || true)
}

cg_cross_present() {  # 0 if the target, the compiler and Wine are all there
    CG_CROSS_MISSING=""
    rustup target list --installed 2>/dev/null | grep -qx "$CG_WIN_TARGET" \
        || CG_CROSS_MISSING+=" rust-target:$CG_WIN_TARGET"
    command -v "$CG_MINGW_CC" >/dev/null 2>&1 || CG_CROSS_MISSING+=" $CG_MINGW_CC"
    [ -n "$CG_WINE" ] || CG_CROSS_MISSING+=" wine64"
    CG_CROSS_MISSING="${CG_CROSS_MISSING# }"
    [ -z "$CG_CROSS_MISSING" ]
}

cg_cross_find
