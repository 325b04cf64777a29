# The study's protocol (issue "A study a reviewer would accept"), written and committed before any test evaluation.
#
# Two commits make it: this file (what is compared, how it is tuned, measured and judged), then
# configs/study/recipes.yaml (the recipes the tuning search below chose, frozen). Nothing here is changed after a
# test evaluation has run; a changed protocol is a new version with a new results family.
#
# Words: a "row" is a method (configs/row/<row>.yaml); a "cell" is (benchmark, task, regime, row, training seed);
# a "layout" is one object configuration k with its camera pair in a region; regions (a)-(e) are the five novel
# camera regions (argus_bench.cameras), "fixed" is the fixed regime's training camera pair.
version: 1

seeds: [0, 1, 2]                 # training seeds of every row of the grid, fixed in advance, the same for every row

benchmarks:
  tabletop:
    tasks: [pick_place]
    regimes: [fixed, diverse]
    rows: [dp_argus, dp_argus_robust, dp_none, dp_rgbd, dp3, dp_kyc_absolute_ray_scaled, dp_vista_depth, dda_none, dda_argus]
  metaworld:
    tasks: [pick-place-v3, peg-insert-side-v3, shelf-place-v3, pick-place-wall-v3, push-v3]
    regimes: [fixed, diverse]
    rows: [dp_argus, dp_none]
    depth_controls:              # the depth-matched controls on two of the five tasks
      tasks: [pick-place-v3, push-v3]
      rows: [dp_rgbd, dp3]

# The order the grid runs in, so that a partial grid is a sound one; within a block every row gets seed 0 before any
# row gets seed 1 (then seed 2).
priority:
  - search                       # the tuning search below (validation layouts only)
  - tabletop                     # every tabletop row
  - metaworld                    # Meta-World dp_argus and dp_none
  - metaworld.depth_controls     # Meta-World dp_rgbd and dp3

layouts:
  validation:                    # the only layouts anything is chosen on
    family: shared               # argus_bench.evaluate's existing family: layout k is shared by every region
    seed: 1                      # env.seed=1 (family 0 is the exploratory cells' reported family; unused here)
    episodes_per_region: 10
    regions: [fixed, a, b, c, d, e]
  test:                          # sealed: run only by the evaluations listed under `sealed_runs`
    family: sealed               # layouts differ per region (the object seed depends on the region), drawn from
    seed: 0                      #   their own seed stream, apart from the demonstrations and both families above
    episodes_per_region: 30
    regions: [fixed, a, b, c, d, e]   # the training cameras (fixed regime's pair) and the five regions

# The evaluations that may run on the sealed layouts. Each runs once per cell, after its training ended; none of them
# chooses anything. Every other evaluation uses the validation layouts.
sealed_runs:
  - final_eval                   # each cell's final evaluation (EMA weights of the last step), 30 layouts x 6 regions
  - learning_curve               # the cell's kept checkpoints (every 500 steps), the same layouts (success vs passes)
  - fault_sweep                  # issue "The faults a real robot meets": the first 10 sealed layouts (k = 0..9) per
                                 #   region, every level of every fault in configs/fault/, on the cell's last checkpoint

