"""Writers of a run's output directory: summary, history, probes, ParaView files, plots."""

from .history import HistoryWriter, read_csv
from .probes import Probe, ProbeSet
from .summary import write_json
from .vtk import VtkWriter

__all__ = ["HistoryWriter", "Probe", "ProbeSet", "VtkWriter", "read_csv", "write_json"]
