"""Colours shared by the planar and the 3-D swing animations (:mod:`dynshape.report.animation`)."""

HIT, MISS, GHOST = "#2ca02c", "#d62728", "0.55"
UMAX, NOISE, BAT, ARM = "#1f77b4", "#d62728", "#ff7f0e", "0.15"
