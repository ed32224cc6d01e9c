"""esm_lit.models: the ESMN sub-networks as plain ``nn.Module``s (no Lightning here).

* bvu_mapper: per-frame local mappers g (PaperMapper, AuthorsMapper, build_mapper)
* merge: the BVU merge U (TanhMerge paper, ClampMerge authors, GatedMerge)
* bvu: the recurrent Boundary Vector Unit (BVU)
* baselines_local: BiClassiMapper, ChanceMapper
* pu: place nets and the triplet loss
* grid_memory: the Grid Unit external memory (EgocentricMemory, WorldMemory, ExpandableMemory)
* corrector: MapCorrector (3D-CNN); baselines_global: LSTMDirect, CNN3DDirect
"""
from .baselines_local import BiClassiMapper, ChanceMapper, biclassi_merge
from .baselines_global import CNN3DDirect, LSTMDirect
from .bvu import BVU, warp_roundtrip
from .bvu_mapper import MAPPERS, AuthorsMapper, PaperMapper, build_mapper
from .corrector import MapCorrector
from .grid_memory import EgocentricMemory, ExpandableMemory, GridMemory, WorldMemory
from .merge import MERGES, ClampMerge, GatedMerge, TanhMerge, build_merge
from .pu import (PLACE_NETS, AuthorsPlaceNet, PaperPlaceNet, build_place_net, embedding_distance, pair_distance,
                 triplet_loss)

__all__ = [
    "BiClassiMapper", "ChanceMapper", "biclassi_merge",
    "CNN3DDirect", "LSTMDirect", "MapCorrector",
    "BVU", "warp_roundtrip",
    "MAPPERS", "AuthorsMapper", "PaperMapper", "build_mapper",
    "EgocentricMemory", "ExpandableMemory", "GridMemory", "WorldMemory",
    "MERGES", "ClampMerge", "GatedMerge", "TanhMerge", "build_merge",
    "PLACE_NETS", "AuthorsPlaceNet", "PaperPlaceNet", "build_place_net", "embedding_distance", "pair_distance",
    "triplet_loss",
]
