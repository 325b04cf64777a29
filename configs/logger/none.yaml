_target_: runner.loggers.NullLogger
