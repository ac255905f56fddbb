"""The environment in which the bench drivers run Blender (benches/cycles_share.py)."""
import os
import sys


def blender_env(**extra):
    """os.environ with `extra`, less this interpreter's folders on PATH: Debian's Blender
    takes its Python's home from the first python3 there, and a pyenv or venv Python
    lacks Debian's numpy, which Blender's glTF importer needs."""
    path = os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep)
                           if not os.path.abspath(d).startswith(sys.prefix))
    return dict(os.environ, PATH=path, **extra)
