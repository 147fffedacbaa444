"""The one compiled part of revtool: sim_logger.mcap_log's per-step records packed in C.

Everything else is in pyproject.toml. ``_sim_logger_records`` is a top-level module, so the
tests of a checkout (which import ``sim_logger`` from the checkout) find the one pip built
into the environment. ``optional``: where it does not build (no C compiler), revtool installs
without it and the writer packs every record with ``struct`` (the same bytes, slower).
``-ffp-contract=off``: no fused multiply-add, so its doubles are Python's.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension("_sim_logger_records", sources=["sim_logger/_records.c"], extra_compile_args=["-ffp-contract=off"],
                  optional=True),
    ],
)
