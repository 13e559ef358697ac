# The labels of a world cell voted across the scans that see it (ross/datasets/labelgen/refine/consistency.py).
#   ross labels ... refine=consistency refine.min_share=0.75
kind: consistency
cell_m: 0.125     # world cell edge (m); null = the grid's resolution
min_votes: 8      # a cell decides only with at least this many votes ...
min_share: 0.75   # ... and its most frequent label holding at least this share of them
