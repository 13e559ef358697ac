# lr * (1 - step/total_steps)^power per optimiser step (total_steps from the trainer)
_target_: ross.tasks.schedules.poly
_partial_: true
power: 0.9
warmup_steps: 0
