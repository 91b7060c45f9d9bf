"""Photo geotagging, AMIGO on pycolmap with cached scene models (see docs/photos.md).

Stages, each a module with typed inputs and outputs:
:mod:`~geosense.photos.collection` (photos + GPS, checked) -> :mod:`~geosense.photos.index`
(SIFT, visual index, retrieval) -> :mod:`~geosense.photos.retrieve` (retrieve and verify) ->
:mod:`~geosense.photos.cluster` (GPS clusters) -> :mod:`~geosense.photos.sfm` (reconstruction,
upright vector) / :mod:`~geosense.photos.cache` (scene models in the index) ->
:mod:`~geosense.photos.register` (absolute pose) -> :mod:`~geosense.photos.georegister`
(2-D similarity, :class:`GeoContext`) -> :mod:`~geosense.photos.locate` (:func:`geotag_photo`,
one page of stage calls). Settings: :mod:`~geosense.photos.config`; pycolmap plumbing (seeds,
scratch databases, the index lock): :mod:`~geosense.photos.colmap`.
"""
