"""Load a script that is not a module of a package (a make script, a campaign's tool) by
its path, for the tests of what it computes."""
import importlib.util
from pathlib import Path


def load_script(path, name: str | None = None):
    """The module the Python file ``path`` defines (its top level run once), named
    ``name`` (default: the file's stem)."""
    path = Path(path)
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
