# The per-index macros of a fixed-point header as C initialisers, for
# fuzz/fuzz_fixed.c and fuzz/golden_fixed.c (c_tests/Makefile runs it: awk -v M=KR6X
# -f fuzz/fx_arrays.awk kr6.h > fx_arrays.h).
#
# Every family  #define <M>_<NAME><i>_<MIN|MAX|ERR> (...)  with i = 0, 1, ... (the
# joint limits Q0_MIN.., an input box TAU0_MAX.., an output's bounds
# MASS_MATRIX_D0_ERR..) becomes
#     #define FX_<NAME>_<MIN|MAX|ERR> {<M>_<NAME>0_..., <M>_<NAME>1_..., ...}
#     #define FX_<NAME>_<MIN|MAX|ERR>_N <count>
# naming the header's own macros (no value is copied). A family whose indices
# are not 0..count-1 gives an #error: the header is not one this script reads.
# POSIX awk (mawk, gawk, busybox).
BEGIN {
    nkeys = 0
}
$1 == "#define" && index($2, M "_") == 1 {
    name = substr($2, length(M) + 2)
    suffix = substr(name, length(name) - 3)
    if (suffix != "_MIN" && suffix != "_MAX" && suffix != "_ERR") {
        next
    }
    body = substr(name, 1, length(name) - 4)
    if (!match(body, /[0-9]+$/) || RSTART == 1) {
        next
    }
    base = substr(body, 1, RSTART - 1)
    if (base !~ /^[A-Z_]*[A-Z_]$/) {
        next
    }
    idx = substr(body, RSTART) + 0
    key = base suffix
    if (!(key in count)) {
        keys[++nkeys] = key
        count[key] = 0
        top[key] = -1
    }
    if ((key, idx) in macro) {
        bad[key] = 1
    }
    macro[key, idx] = $2
    count[key]++
    if (idx > top[key]) {
        top[key] = idx
    }
}
END {
    for (k = 1; k <= nkeys; ++k) {
        key = keys[k]
        if (bad[key] || top[key] != count[key] - 1) {
            printf "#error \"fx_arrays.awk: the indices of %s_%s are not 0..%d\"\n", M, key, count[key] - 1
            continue
        }
        line = "#define FX_" key " {"
        for (i = 0; i < count[key]; ++i) {
            line = line (i ? ", " : "") macro[key, i]
        }
        print line "}"
        print "#define FX_" key "_N " count[key]
    }
}
