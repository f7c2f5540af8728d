"""The algorithms (flat SAC+HER, L2R, DAC; the hierarchy: LGR2, LGR2-No-HER, HIER, HAC), their typed
options and their registry."""
