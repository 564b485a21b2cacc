"""The benchmark harness behind `kr6gen bench` (entry points in kr6gen.bench).

    discover   what generated/ holds: variants, kernel prototypes
    inputs     the input sets every implementation is called with
    baselines  CasADi's C code generator, SymPy's ccode, the trig floor
    pin_model  the same robot as a Pinocchio model (C++ header and URDF)
    csrc       the per-run C sources: benchmark loops, checks, item table
    build      compilers, flags, object cache
    measure    timing, callgrind, checks
    report     JSON -> console tables, BENCHMARKS.md, docs/bench.png
"""
