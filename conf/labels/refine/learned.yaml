# A small CNN that reads the projected labels and the radar image, trained on twin sequences with
# truth (ross/datasets/labelgen/refine/learned.py; benchmarks/bench_refine.py trains and measures it).
#   ross labels ... refine=learned [refine.model=PATH.pt]
kind: learned
model: twin_trail   # a shipped refiner (ross/datasets/labelgen/refine/models/<name>.pt) or a .pt path
threads: 1          # torch threads of the refinement (each label-generation worker)
