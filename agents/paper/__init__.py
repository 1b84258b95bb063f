"""The paper's simulation experiments (Section VII, Figs. 11-20), judged claim by claim.

``pursuit-env reproduce`` runs them by the pre-registered protocol
(``docs/paper/protocol.md``); this package holds the parts by concern:

- :mod:`agents.paper.episodes`: an episode as plain values (:class:`~.episodes.Run`),
  scenario A's ring room, its starts and the lever of the target on the pursuer's saddle,
  playing episodes in worker processes;
- :mod:`agents.paper.saturated`: scenario A's pursuers, eq. 37's unnormalised descent
  saturated at the top speed;
- :mod:`agents.paper.scenarios`: scenarios A-D and the sensitivity sweep, each claim
  with the rule that judges it, one primary entry per claim and its crossed variants
  (the metrics and tests are :mod:`pursuit_env.analysis`);
- :mod:`agents.paper.figures`: the figures in the paper's layout, PNG and PDF, and the
  headline contrasts;
- :mod:`agents.paper.report`: ``results.md``, ``results.json`` and the README's block.
"""
