"""The engines' sensing parts (``sensing.mode``): :mod:`.ideal` (exact local observations) and
:mod:`.lidar_sensing` (the simulated lidar's scans through the compiled perception, held and moved
by odometry between scans, :mod:`.between_scans`)."""
