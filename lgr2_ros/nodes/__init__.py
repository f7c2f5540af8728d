"""Thin rclpy shells over the pure cores: parameters in, a core does the work, messages out.

Every executable accepts ``--ros-args -p name:=value`` (and params files) and exits with
status 0 on SIGINT or SIGTERM after releasing what it holds (the evaluator closes its bag).
"""
