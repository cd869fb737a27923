"""Writers of the docs pages' table blocks (:mod:`marl_uav.results.tables`), one module per
page: ``marl_uav.results.pages.sizing:aoi`` writes a table of docs/sizing.md."""
