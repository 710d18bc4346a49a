"""The package version and the distribution's name (one place; pyproject reads the version).

The distribution is ``npr-render`` on the package index (``npr`` there is another
project); it installs the ``nprcli`` import package and the ``npr`` command.
"""

__version__ = "0.1.0"
DISTRIBUTION = "npr-render"
