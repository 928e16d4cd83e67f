"""Development speed scripts (not installed): run from the repository root as
``python -m benchmarks.<script>``; the user-facing speed command is ``usv-envs bench``."""
