# Projection rule `majority`: the most frequent label of the column (within the height band).
defaults:
  - base
  - _self_

rule: majority
