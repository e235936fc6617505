"""The algebro-projective geometry of Brandstätter (1996). numpy only: no Qt, no I/O.

Conventions are stated once in :mod:`apdesk.core.conventions`.
"""
