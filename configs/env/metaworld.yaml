# Closed-loop evaluation on a Meta-World task (argus_bench.evaluate over argus_bench.metaworld): five regions x K
# layouts, in the same batched loop and table as the tabletop.
#   python eval.py expert=true env=metaworld env.task=pick-place-v3 env.episodes_per_region=10
task: ${oc.select:dataset.task,pick-place-v3}
regions: [a, b, c, d, e]
episodes_per_region: 10
seed: 0
layouts: shared                 # the layout family (argus_bench.evaluate.LAYOUTS): shared (every result so far) | sealed (the protocol's)
image_size: null                # null: the training images' size (the expert: 128)
max_steps: null                 # null: the task's episode cap (argus_bench.metaworld.tasks.MAX_EPISODE_STEPS)
videos_per_region: 1
num_envs: null                  # environments stepping together, one policy call per step (null: all, at most 50)
