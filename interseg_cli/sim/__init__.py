"""interseg_cli.sim: the MuJoCo simulation of the robot at the table.

``config`` ([sim] table), ``objects`` and ``textures`` (procedural registries), ``scene`` (MJCF
generation and settling), ``sensors`` (Xtion, Bumblebee2, depth noise), ``primitives`` (hand and
the five primitives), ``groundtruth`` (touching pairs, poses read from the physics state).
Importing the package selects the headless GL backend (EGL, else OSMesa) before MuJoCo loads.
"""

from interseg_cli.sim.sensors import ensure_gl_backend

ensure_gl_backend()

__all__ = ["ensure_gl_backend"]
