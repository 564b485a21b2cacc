"""The pieces of `kr6gen report` (kr6gen/report.py is the entry point).

cvariant    a generated variant compiled through cffi: generic calls from the
            header's prototypes, number codecs, and a C timing harness
trajectory  the oblique line through two singularities, followed with the kernels
figures     the PNG figures (the paper's Figs. 11-19)
document    REPORT.md and report.json
"""
