_target_: policies.loggers.NullLogger
