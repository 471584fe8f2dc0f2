"""The core of a search of several sorties (docs/searches.md): what a sortie's plan adds when earlier
sorties flew (:mod:`.geojson`: the search section of the plan GeoJSON, the earlier tracks, the
predicted looks) and the CLI's ``plan --after`` (:mod:`.after`: the earlier sorties read from their
plan files). The posterior after flown looks is the model's (:mod:`pde_search.model.posterior`), the
flight logs the flight stage's (:mod:`pde_search.flight.logs`)."""
