"""revtool's exceptions: one base class, one subclass per concern.

Library code raises these with a message that names the file, field or value at fault;
the CLI turns them into a single ``error: ...`` line (exit 1). Any other exception
escaping to the CLI is a bug.
"""

from __future__ import annotations


class RevtoolError(Exception):
    """Base class of every error revtool reports to a user."""

    exit_code = 1


class UsageError(RevtoolError):
    """Inconsistent or invalid command-line usage (exit 2)."""

    exit_code = 2


class LogError(RevtoolError):
    """A log or bag that cannot be opened or read (missing, corrupt, truncated, unsupported)."""


class TopicError(LogError):
    """A required topic is missing or ambiguous in a log."""


class StepTableError(LogError):
    """A log's content cannot become a valid step table (no steps, bad states, mismatched beams)."""


class InconsistentLogError(StepTableError):
    """A log that contradicts itself (a summary failing its CRC, an index listing a chunk
    twice, a step ending before it starts, a label contradicting its action id): an error
    for every command, ``inspect`` included."""


class ModelFileError(RevtoolError):
    """A model/table file that is damaged, of an unsupported version, or fails its checksum."""


class ModelError(RevtoolError):
    """A model that cannot be learned or queried with the given data (no reversals, wrong width)."""


class PairsError(RevtoolError):
    """Reverse-pair identification cannot run on the given data, or a pairs file is invalid."""


class EvaluationError(RevtoolError):
    """An evaluation that cannot run on the given logs (no ground truth, mismatched channels)."""


class RulesError(RevtoolError):
    """An invalid safety-rules file (unknown action, channel or predicate)."""


class UnsignedModelWarning(UserWarning):
    """A model file or export of a format without a checksum, read because the caller
    asked (``allow_unsigned=True``, ``--allow-unsigned``): edits to it cannot be detected."""


class LogWarning(UserWarning):
    """Something about a log its reader must be told (a damaged index read another way, a topic
    of a conventional name but another type, scans contradicting their log times): the commands
    print each as one ``warning: ...`` line, ``inspect`` shows it and ``--json`` carries it."""


class OutputExistsError(UsageError):
    """An output path exists and ``--force`` was not given."""

    exit_code = 1


__all__ = [
    "EvaluationError",
    "InconsistentLogError",
    "LogError",
    "LogWarning",
    "ModelError",
    "ModelFileError",
    "OutputExistsError",
    "PairsError",
    "RevtoolError",
    "RulesError",
    "StepTableError",
    "TopicError",
    "UnsignedModelWarning",
    "UsageError",
]