# Equal tuning effort: every image row goes through the same search, on validation layouts only.
search:
  rows: [dp_argus, dp_none, dp_rgbd]
  cells:                         # fixed regime, where plain DP must first succeed at its own cameras
    - {benchmark: tabletop, task: pick_place, regime: fixed}
    - {benchmark: metaworld, task: pick-place-v3, regime: fixed}
  seeds: [0, 1]                  # two training seeds per setting
  evaluation: validation         # layouts.validation: 6 regions x 10 layouts per cell
  # A coordinate search in three stages, the same for every row; each stage starts from the previous stage's
  # winner. "Image size" is each view's size as recorded (raw cameras) or rendered (the canonical view) before the
  # random crop; every row at size S trains on the same demonstrations recorded at S px (400 per task).
  stages:
    - name: image_size
      crop_ratio: 0.9            # DP's standard random crop (eval: the centre crop)
      steps: 3500
      options: [64, 96, 128]
      raw_view_options: [framed64]   # raw-camera rows only: each raw view (recorded at 128 px) cropped to the
                                     #   projection of the dataset's canonical box with the canonical camera's margin
                                     #   (as tightly as the canonical camera frames it) and resized to 64 px
    - name: crop
      options: [0.9, 1.0]        # random crop on / off
    - name: steps
      options: [3500, 7000]      # the cosine schedule ends at the last step in both
  metric: mean validation success over both cells, both seeds and all six regions (240 episodes per setting)
  decision: the highest metric; a difference under 2 percentage points is a tie, and a tie goes to the cheaper
    setting (fewer steps, then the smaller image), else to the stage's incumbent (crop on)
  other_rows:                    # rows outside the search keep their current recipes
    dp_kyc_absolute_ray_scaled: current     # KYC
    dp_vista_depth: current
    dda_none: current            # experiment=cpu_dda
    dda_argus: current
    dp3: plain DP's chosen steps and crop-free point input (512 farthest-point samples of the workspace crop)
    dp_argus_robust: dp_argus's chosen recipe plus the augmentation chosen below
  robust_augmentation:           # dp_argus_robust: training-time extrinsic error and depth model
    cells: [{benchmark: tabletop, task: pick_place, regime: fixed}]
    seeds: [0, 1]
    options:                     # (extrinsic d cm, theta deg; depth model multiple of the published curve)
      - {extrinsic: [1.0, 1.0], depth: 1}
      - {extrinsic: [2.0, 2.0], depth: 2}
    metric: mean validation success over clean, extrinsic levels 2 and 3, depth level 1 and dropout level 2
      (configs/fault/), on the validation layouts
    decision: the highest metric; a difference under 2 percentage points is a tie, and a tie goes to the first option
  target: plain DP at its own training cameras (fixed regime) reaches at least 80% on every task whose scripted expert
    succeeds through the loop at least 90% of the time (expert measured on the validation layouts, training cameras,
    30 episodes); where it cannot within 7,000 steps, its validation learning curve shows it
  cost: each row's whole training cost in wall time, recorded per cell (data preparation, view rendering, training)

recipes_file: configs/study/recipes.yaml   # the second commit: the search's choices, frozen

metric:
  success: an episode succeeds when the task's success check holds before the step limit
  per_region: successes / episodes, per region
  summaries: [training cameras (fixed), (a)-(e) mean, (b)-(e) mean]

intervals:
  method: crossed bootstrap over training seeds and layouts; each replicate resamples the seeds and the layout indices
    k with replacement, jointly, with the same resampled k for every row (and, within a region, every seed), so the
    shared layouts and seeds are respected
  replicates: 10000
  level: 0.95                    # percentile interval
  rng_seed: 0
  paired: each row's difference from dp_argus on the same layouts and seeds, and the (b)-(e) ratio dp_argus / row
  ratio_rule: where plain DP's (b)-(e) success is at most 10%, or its resampled value reaches 0, the paired difference
    is judged instead of the ratio
  verdicts: a goal is met when its interval meets it, not its point estimate

goals:
  - dp_argus at least 80% on tabletop pick_place, both regimes ((a)-(e) mean)
  - dp_argus at least 70% (diverse) and 60% (fixed) on all five Meta-World tasks ((a)-(e) mean)
  - (b)-(e) at least 3x plain DP with the interval's lower bound at least 2x, where plain DP is above 10% there
  - plain DP at least 80% at its own training cameras (fixed regime) on every task whose expert succeeds >= 90%
  - faults (tabletop pick_place, both regimes, seeds 0-2, retention = faulted / clean success on the same 300 paired
    episodes, point estimate judged, paired interval beside it) - dp_argus keeps >= 90% under extrinsic (1 cm, 1 deg),
    >= 70% under (2 cm, 2 deg), >= 90% under the depth model at level 1, >= 50% with one camera lost for the whole
    episode; dp_argus_robust no worse than dp_argus clean and better under faults; no fault at any level crashes a row
    or produces a non-finite action

provenance:
  commit: every headline cell is trained from one pinned, clean, committed revision made after this file's commit
  machine: each cell records the machine (CPU model or GPU card) that trained and evaluated it
  headline: the report's headline tables use only cells whose recorded recipe equals configs/study/recipes.yaml's,
    whose layouts are the sealed family and whose training commit is clean; every other cell is exploratory
