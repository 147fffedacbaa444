"""Infrastructure every layer uses: errors, atomic outputs and --force rules, interrupts, parallel
executors, JSON helpers, angles, distances (d_orig/d_rev) and the assessment contract.

Import the modules themselves (``from revtool.core.errors import ...``); this package
imports nothing, so loading one module costs only that module.
"""
