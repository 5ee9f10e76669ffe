"""``piezonav harvest report``: the Markdown report with figures (:mod:`~piezonav.harvest.report.document`) and its
four-arm frame and deployment-circuit sections."""
