"""ddr-pursuit: the distribution's one import package.

The code lives where its module name says: ``ddr_pursuit/controller/loop.py`` is
``ddr_pursuit.controller.loop``. The repository's top-level ``controller``, ``bridge`` and
``sim`` are symbolic links into this package (the layout the project was specified with);
each refuses to import under the short name, so a module is loaded once, under one name
(``docs/architecture.md`` says why). ``tools/`` at the top level is the workshop
(benchmarks, studies, the QEMU launcher): it is not in the wheel and nothing in this
package imports it.
"""


def package_root() -> str:
    """The directory that holds the ``ddr_pursuit`` package [path]: a checkout's root or site-packages.

    A child process (``python -m ddr_pursuit.sim.autopilot``) is started with it on ``PYTHONPATH``
    or as its working directory, so it imports the same code as its parent.
    """
    import os
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
