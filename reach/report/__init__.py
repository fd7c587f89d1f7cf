"""``reach report``: the paper's tables and figures from what the evaluation stages wrote.

- :mod:`reach.report.tables` — table builders (pure functions of metrics dicts and per-clip
  frames) and their Markdown / LaTeX (booktabs) / CSV renderings;
- :mod:`reach.report.figures` — qualitative overlays, the wrist trajectory across an occlusion,
  training curves (PNG bytes from plain arrays);
- :mod:`reach.report.run` — :func:`~reach.report.run.write_report`, which reads the inputs,
  builds everything in memory and writes ``reports/{tables,figures}/…`` and ``reports/README.md``.
"""
