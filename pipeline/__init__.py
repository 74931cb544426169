"""seatrial: sea-trial archives -> Nomoto K/T, Hasegawa's J, IMO checks and model gaps.

Layers (see ARCHITECTURE.md): ``pipeline.physics`` holds pure, vectorised
physics; one module per stage does I/O around it; ``pipeline.cli`` only wires.
"""

__version__ = "0.1.0"
