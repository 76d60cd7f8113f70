"""The package's exceptions: one base, specific subclasses.

The core raises these; the command-line layer turns them into one readable line and an exit code
(`UsageError` and its subclasses: 2, anything else: 1).
"""


class SsrlError(Exception):
    """Base of every error ssrl_ros raises on purpose."""


class UsageError(SsrlError):
    """The caller asked for something invalid (a bad name or value)."""


class UnknownKindError(UsageError):
    """A data-set kind that does not exist."""


class UnknownRuleError(UsageError):
    """An update rule that does not exist."""


class ParameterError(UsageError):
    """A hyper-parameter, phase interval or size outside its valid range."""


class ConfigError(SsrlError):
    """A configuration file is missing or malformed."""


class DataFileError(SsrlError):
    """A data, checkpoint or results file cannot be read or is not what it claims to be."""


class OutputExistsError(SsrlError):
    """An output path exists and overwriting it was not allowed."""
