"""dem_orch: DEM simulations of fresh-concrete flow tests, from a mix and a scene to metrics."""

__version__ = "0.1.0"
