# @package _global_
# No closed-loop evaluation environment.
env: null
