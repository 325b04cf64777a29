"""The viewpoint study: the grid runner, the report, offline errors, the reconstruction evaluation, diagnoses.

Outside the installed library (run from a checkout): ``python -m study <tool> key=value ...``; see
:mod:`study.__main__` for the tools. Imports flow one way: study -> policies -> argus_bench -> argus.
"""
