"""The verification report (``fdmm report``, ``docs/report.md``), one module per job.

* :mod:`~verification.report.config` -- what runs (:class:`~verification.report.config.ReportConfig`,
  the case variants read from the case registry) and the records it keeps;
* :mod:`~verification.report.compute` -- the driver, with the parts
  :mod:`~verification.report.fd_runs`, :mod:`~verification.report.fe_runs`,
  :mod:`~verification.report.timedep` and :mod:`~verification.report.metadata`;
* :mod:`~verification.report.storage` -- CSV and JSON data files;
* :mod:`~verification.report.figures` -- PNG figures;
* :mod:`~verification.report.document` and :mod:`~verification.report.render` -- the blocks of
  the document and their HTML / Markdown from the Jinja2 templates in ``templates/``.

Data flow::

    compute(ReportConfig) -> ReportData -> write_data / make_figures / write_index
"""
