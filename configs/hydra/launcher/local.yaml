# The basic launcher (jobs one after another in this process); the default for -m sweeps.
defaults:
  - basic
