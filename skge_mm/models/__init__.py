"""skge_mm.models: backbones, necks, heads, losses, the SDC view transform,
the data preprocessor and the ``SKGEDriver`` segmentor.

Importing the package imports none of them (so that a tool's ``--help``
stays fast); :mod:`skge_mm.models.registration` imports the subpackages,
which register their classes.
"""
