"""The flow solver's CG and V-cycle: they live in :mod:`wcm_core.krylov` (the implicit
forming solve uses them too); re-exported here under their old names."""

from wcm_core.krylov import FLOOR, dot, pcg, roundoff_floor, vcycle

__all__ = ["FLOOR", "dot", "pcg", "roundoff_floor", "vcycle"]
