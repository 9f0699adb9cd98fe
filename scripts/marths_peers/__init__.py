"""The Python side of `marths bench` and of the test suite's independent master.

`master`: a co-simulation master on fmpy that reads an SSP archive and couples its FMUs with the run
settings of `marths run` (the test suite uses it as the independent master; `scripts/bench_fmpy_loop.py`
times it). `common`: what the peer scripts `scripts/bench_*.py` share. The package depends on fmpy only;
the tests import it (with `scripts/` on `sys.path`), never the reverse.
"""
