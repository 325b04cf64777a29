_target_: runner.loggers.WandbLogger
project: argus
entity: null
mode: online                    # online | offline | disabled
name: ${task_name}_seed${seed}
group: ${task_name}
tags: []
