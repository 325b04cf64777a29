# Closed-loop evaluation in the MuJoCo benchmark (argus_bench.evaluate): five regions x K object layouts.
task: ${oc.select:dataset.task,pick_place}
regions: [a, b, c, d, e]
episodes_per_region: 10
seed: 0
layouts: shared                 # the layout family (argus_bench.evaluate.LAYOUTS): shared (every result so far) | sealed (the protocol's)
image_size: null                # null: the training images' size
max_steps: null                 # null: the task's episode limit
videos_per_region: 1
num_envs: null                  # environments stepping together, one policy call per step (null: all, at most 50)
