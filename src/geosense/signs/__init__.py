"""Sign localization (paper 1): words read on signs + compass bearings -> where the reader is.

``observations`` (parse and bound an observation file) -> ``words`` (filters, map-dictionary
spell correction) -> ``association`` (candidate landmarks per word) -> ``particles`` (the
importance-sampling filter) -> ``results`` (:class:`~geosense.signs.results.Estimate`);
``locate.locate_signs`` runs them in order. ``from_photos`` is the bridge from text spotting
(:mod:`geosense.spotting`) to observations; ``tiled`` solves the tiles of a tile folder
(:mod:`geosense.tiles`). This package reads words, never pixels, and no map layer imports it.
"""
