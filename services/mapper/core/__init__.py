"""Mapper cores: pure numpy/cv2 (no FastAPI, Redis or httpx).

- :mod:`.config`: the thesis's mapping and frontier numbers, in one frozen dataclass
- :mod:`.projection`: depth + pose + camera -> point cloud in the episode frame
- :mod:`.layout`: integrate one observation into a :class:`~objnav.layout_map.LayoutMap`
- :mod:`.frontiers`: frontier chains, FMM distance, cost-utility, best k
- :mod:`.context`: field-of-view triangles (masked by obstacles) and frame association
- :mod:`.objects`: goal localisation (detections -> object cells -> instances)
- :mod:`.episode`: one episode's state and the operations the API exposes
- :mod:`.render`: the map as a picture for people
"""
