"""revtool: reversibility-based robot safety from robot logs.

"Don't do things you can't undo": learn from logs which actions can be reversed,
which actions undo each other, and export models for a robot's safety governor.
The method is from Gavšin, "Intrinsic Robot Safety through Reversibility of Actions".
"""

from revtool._version import __version__

__all__ = ["__version__"]
