"""The files of a result: output folders and provenance (:mod:`.output`), the result files
(:mod:`.writers`), reports (:mod:`.runreport`) and figures (:mod:`.plots`, :mod:`.figures`)."""
