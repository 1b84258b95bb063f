"""The paper's simulation experiments (Section VII, Figs. 11-20), judged claim by claim.

``scripts/reproduce_paper.py`` runs them; this package holds the parts by concern:

- :mod:`agents.paper.episodes`: an episode as plain values (:class:`~.episodes.Run`),
  scenario A's corridor room and starts, playing episodes in worker processes;
- :mod:`agents.paper.scenarios`: scenarios A-D and the sensitivity sweep, each claim
  with the rule that judges it (the metrics are :mod:`pursuit_env.analysis`);
- :mod:`agents.paper.figures`: the figures in the paper's layout;
- :mod:`agents.paper.report`: ``results.md``, ``results.json`` and the README's block.
"""
