"""Cross-validation of Beck's column: suites, runner, metrics, studies, reports, the CLI."""

from importlib.metadata import PackageNotFoundError, version as _version

#: the installed distribution's name (pyproject ``[project] name``)
DISTRIBUTION = "becks-column-crossval"

try:
    __version__: str = _version(DISTRIBUTION)
except PackageNotFoundError:  # run from a checkout that was never installed
    __version__ = "0+unknown"
