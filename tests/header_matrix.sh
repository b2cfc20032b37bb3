#!/bin/sh
# Header matrix: each header alone, declarations only and with its implementation, as C99 and
# C++11, with gcc in default / float / no-malloc / static configurations and clang in the
# default one; then nm must show only the header's own prefix among exported symbols; and the
# version on line 1 of the doc block must be the one the version macros give.
# usage: tests/header_matrix.sh [header.h ...]   (default: *.h and examples/*.h)
set -u
top=$(cd "$(dirname "$0")/.." && pwd)
[ $# -gt 0 ] || set -- $(cd "$top" && ls *.h examples/*.h)
t=$(mktemp -d); trap 'rm -rf "$t"' EXIT
W="-Wall -Wextra -pedantic -Werror -Wshadow"
fail=0; n=0; all="$*"
info() { # header -> "MACRO prefix"
  case "$(basename "$1")" in
    simplex_mesh.h) echo "SIMPLEX_MESH smesh_";;
    vfc.h)          echo "VFC vfc_";;
    gmm_reg.h)      echo "GMM_REG gmmreg_";;
    sph_demons.h)   echo "SPH_DEMONS sphd_";;
    ccbd.h)         echo "CCBD ccbd_";;
    ssm_pca.h)      echo "SSM_PCA ssm_";;
    shape_io.h)     echo "SHAPE_IO sio_";;
    synth.h)        echo "SYNTH synth_";;
    render.h)       echo "RENDER render_";;
    *)              echo "";;
  esac
}
compilers="gcc g++"
command -v clang >/dev/null 2>&1 && compilers="$compilers clang clang++"
for h in "$@"; do
  set -- $(info "$h"); M=${1:-}; P=${2:-}
  [ -n "$M" ] || { echo "matrix: unknown header $h" >&2; fail=1; continue; }
  hp="$top/$h"
  # version: "x.h - vA.B.C - ..." on line 1 against X_VERSION_MAJOR/MINOR/PATCH and X_VERSION
  # (= A*10000 + B*100 + C); a header still on the single-number form only gets a warning.
  v=$(head -1 "$hp" | sed -n 's/^.* - v\([0-9][0-9]*\)\.\([0-9][0-9]*\)\.\([0-9][0-9]*\) - .*$/\1 \2 \3/p')
  if [ -z "$v" ]; then echo "FAIL $h: line 1 has no ' - vA.B.C - ' version"; fail=1
  else
    set -- $v
    printf '#include "%s"\n#if %s_VERSION != %s * 10000 + %s * 100 + %s\n#error "%s_VERSION"\n#endif\n' "$hp" "$M" "$1" "$2" "$3" "$M" > "$t/v.c"
    printf '#if %s_VERSION_MAJOR != %s || %s_VERSION_MINOR != %s || %s_VERSION_PATCH != %s\n#error "%s_VERSION_MAJOR/MINOR/PATCH"\n#endif\n' "$M" "$1" "$M" "$2" "$M" "$3" "$M" >> "$t/v.c"
    if grep -q "define ${M}_VERSION_MAJOR" "$hp"; then
      gcc -std=c99 -fsyntax-only "$t/v.c" 2>"$t/err" || { echo "FAIL $h: line 1 says v$1.$2.$3, the version macros differ"; head -5 "$t/err"; fail=1; }
    else
      head -4 "$t/v.c" > "$t/v1.c"
      gcc -std=c99 -fsyntax-only "$t/v1.c" 2>/dev/null || echo "WARN $h: ${M}_VERSION is not v$1.$2.$3 of line 1"
      echo "WARN $h: single-number ${M}_VERSION; docs/conventions.md asks for ${M}_VERSION_MAJOR/MINOR/PATCH"
    fi
  fi
  for cfg in default float nomalloc static; do
    case $cfg in
      default) D="";; float) D="-D${M}_USE_FLOAT";; nomalloc) D="-D${M}_NO_MALLOC";; static) D="-D${M}_STATIC";;
    esac
    for impl in decl impl; do
      src="$t/u.c"
      if [ $impl = impl ]; then printf '#define %s_IMPLEMENTATION\n#include "%s"\n#include "%s"\nint main(void){return 0;}\n' "$M" "$hp" "$hp" > "$src"
      else printf '#include "%s"\n#include "%s"\nint main(void){return 0;}\n' "$hp" "$hp" > "$src"; fi
      cp "$src" "$t/u.cpp"
      # clang (when present) in the default configuration only: the other configurations'
      # code is the same C under other macros, which gcc and g++ compile in every configuration
      ccs="gcc g++"; [ $cfg = default ] && ccs=$compilers
      for cc in $ccs; do
        case $cc in *++) f="$t/u.cpp"; std=-std=c++11;; *) f="$t/u.c"; std=-std=c99;; esac
        n=$((n+1))
        if ! $cc $std $W $D -c "$f" -o "$t/u.o" 2>"$t/err"; then
          echo "FAIL $h [$cfg $impl $cc $std]"; head -20 "$t/err"; fail=1; continue
        fi
        if [ $impl = impl ] && [ $cfg != static ]; then
          bad=$(nm -g --defined-only "$t/u.o" | awk '{print $3}' | grep -v "^main$" | grep -v "^${P}" || true)
          if [ -n "$bad" ]; then echo "FAIL $h [$cfg $cc] exports outside ${P}*: $bad"; fail=1; fi
        fi
        if [ $cfg = static ] && [ $impl = impl ]; then
          bad=$(nm -g --defined-only "$t/u.o" | awk '{print $3}' | grep -v "^main$" || true)
          [ -z "$bad" ] || { echo "FAIL $h [static $cc] exports: $bad"; fail=1; }
        fi
      done
    done
  done
done
[ $fail = 0 ] && echo "header matrix: $n compilations passed ($all)"
exit $fail
