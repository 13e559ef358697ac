_target_: ross.tasks.schedules.cosine
_partial_: true
min_factor: 0.0
warmup_steps: 50
