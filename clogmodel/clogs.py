"""What a clog is, in every engine and record: the paper's stop threshold and the codes
of how a clog ends. Imports nothing.

A stop of the flow that lasts at least ``STOP_THRESHOLD`` separates two avalanches
(the paper counts stops >= 1 s as clogs). A clog ends ``released`` (the arch broke by
itself), ``flushed`` (the protocol cleared it) or ``blocked`` (still standing when the
run ended). Engines store the integer codes; records store the names, ``ENDED[code]``.
"""

STOP_THRESHOLD = 1.0  # [s]

RELEASED, FLUSHED, BLOCKED = 0, 1, 2
ENDED = ("released", "flushed", "blocked")
