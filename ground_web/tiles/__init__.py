"""Offline map tiles: an operator's MBTiles file, a bounded cache, and an upstream XYZ source.

The browser loads every tile from the station (``/tiles/{z}/{x}/{y}``). The station answers from
the MBTiles file first, then from its cache, then from the configured upstream, which it asks
only for tiles the map shows. Pure decisions (tile addresses, the TMS flip, what an upstream
answer means, which cached tiles to evict) live in :mod:`~ground_web.tiles.grid`,
:mod:`~ground_web.tiles.policy` and :mod:`~ground_web.tiles.lru`; the SQLite files and the
network are thin adapters (:mod:`~ground_web.tiles.cache`, :mod:`~ground_web.tiles.mbtiles`,
:mod:`~ground_web.tiles.service`).
"""
