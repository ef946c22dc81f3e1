"""aptk, the appearance and transport toolkit, from Python.

Every function is a call into aptk's C++ library (the same code as the aptk command line):
numpy arrays in, results whose arrays are numpy and whose ``summary`` is a dict (status, why
it stopped, iterations, seconds, the options given and used). Options are keywords with the
library's defaults, named as in the result files' ``option.<name>`` attributes.

    import aptk, h5py
    X = h5py.File("svbrdf.h5")["svbrdf"][...]            # y, x, light, view, channel
    f = aptk.nmf(X.reshape(X.shape[0] * X.shape[1], -1), rank=4)
    print(f.summary["status"], f.relative_error(X.reshape(f.W.shape[0], -1)))
    weights = f.W.reshape(X.shape[0], X.shape[1], 4)       # one weight map per material

Long calls release the GIL, report to ``progress=callable(stage, done, total, detail)``
(return False to cancel) and stop on Ctrl-C (KeyboardInterrupt). Files: ``load`` and
``save`` read and write aptk's HDF5 layouts (docs/file-format.md), which h5py reads too.
Acquisition: ``acquire(device, planner=...)`` with a device spec or a Python ``Device``.
"""

from ._aptk import *  # noqa: F401,F403
from ._aptk import __version__  # noqa: F401


class Device:
    """A rig driven from Python: subclass and implement ``capture``.

    ``capture(patterns)`` receives a list of projector patterns (arrays of h x w, or
    views x h x w, values in [0, 1]), shows each, and returns one camera frame per pattern
    (digital numbers, h x w or flat). Pass the device to ``aptk.acquire`` with its
    ``projector_size=(w, h)``, ``camera_size=(w, h)`` and the camera's radiometry.

    A rig that can change its exposure defines ``set_exposure(seconds)``: auto-exposure then
    meters through it before planning (``camera_exposure`` is where it starts); without it the
    exposure stays ``camera_exposure``.
    """

    def capture(self, patterns):
        raise NotImplementedError("a Device subclass implements capture(patterns) -> frames")

    def resume_after(self, frames):
        """A resumed run replayed ``frames`` journaled frames before asking for more."""
