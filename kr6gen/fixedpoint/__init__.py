"""The fixed-point variant of the generated C (issue 5).

Range analysis, Q formats, error bounds, elementary functions, printer and the
render entry points fixed_files / fixed_bounds_table (kr6gen.fixedpoint.render).
"""

from .analysis import FixedPointError
from .domain import FixedDomain
from .render import build_fixed, fixed_bounds_table, fixed_files

__all__ = ["FixedPointError", "FixedDomain", "build_fixed", "fixed_bounds_table",
           "fixed_files"]
