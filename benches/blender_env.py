"""How the bench drivers run Blender's Cycles on a glTF (benches/cycles_share.py): the
command line and its environment."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def cycles_command(blender, scene, res, spp, out, seed=None):
    """Blender rendering `scene` with Cycles at res² and `spp` into `out` (EXR); a failing
    script fails the process."""
    cmd = [blender, "-b", "--python-exit-code", "1", "-P", os.path.join(HERE, "cycles_share.py"),
           "--", os.path.abspath(scene), str(res), str(spp), out]
    return cmd + ([str(seed)] if seed is not None else [])


def blender_env(**extra):
    """os.environ with `extra`, less this interpreter's folders on PATH: Debian's Blender
    takes its Python's home from the first python3 there, and a pyenv or venv Python
    lacks Debian's numpy, which Blender's glTF importer needs."""
    path = os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep)
                           if not os.path.abspath(d).startswith(sys.prefix))
    return dict(os.environ, PATH=path, **extra)
