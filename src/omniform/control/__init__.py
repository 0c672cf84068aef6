"""omniform.control: the control laws, each robot from its local information (SPEC §1–2).

One package per law, each written once as a per-robot step: :mod:`.reactive` (eqs. 3.2–3.11) and
:mod:`.dwa` (eqs. 3.12–3.14); :mod:`.params` resolves a scenario into the compiled parameter
vector, :mod:`.gains` decides the gains the robots actually use, :mod:`.reference` moves the
centroid reference along the goal path.
"""
