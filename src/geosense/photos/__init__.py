"""Photo geotagging, AMIGO on pycolmap with cached scene models (see docs/photos.md).

Stages: :mod:`~geosense.photos.collection` (photos + GPS) -> :mod:`~geosense.photos.index`
(SIFT, visual index, retrieval) -> :mod:`~geosense.photos.scene` (GPS clusters, SfM, upright
vector, cache, registration) -> :mod:`~geosense.photos.georegister` (2-D similarity,
:class:`GeoContext`) -> :mod:`~geosense.photos.locate` (:func:`geotag_photo`).
"""
