"""The road model: the ribbon on an arc-length grid (:class:`Road`), its fit through
measured points, its readers (CSV, GPX, KML, FIT, 3D bounds, TUM ribbons), synthetic and
procedural roads, GPS-survey noise, the bundled real roads, and a cache of what other
rooms derive from a road.

May import: ``descent_env.errors``, ``descent_env.paths``.
"""

from descent_env.road.bundled import BUNDLED, load_road
from descent_env.road.ribbon import Road, RoadSegment, SmoothingReport, concatenate

__all__ = ["BUNDLED", "Road", "RoadSegment", "SmoothingReport", "concatenate", "load_road"]
