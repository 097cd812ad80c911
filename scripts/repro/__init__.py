"""Bookkeeping of the reproduction grid (scripts/reproduce, scripts/figures): the units of
work, their results on disk, the measured rates, the statistics and the figures."""
