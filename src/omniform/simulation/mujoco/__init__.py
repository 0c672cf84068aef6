"""The MuJoCo physics backend (``backend: mujoco``): rigid Nexus robots, contacts, ray-cast lidar, video.

* :mod:`.model` builds the MuJoCo model of a scenario;
* :mod:`.physics` steps it (velocity servos, moving obstacles, contacts, odometry);
* :mod:`.lidar` casts the lidar rays and applies the 2D engine's noise model;
* :mod:`.render` draws frames and the MP4 headlessly (EGL, else OSMesa).
"""

import logging
import os

# offscreen rendering without a display: MuJoCo picks its GL backend when it is first imported
os.environ.setdefault("MUJOCO_GL", "egl")
# PyOpenGL (imported by mujoco) reports at INFO that its optional C accelerator is missing
logging.getLogger("OpenGL").setLevel(logging.WARNING)
