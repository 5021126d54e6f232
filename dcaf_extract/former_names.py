"""Former module names that keep working after the modules moved into their stages.

Code written against ``dcaf_extract.series`` or ``dcaf_sim.runfile`` still imports: a
former name is the same module object as its new one (``dcaf_extract.series is
dcaf_extract.snapshot.series``), so attributes set through either are seen through
both. The package's own code and tests use the new names; docs/design.md has the map.
"""

import importlib
import importlib.abc
import importlib.util
import sys

__all__ = ["FormerNames", "install"]


class FormerNames(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """A finder that gives the module of a new name for a former one.

    Parameters
    ----------
    names : dict
        Former dotted name -> new dotted name.
    """

    def __init__(self, names):
        self.names = dict(names)

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in self.names:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        return importlib.import_module(self.names[spec.name])

    def exec_module(self, module):
        """The new module is already executed."""


def install(names):
    """Make the former names of ``names`` (former -> new) importable, once."""
    for finder in sys.meta_path:
        if isinstance(finder, FormerNames):
            finder.names.update(names)
            return finder
    finder = FormerNames(names)
    sys.meta_path.insert(0, finder)  # before the path finder: one module, not a copy
    return finder
