"""The leaderboard: from a folder of result files to tables, figures and a static site.

``collect`` decides which files are shown (rejected with reasons, superseded by a later
run of the same policy), ``tables`` builds the ranked task tables with their best marks
and the paper's reference rows, ``markdown``, ``exports`` (CSV, JSON), ``html`` and
``plots`` render them, ``site.build`` writes everything. Result files themselves are
defined in ``v2sf_eval.results``. See ``docs/leaderboard.md``.
"""
