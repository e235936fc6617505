"""apdesk — a measurement workspace for algebro-projective photogrammetry.

After G. Brandstätter, *Fundamentals of Algebro-Projective Photogrammetry* (1996).
Layers (dependencies point one way): ``qt → commands → export, io → project → core``.
"""

__version__ = "0.1.0"
