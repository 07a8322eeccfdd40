"""The studies, above the method: the interpolation schemes' order (:mod:`.order`), what keeps a grid
bounded (:mod:`.stability`), a scene's dense-grid curve (:mod:`.calibration`), the paper's table
(:mod:`.paper_table`) and which estimate places the vertices best (:mod:`.estimators`)."""
