"""interseg_cli.sim: the MuJoCo simulation of the robot at the table.

``config`` ([sim] table), ``objects`` and ``textures`` (procedural registries), ``scene`` (MJCF
generation and settling), ``sensors`` (Xtion, Bumblebee2, depth noise), ``primitives`` (hand and
the five primitives), ``groundtruth`` (touching pairs, poses read from the physics state).
Importing the package makes the headless GL backend (EGL, else OSMesa) be selected before
MuJoCo loads (``gl.select_before_mujoco``: when ``mujoco`` is first imported).
"""

from interseg_cli.sim.gl import ensure_gl_backend, select_before_mujoco

select_before_mujoco()

__all__ = ["ensure_gl_backend"]
